#!/usr/bin/env python3
"""Cost per step of the causal AR forecaster (and of the online skill tracker).

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_forecast.py ...``)::

    bench/bench_forecast.py                              # 3000 s, 0.5 s step, 60 s horizon
    bench/bench_forecast.py --mpc-median-ms 4.5          # also as a share of the MPC's solve

It calls ``ArForecaster.forecast`` once per step, as the wave node would, and times each
call.  A step whose forecast uses a new model (a refit time) pays for the fit; the others
only predict.  Printed: median and mean per step of the predicting steps, of the refit
steps, the refit cost amortised over all steps, the mean over all steps, and the cost of
``SkillTracker.update``.  With ``--mpc-median-ms`` (the MPC's median solve time per step,
e.g. from ``degwec bench --configs default --duration 60``) the mean per step is also given
as a share of it.  ``--source record`` reads a pre-sampled copy of the sea, leaving out the
cost of evaluating the 50 harmonics (which the wave node pays anyway for the excitation it
publishes).
"""

from __future__ import annotations

import argparse
import sys
import time

import _env  # noqa: F401 - first: a clear message outside the project's environment
import numpy as np

from degwec_plant.ar_forecast import ArConfig, ArForecaster
from degwec_plant.forecast_skill import SkillTracker
from degwec_plant.seas import BretschneiderSea
from degwec_plant.wave_records import WaveRecord


def main(argv: list[str] | None = None) -> int:
    defaults = ArConfig()
    parser = argparse.ArgumentParser(
        description="Cost per step of the causal AR forecaster over a simulated run.")
    parser.add_argument("--duration", type=float, default=3000.0,
                        help="simulated seconds (default: %(default)s)")
    parser.add_argument("--step", type=float, default=0.5,
                        help="MPC step [s] (default: %(default)s)")
    parser.add_argument("--horizon", type=float, default=60.0,
                        help="forecast horizon [s] (default: %(default)s)")
    parser.add_argument("--source", choices=("sea", "record"), default="sea",
                        help="the Bretschneider sea itself, or a copy sampled at 0.1 s "
                             "(default: %(default)s)")
    parser.add_argument("--seed", type=int, default=1, help="sea seed (default: %(default)s)")
    parser.add_argument("--order", type=int, default=defaults.order,
                        help="AR order (default: %(default)s)")
    parser.add_argument("--window", type=float, default=defaults.window_s,
                        help="fit window [s] (default: %(default)s)")
    parser.add_argument("--fit-interval", type=float, default=defaults.fit_interval_s,
                        help="fit sampling interval [s] (default: %(default)s)")
    parser.add_argument("--refit-interval", type=float, default=defaults.refit_interval_s,
                        help="refit interval [s] (default: %(default)s)")
    parser.add_argument("--ridge", type=float, default=defaults.ridge,
                        help="relative ridge term (default: %(default)s)")
    parser.add_argument("--mpc-median-ms", type=float, default=None,
                        help="the MPC's median solve time per step [ms], for the share")
    args = parser.parse_args(argv)

    cfg = ArConfig(order=args.order, window_s=args.window, fit_interval_s=args.fit_interval,
                   refit_interval_s=args.refit_interval, ridge=args.ridge)
    n = int(round(args.horizon / args.step))
    sea = BretschneiderSea(seed=args.seed)
    if args.source == "record":
        grid = np.arange(0.0, args.duration + 1.0, 0.1)
        source = WaveRecord(grid, sea.excitation(grid), column=f"seed {args.seed}")
    else:
        source = sea
    forecaster = ArForecaster(source, cfg, t_start_s=0.0)
    tracker = SkillTracker(args.step, n)
    steps = int(round(args.duration / args.step))
    cost_ns = np.empty(steps)
    skill_ns = np.empty(steps)
    refit = np.zeros(steps, dtype=bool)
    warm = np.zeros(steps, dtype=bool)
    last_fit = None
    clock = time.perf_counter_ns
    for k in range(steps):
        t_k = k * args.step
        start = clock()
        forecast = forecaster.forecast(t_k, args.step, n)
        cost_ns[k] = clock() - start
        start = clock()
        tracker.update(t_k, forecast)
        skill_ns[k] = clock() - start
        model = forecaster.model(t_k)
        refit[k] = model.t_fit_s != last_fit
        warm[k] = model.fallback
        last_fit = model.t_fit_s

    us = cost_ns / 1e3
    fitted = ~warm
    predict = us[fitted & ~refit]
    refits = us[fitted & refit]
    amortised = (refits.sum() - refits.size * np.median(predict)) / fitted.sum()
    mean_all = us[fitted].mean()
    print(f"AR forecaster {cfg}")
    print(f"run: {args.duration:g} s at {args.step:g} s steps ({steps} steps), horizon "
          f"{args.horizon:g} s (N = {n}), source {args.source}; {int(warm.sum())} warm-up steps "
          "(fallback, not counted below)")
    print(f"predict   ({predict.size:5d} steps): median {np.median(predict):7.1f} us, "
          f"mean {predict.mean():7.1f} us")
    print(f"refit     ({refits.size:5d} steps): median {np.median(refits):7.1f} us, "
          f"mean {refits.mean():7.1f} us; amortised over all steps {amortised:6.1f} us")
    print(f"all steps ({int(fitted.sum()):5d} steps): mean {mean_all:7.1f} us, p99 "
          f"{np.percentile(us[fitted], 99):7.1f} us, max {us[fitted].max():7.1f} us")
    print(f"skill tracker update: median {np.median(skill_ns) / 1e3:5.1f} us, "
          f"mean {skill_ns.mean() / 1e3:5.1f} us")
    print(f"online skill of the last {tracker.n_pooled} scored forecasts: "
          + ", ".join(f"{label}: {value:.3f}" for label, value in tracker.summary().items()))
    if args.mpc_median_ms is not None:
        total = mean_all + skill_ns.mean() / 1e3
        print(f"share of the MPC's median solve ({args.mpc_median_ms:g} ms): "
              f"{100.0 * total / (1e3 * args.mpc_median_ms):.1f} % (forecast + skill "
              f"tracker, mean per step {total:.1f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
