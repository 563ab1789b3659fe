#!/usr/bin/env python3
"""Solver settings against the default, interleaved step by step, on several seas and rounds.

    bench/bench_levers.py --variant tol6:tol=1e-6
    bench/bench_levers.py --variant o3:compiler_flags=-O3 \
        --variant native:compiler_flags=-O3,-march=native
    bench/bench_levers.py --seas seed_4_Nm --rounds 3 --variant 'mu:warm_start_mu_init=1e-5'
    bench/bench_levers.py --variant 'noref:fatrop_options=linsol_it_ref:false'

Each ``--variant NAME:FIELD=VALUE[;FIELD=VALUE...]`` is ``MpcConfig()`` with those fields
changed (values as in ``bench/profile_mpc.py --set``).  Per sea and round, every variant and
the default run the same closed loop (nominal plant, 600 s, 60 s horizon, w2 = 0.4 by default)
one step each in turn (``degwec_mpc.bench.run_benchmark``), so the machine's load falls on
all of them alike; the table gives each variant's median, p95 and its median's ratio to the
default's in the same round, the iterations, the failures, J1 and J2, and their relative
deviation from the default's J1 and J2 (the acceptance bounds are 1e-6 and 1e-5).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _env  # noqa: F401  (says how to get into the project's environment)
from profile_mpc import parse_value

from degwec_mpc.bench import BenchScenario, run_benchmark
from degwec_plant.params import default_params
from degwec_plant.wave_records import WaveRecord

ROOT = Path(__file__).resolve().parent.parent
EXCERPT = ROOT / "tests" / "data" / "wave_records_excerpt.csv"


def parse_variant(text: str) -> tuple[str, dict]:
    name, _, body = text.partition(":")
    if not name or not body:
        raise ValueError(f"--variant {text!r}: expected NAME:FIELD=VALUE[;FIELD=VALUE...]")
    changes = {}
    for item in body.split(";"):
        field, _, value = item.partition("=")
        field, value = field.strip(), value.strip()
        if field == "fatrop_options":  # name:value,name:value
            pairs = [p.partition(":") for p in value.split(",") if p]
            changes[field] = tuple((n, parse_value(v)) for n, _, v in pairs)
        elif field == "compiler_flags":
            changes[field] = tuple(f for f in value.split(",") if f)
        else:
            changes[field] = parse_value(value)
    return name, changes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:FIELD=VALUE",
                        help="a configuration to compare with the default (repeatable)")
    parser.add_argument("--seas", default="seed_4_Nm,seed_1_Nm,seed_7_Nm",
                        help="columns of --wave-record (default: the three published seas)")
    parser.add_argument("--wave-record", default=str(EXCERPT), metavar="FILE")
    parser.add_argument("--duration", type=float, default=600.0, metavar="S")
    parser.add_argument("--horizon", type=float, default=60.0, metavar="S")
    parser.add_argument("--w2", type=float, default=0.4)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--no-default", action="store_true",
                        help="compare the variants with the first of them instead")
    args = parser.parse_args(argv)
    try:
        variants = dict(parse_variant(v) for v in args.variant)
    except ValueError as err:
        parser.error(str(err))
    names = ([] if args.no_default else ["default"]) + list(variants)
    if not names:
        parser.error("nothing to compare: give --variant")
    params = default_params()
    header = (f"{'round':>5} {'sea':<10} {'variant':<14} {'median':>7} {'p95':>7} {'ratio':>6} "
              f"{'iter':>5} {'fail':>4} {'J1 MJ':>14} {'J2':>12} {'dJ1 rel':>9} {'dJ2 rel':>9}")
    print(header)
    print("-" * len(header), flush=True)
    for rnd in range(1, args.rounds + 1):
        for sea in [s for s in args.seas.split(",") if s]:
            record = WaveRecord.from_csv(args.wave_record, sea)
            scenario = BenchScenario(excitation=record.excitation, label=sea,
                                     duration_s=args.duration, horizon_s=args.horizon,
                                     weights=(1.0 - args.w2, args.w2))
            results = run_benchmark(names, scenario, params, variants=variants)
            ref = results[0]
            for r in results:
                if r.error:
                    print(f"{rnd:>5} {sea:<10} {r.name:<14} error: {r.error}", flush=True)
                    continue
                d1 = abs(r.J1 - ref.J1) / abs(ref.J1)
                d2 = abs(r.J2 - ref.J2) / abs(ref.J2)
                print(f"{rnd:>5} {sea:<10} {r.name:<14} {r.median_ms:7.3f} {r.p95_ms:7.3f} "
                      f"{r.median_ms / ref.median_ms:6.3f} {r.iterations_mean:5.2f} "
                      f"{r.failures:>4d} {r.J1:14.9f} {r.J2:12.9f} {d1:9.1e} {d2:9.1e}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
