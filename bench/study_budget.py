#!/usr/bin/env python3
"""Tuning study of the budget supervisor: its settings against the damage budget on chosen seas.

Every combination of a settings variant, a sea (generated seed, stationary or following a
sea-state schedule) and a damage target J_d is one offline closed loop (``degwec simulate``'s
loop) with the budget rule and the variant's :class:`degwec_weight_ctrl.budget.SupervisorConfig`
fields; the heuristic can be added for reference.  Prints J2(t_bd) / J_d and the energy per run,
and per variant how many runs ended in the band 0.9-1.03 J_d and the worst ones.

    bench/study_budget.py --seeds 1,2 --schedules bench/seas/check_gusts.yaml \\
        --variant default --variant budget_window_steps=600 --targets 0.3,0.5 --jobs 2
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import functools
import math
import sys
from pathlib import Path

import _env  # noqa: F401  (outside the virtual environment: one line saying how to get in)

from degwec_experiments.weight_study import BAND
from degwec_plant.wave_spec import WaveSpec
from degwec_system.closed_loop import make_weight_controller, run_closed_loop
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.budget import SupervisorConfig

SETTINGS = {f.name: f.type for f in dataclasses.fields(SupervisorConfig)
            if f.name.startswith("budget_")}


def parse_variant(text: str) -> dict[str, float | int]:
    """``"budget_window_steps=600,budget_gain=1"`` -> settings; ``"default"`` -> {}."""
    if text == "default":
        return {}
    out: dict[str, float | int] = {}
    defaults = SupervisorConfig()
    for item in text.split(","):
        name, sep, value = item.partition("=")
        if not sep or name not in SETTINGS:
            raise argparse.ArgumentTypeError(
                f"variant item {item!r}: expected NAME=VALUE with NAME one of {sorted(SETTINGS)}")
        kind = type(getattr(defaults, name))
        try:
            out[name] = kind(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"variant item {item!r}: {value!r} is not a {kind.__name__}") from None
    SupervisorConfig(**out)  # validate now
    return out


def one_run(scenario: Scenario, settings: dict | None) -> dict:
    if settings is None:   # the heuristic, for reference
        result = run_closed_loop(scenario)
    else:
        result = run_closed_loop(scenario, supervisor=functools.partial(
            make_weight_controller, **settings))
    s = result.summary
    return {"J2": s["J2"], "energy_MJ": -s["J1_MJ"], "changes": s["index_changes"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1,2", help="seeds (default 1,2)")
    parser.add_argument("--schedules", default="", metavar="FILE,...",
                        help="sea-state schedules; each is run with every seed "
                             "(default: stationary seas only)")
    parser.add_argument("--no-stationary", action="store_true",
                        help="only the scheduled seas")
    parser.add_argument("--variant", action="append", type=parse_variant, default=[],
                        metavar="NAME=VALUE,...", help="budget settings to try (repeatable; "
                        "'default' = the package defaults)")
    parser.add_argument("--heuristic", action="store_true", help="also run the heuristic")
    parser.add_argument("--targets", default="0.3,0.5", help="J_d values (default 0.3,0.5)")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="torque scale of every sea (WaveSpec.scale; default 1)")
    parser.add_argument("--duration", type=float, default=3000.0)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    if not (math.isfinite(args.scale) and args.scale > 0):
        parser.error(f"--scale {args.scale!r}: expected a finite number > 0")
    variants = args.variant or [{}]
    seeds = [int(v) for v in args.seeds.split(",") if v]
    schedules = ([""] if not args.no_stationary else []) + \
        [v for v in args.schedules.split(",") if v]
    for path in schedules:
        if path and not Path(path).is_file():
            parser.error(f"--schedules: {path!r}: no such file")
    targets = [float(v) for v in args.targets.split(",") if v]
    runs = []
    for sched in schedules:
        for seed in seeds:
            for jd in targets:
                scenario = Scenario(
                    wave=WaveSpec(seed=seed, sea_schedule=sched, scale=args.scale),
                    duration_s=args.duration,
                    plant="nominal", index=6, adaptive=True, supervisor="budget",
                    damage_target=jd, target_time_s=args.duration, eval_every_s=25.0)
                sea = (f"seed {seed}" + (f" {Path(sched).stem}" if sched else "")
                       + (f" x{args.scale:g}" if args.scale != 1.0 else ""))
                for i, settings in enumerate(variants):
                    runs.append((f"variant {i}", sea, jd, scenario, settings))
                if args.heuristic:
                    runs.append(("heuristic", sea, jd,
                                 dataclasses.replace(scenario, supervisor="heuristic"), None))
    with concurrent.futures.ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(one_run, r[3], r[4]) for r in runs]
        results = [f.result() for f in futures]
    for i, settings in enumerate(variants):
        print(f"variant {i}: {settings or 'package defaults'}")
    print(f"{'rule':>10} {'sea':>24} {'J_d':>5} {'J2/J_d':>7} {'energy':>8} {'changes':>7}")
    by_rule: dict[str, list[float]] = {}
    for (rule, sea, jd, _, _), res in zip(runs, results, strict=True):
        ratio = res["J2"] / jd
        by_rule.setdefault(rule, []).append(ratio)
        print(f"{rule:>10} {sea:>24} {jd:>5g} {ratio:>7.3f} {res['energy_MJ']:>8.3f} "
              f"{res['changes']:>7d}")
    for rule, ratios in by_rule.items():
        inside = sum(BAND[0] <= r <= BAND[1] for r in ratios)
        print(f"{rule}: {inside}/{len(ratios)} in [{BAND[0]}, {BAND[1]}] J_d, "
              f"min {min(ratios):.3f}, max {max(ratios):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
