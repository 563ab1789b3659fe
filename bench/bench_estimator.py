#!/usr/bin/env python3
"""What running from measurements costs: the estimator's time per MPC step against the solve's,
and how well it estimates, in one offline closed loop per sensor set.

    python bench/bench_estimator.py                                  # generated sea, 300 s
    python bench/bench_estimator.py --wave-record RECORDS/wave_records.csv --wave-column seed_1_Nm

Both times are measured in the same loop, so their ratio holds on a busy machine; the
figures are those of the summary's ``estimation`` block (see docs/performance.md).
"""

from __future__ import annotations

import argparse
import sys

import _env  # noqa: F401  (says how to get into the project's environment)

from degwec_plant.wave_spec import WaveSpec
from degwec_system.closed_loop import run_closed_loop
from degwec_system.scenario import Scenario

#: name -> (rate [Hz], angle noise [deg], velocity noise [deg/s] or None)
SENSOR_SETS = {
    "default": (20.0, 0.01, 0.05),
    "angle-only": (20.0, 0.01, None),
    "2hz": (2.0, 0.01, 0.05),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0, metavar="S")
    parser.add_argument("--wave-record", default="", metavar="FILE")
    parser.add_argument("--wave-column", default="", metavar="NAME")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--model", choices=("ho", "rw"), default="ho")
    parser.add_argument("--sets", default=",".join(SENSOR_SETS),
                        help=f"sensor sets, of {', '.join(SENSOR_SETS)}")
    args = parser.parse_args(argv)
    names = [n for n in args.sets.split(",") if n]
    unknown = [n for n in names if n not in SENSOR_SETS]
    if unknown:
        parser.error(f"unknown sensor set(s) {unknown}: expected names among "
                     f"{sorted(SENSOR_SETS)}")
    wave = WaveSpec(record=args.wave_record, column=args.wave_column, seed=args.seed)
    print(f"{'sensors':<11} {'NRMSE d':>8} {'theta rmse':>11} {'est ms':>7} {'p95':>6} "
          f"{'solve ms':>9} {'ratio':>6}")
    for name in names:
        rate, angle, velocity = SENSOR_SETS[name]
        scenario = Scenario(wave=wave, duration_s=args.duration, estimator="kf",
                            estimator_model=args.model, sensor_rate_hz=rate,
                            angle_noise_deg=angle, velocity_noise_deg_s=velocity)
        summary = run_closed_loop(scenario).summary
        e = summary["estimation"]
        est, solve = e["cost_ms"]["median"], summary["solve_ms"]["median"]
        print(f"{name:<11} {e['excitation_nrmse']:8.4f} {e['theta_rmse_rad']:11.2e} "
              f"{est:7.3f} {e['cost_ms']['p95']:6.3f} {solve:9.2f} {est / solve:6.1%}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
