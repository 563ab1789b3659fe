#!/usr/bin/env python3
"""How far ahead does the MPC need to know the excitation?  Closed loops with a forecast that
is exact up to a lead time L and zero (the sea's mean) beyond it, for several horizons.

This separates two things the forecast study (``degwec forecast-study``) mixes: what the MPC
gains from knowing the sea far ahead, and how the end of a short horizon behaves when the
excitation up to it is known exactly.  Offline only (the nodes offer no such forecast).

    bench/study_forecast_reach.py --seeds 1,2 --horizons 20,30,60 --reach 5,10
"""

from __future__ import annotations

import argparse
import sys

import _env  # noqa: F401  (outside the virtual environment: one line saying how to get in)
import numpy as np

from degwec_plant.wave_spec import WaveSpec, make_forecaster
from degwec_system.closed_loop import run_closed_loop
from degwec_system.scenario import Scenario


class ReachForecast:
    """The perfect forecast, zero beyond ``reach_s`` of lead time."""

    def __init__(self, source, reach_s: float):
        self.inner = make_forecaster(WaveSpec(), source)
        self.source = source
        self.reach_s = reach_s

    def forecast(self, t0: float, step_s: float, n_intervals: int) -> np.ndarray:
        values = np.array(self.inner.forecast(t0, step_s, n_intervals), dtype=float)
        values[int(np.floor(self.reach_s / step_s + 1e-9)) + 1:] = 0.0
        return values

    def true_excitation(self, t: float) -> float:
        return self.inner.true_excitation(t)


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None
    if not values or any(not np.isfinite(v) or v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected positive numbers")
    return values


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=_floats, default=[1.0, 2.0],
                        help="seeds of the generated sea (default 1,2)")
    parser.add_argument("--horizons", type=_floats, default=[20.0, 30.0, 60.0],
                        help="MPC horizons [s] (default 20,30,60)")
    parser.add_argument("--reach", type=_floats, default=[5.0, 10.0],
                        help="lead times [s] up to which the forecast is exact (default 5,10)")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    parser.add_argument("--w2", type=float, default=0.4, help="damage weight (default 0.4)")
    args = parser.parse_args(argv)
    print(f"{'seed':>4} {'horizon s':>9} {'forecast':>16} {'energy MJ':>10} {'vs full':>8} "
          f"{'J2':>8}")
    for seed in args.seeds:
        for horizon in args.horizons:
            scenario = Scenario(wave=WaveSpec(seed=int(seed)), duration_s=args.duration,
                                horizon_s=horizon, plant="nominal", w2=args.w2)
            full = run_closed_loop(scenario).summary
            rows = [("perfect", full)]
            for reach in args.reach:
                if reach >= horizon:
                    continue
                summary = run_closed_loop(
                    scenario, forecaster=lambda src, _sc, r=reach: ReachForecast(src, r)).summary
                rows.append((f"exact to {reach:g} s", summary))
            for name, s in rows:
                energy = -s["J1_MJ"]
                rel = 100.0 * (energy / -full["J1_MJ"] - 1.0)
                print(f"{int(seed):>4} {horizon:>9g} {name:>16} {energy:>10.4f} {rel:>+7.1f}% "
                      f"{s['J2']:>8.4f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
