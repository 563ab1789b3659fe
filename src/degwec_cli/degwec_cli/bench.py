"""``degwec bench``: solver benchmark of the MPC (see :mod:`degwec_mpc.bench`).

Runs the public check case (or a given wave) with several solver configurations in one
process and prints median / p95 / max per-step solve time, first-solve and construction time,
iterations, failures, closed-loop J1 and J2, and each median's ratio to the baseline's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shlex
import sys

from degwec_cli.paths import check_file, replacing
from degwec_cli.simulate import add_scenario_arguments, scenario_from_args
from degwec_mpc.bench import (
    BASELINE,
    DEFAULT_CONFIGURATIONS,
    BenchScenario,
    format_horizons,
    format_table,
    horizon_study,
    run_benchmark,
    time_system,
)
from degwec_mpc.codegen import cache_dir
from degwec_mpc.config import CONFIGURATIONS
from degwec_plant.params import default_params
from degwec_plant.seas import BretschneiderSea
from degwec_plant.wave_records import WaveRecord
from degwec_plant.wave_spec import ScenarioError
from degwec_ros.timegrid import DEFAULT_HORIZON_S, DEFAULT_STEP_S

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    known = ", ".join([BASELINE, *CONFIGURATIONS])
    parser.add_argument("--configs", default=",".join(DEFAULT_CONFIGURATIONS),
                        metavar="A,B,...",
                        help=f"comma-separated configurations (known: {known}); "
                             "default: %(default)s")
    parser.add_argument("--duration", type=float, default=600.0, metavar="S",
                        help="closed-loop duration [s] (default %(default)s, the check case)")
    parser.add_argument("--horizon", type=float, default=DEFAULT_HORIZON_S, metavar="S",
                        help="MPC horizon [s] (default %(default)s)")
    parser.add_argument("--step", type=float, default=DEFAULT_STEP_S, metavar="S",
                        help="MPC step [s] (default %(default)s)")
    parser.add_argument("--w2", type=float, default=0.4,
                        help="fixed damage weight, w1 = 1 - w2 (default %(default)s)")
    parser.add_argument("--wave-record", metavar="FILE", default="",
                        help="wave-record CSV (time column first); default: synthetic sea")
    parser.add_argument("--wave-column", metavar="NAME", default="",
                        help="column of --wave-record (name or index)")
    parser.add_argument("--seed", type=int, default=4,
                        help="seed of the synthetic sea (default %(default)s)")
    parser.add_argument("--horizons", default="", metavar="S,S,...",
                        help="also time the first non-baseline configuration for these "
                             "horizons [s], e.g. 10,20,40,60,90,120")
    parser.add_argument("--horizons-duration", type=float, default=60.0, metavar="S",
                        help="closed-loop duration of each horizon run [s]")
    parser.add_argument("--system", action="store_true",
                        help="also time 'degwec simulate' against 'degwec run' (needs both)")
    parser.add_argument("--system-duration", type=float, default=3000.0, metavar="S")
    parser.add_argument("--system-args", default="", metavar="'OPTIONS'",
                        help="scenario options of both commands of --system, e.g. "
                             "'--estimator kf --forecast ar' or '--adaptive --supervisor "
                             "budget' (checked before anything runs)")
    parser.add_argument("--sequential", action="store_true",
                        help="run the configurations one after the other instead of "
                             "interleaving their closed loops step by step")
    parser.add_argument("--json", metavar="FILE", default="",
                        help="write the same figures as JSON")


def _excitation(args):
    if args.wave_record:
        column = args.wave_column or None
        if column is not None and column.isdigit():
            column = int(column)
        record = WaveRecord.from_csv(args.wave_record, column)
        return record.excitation, f"{args.wave_record}:{args.wave_column or 'first column'}"
    sea = BretschneiderSea(seed=args.seed)
    return sea.excitation, f"synthetic Bretschneider sea, seed {args.seed}"


def _check_grid(args: argparse.Namespace) -> None:
    """ValueError naming the option unless --step > 0 and the durations and horizons are
    multiples of it (before anything is built)."""
    step = args.step
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"--step {step!r}: expected a finite number > 0 [s]")
    try:
        horizons = [float(h) for h in args.horizons.split(",") if h.strip()]
    except ValueError:
        raise ValueError(f"--horizons {args.horizons!r}: expected numbers [s] separated by "
                         "commas, e.g. 10,20,40") from None
    values = [("--duration", args.duration), ("--horizon", args.horizon),
              *(("--horizons", h) for h in horizons)]
    if horizons:
        values.append(("--horizons-duration", args.horizons_duration))
    for option, value in values:
        n = value / step
        if not (math.isfinite(n) and n >= 1 and abs(n - round(n)) < 1e-9):
            raise ValueError(f"{option} {value:g}: expected a positive multiple of --step "
                             f"({step:g} s)")


def main(args: argparse.Namespace) -> int:
    names = [n.strip() for n in args.configs.split(",") if n.strip()]
    if not (0.0 <= args.w2 <= 1.0):
        print(f"degwec bench: error: --w2 {args.w2!r}: expected a value in [0, 1]",
              file=sys.stderr)
        return 2
    try:
        _check_grid(args)
    except ValueError as err:
        print(f"degwec bench: error: {err}", file=sys.stderr)
        return 2
    if args.json:
        check_file(args.json, "--json")
    try:
        system_args = shlex.split(args.system_args)
        if system_args:
            # the scenario these options give, checked as simulate would check it
            scenario_parser = argparse.ArgumentParser(prog="degwec bench --system-args",
                                                      add_help=False, exit_on_error=False)
            add_scenario_arguments(scenario_parser)
            parsed, unknown = scenario_parser.parse_known_args(system_args)
            if unknown or "--duration" in system_args:
                raise ValueError(f"{args.system_args!r}: expected scenario "
                                 "options of degwec simulate other than --duration (given by "
                                 f"--system-duration); not understood: {unknown or '--duration'}")
            scenario_from_args(parsed)
    except (ValueError, ScenarioError, argparse.ArgumentError) as err:
        print(f"degwec bench: error: --system-args: {err}", file=sys.stderr)
        return 2
    try:
        excitation, label = _excitation(args)
        scenario = BenchScenario(excitation=excitation, label=label,
                                 duration_s=args.duration, horizon_s=args.horizon,
                                 step_s=args.step, weights=(1.0 - args.w2, args.w2))
    except (ValueError, OSError) as err:
        print(f"degwec bench: error: {err}", file=sys.stderr)
        return 2
    t_end = float(getattr(excitation.__self__, "t_end", math.inf)) \
        if hasattr(excitation, "__self__") else math.inf
    needed = args.duration - args.step + args.horizon  # last forecast sample
    if needed > t_end:
        print(f"degwec bench: error: --duration {args.duration:g} s with --horizon "
              f"{args.horizon:g} s needs the wave up to {needed:g} s; {label} ends at {t_end:g} s",
              file=sys.stderr)
        return 2
    params = default_params()
    print(f"scenario: {label}; {args.duration:g} s, horizon {args.horizon:g} s, step "
          f"{args.step:g} s, w = {scenario.weights}; cache {cache_dir()}", flush=True)

    def progress(r):
        state = f"error: {r.error}" if r.error else \
            f"median {r.median_ms:.2f} ms, J1 {r.J1:.6f}, J2 {r.J2:.7f}"
        print(f"  {r.name}: {state}", flush=True)

    try:
        results = run_benchmark(names, scenario, params, progress=progress,
                                interleave=not args.sequential)
    except ValueError as err:
        print(f"degwec bench: error: {err}", file=sys.stderr)
        return 2
    print(format_table(results))
    report = {"scenario": {"wave": label, "duration_s": args.duration,
                           "interleaved": not args.sequential,
                           "horizon_s": args.horizon, "step_s": args.step,
                           "weights": list(scenario.weights)},
              "results": [r.as_dict() for r in results]}
    if args.horizons:
        target = next((n for n in names if n != BASELINE), "default")
        horizons = [float(h) for h in args.horizons.split(",") if h.strip()]
        rows = horizon_study(target, dataclasses.replace(scenario,
                                                         duration_s=args.horizons_duration),
                             horizons, params)
        print(f"\nhorizon study ({target}, {args.horizons_duration:g} s each):")
        print(format_horizons(rows))
        report["horizons"] = {"configuration": target, "rows": rows}
    if args.system:
        system = time_system(args.system_duration, system_args)
        print(f"\nsystem: {system}")
        report["system"] = system
    if args.json:
        with replacing(args.json, "--json") as tmp:
            tmp.write_text(json.dumps(report, indent=1, default=float), encoding="utf-8")
    return 0 if all(not r.error for r in results) else 1
