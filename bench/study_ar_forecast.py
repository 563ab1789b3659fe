#!/usr/bin/env python3
"""Forecast skill of the causal AR forecaster per lead-time band, over a grid of settings.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/study_ar_forecast.py ...``)::

    bench/study_ar_forecast.py                                  # the study behind the defaults
    bench/study_ar_forecast.py --orders 24 --windows 300 --fit-intervals 1 --ridges 1e-6

For every setting (order x window x fit interval x ridge x refit interval) it forecasts the
excitation every ``--every`` seconds over a 60 s horizon at 0.5 s steps, on the Bretschneider
sea (seeds ``--seeds``, ``--duration`` seconds each) and on the three columns of the
published-record excerpt in tests/data, and prints the skill ``1 - RMSE / RMS(truth)`` per
lead-time band, pooled over the forecasts of each source group, one row per setting.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import _env  # noqa: F401 - first: a clear message outside the project's environment
import numpy as np

from degwec_plant.ar_forecast import ArConfig, ArForecaster
from degwec_plant.seas import BretschneiderSea
from degwec_plant.wave_records import WaveRecord

EXCERPT_CSV = Path(__file__).resolve().parent.parent / "tests" / "data" / \
    "wave_records_excerpt.csv"
STEP_S = 0.5
N_INTERVALS = 120
BANDS_S = (0.0, 2.0, 5.0, 15.0, 30.0, 60.0)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v]


def band_skill(forecasts: np.ndarray, truths: np.ndarray) -> np.ndarray:
    """Skill per band of ``BANDS_S`` pooled over forecasts (rows) [-]."""
    lead = STEP_S * np.arange(N_INTERVALS + 1)
    out = []
    for k, (lo, hi) in enumerate(zip(BANDS_S[:-1], BANDS_S[1:], strict=True)):
        last = k == len(BANDS_S) - 2
        cols = (lead >= lo) & ((lead <= hi) if last else (lead < hi))
        err = forecasts[:, cols] - truths[:, cols]
        out.append(1.0 - np.sqrt(np.mean(err ** 2)) / np.sqrt(np.mean(truths[:, cols] ** 2)))
    return np.array(out)


def run_source(source: WaveRecord, cfg: ArConfig, t_first: float, t_last: float,
               every_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Forecasts and truths at every ``every_s`` in [t_first, t_last]; mean s per call."""
    forecaster = ArForecaster(source, cfg, t_start_s=source.t_start)
    lead = STEP_S * np.arange(N_INTERVALS + 1)
    times = np.arange(t_first, t_last + 1e-9, every_s)
    forecasts = np.empty((times.size, N_INTERVALS + 1))
    start = time.perf_counter()
    for row, t_k in enumerate(times):
        forecasts[row] = forecaster.forecast(float(t_k), STEP_S, N_INTERVALS)
    cost = (time.perf_counter() - start) / times.size
    truths = source.excitation(times[:, None] + lead[None, :])
    return forecasts, truths, cost


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Skill per lead-time band of the causal AR forecaster, per setting, on "
                    "the Bretschneider sea and on the published-record excerpt.")
    parser.add_argument("--orders", type=_ints, default=[8, 16, 24, 32, 48],
                        help="AR orders p, comma-separated (default: %(default)s)")
    parser.add_argument("--windows", type=_floats, default=[120.0, 300.0, 600.0],
                        help="fit windows [s] (default: %(default)s)")
    parser.add_argument("--fit-intervals", type=_floats, default=[0.5, 1.0, 1.5],
                        help="fit sampling intervals [s] (default: %(default)s)")
    parser.add_argument("--ridges", type=_floats, default=[1e-8, 1e-6, 1e-4],
                        help="relative ridge terms (default: %(default)s)")
    parser.add_argument("--refit-intervals", type=_floats, default=[10.0],
                        help="refit intervals [s] (default: %(default)s)")
    parser.add_argument("--seeds", type=_ints, default=[1, 2, 3],
                        help="Bretschneider seeds (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=2400.0,
                        help="simulated seconds per seed (default: %(default)s)")
    parser.add_argument("--every", type=float, default=2.0,
                        help="seconds between forecasts (default: %(default)s)")
    args = parser.parse_args(argv)

    horizon = STEP_S * N_INTERVALS
    sea_t = np.arange(0.0, args.duration + horizon + 1.0, 0.1)
    seas = [WaveRecord(sea_t, BretschneiderSea(seed=s).excitation(sea_t), column=f"seed {s}")
            for s in args.seeds]
    records = [WaveRecord.from_csv(EXCERPT_CSV, column=c)
               for c in ("seed_1_Nm", "seed_4_Nm", "seed_7_Nm")]
    groups = {"sea": seas, "records": records}
    bands = [f"{lo:g}-{hi:g}" for lo, hi in zip(BANDS_S[:-1], BANDS_S[1:], strict=True)]
    head = (f"{'p':>3} {'win':>5} {'dt':>4} {'ridge':>6} {'refit':>5} | "
            + " | ".join(f"{g}: " + " ".join(f"{b:>6}" for b in bands) for g in groups)
            + " | us/call")
    print(f"skill = 1 - RMSE/RMS(truth) per lead band [s]; forecasts every {args.every:g} s, "
          f"step {STEP_S:g} s, horizon {horizon:g} s; sea seeds {args.seeds} over "
          f"{args.duration:g} s, records {[r.column for r in records]}")
    print(head)
    for p, window, dt, ridge, refit in itertools.product(
            args.orders, args.windows, args.fit_intervals, args.ridges, args.refit_intervals):
        try:
            cfg = ArConfig(order=p, window_s=window, fit_interval_s=dt, refit_interval_s=refit,
                           ridge=ridge)
        except ValueError as exc:
            print(f"{p:>3} {window:>5g} {dt:>4g} {ridge:>6.0e} {refit:>5g} | skipped: {exc}")
            continue
        cells, costs = [], []
        for sources in groups.values():
            fc, tr = [], []
            for source in sources:
                f, t, cost = run_source(source, cfg, source.t_start + window,
                                        source.t_end - horizon, args.every)
                fc.append(f)
                tr.append(t)
                costs.append(cost)
            skill = band_skill(np.vstack(fc), np.vstack(tr))
            cells.append(" ".join(f"{s:6.3f}" for s in skill))
        print(f"{p:>3} {window:>5g} {dt:>4g} {ridge:>6.0e} {refit:>5g} | "
              + " | ".join(f"{' ' * (len(g) + 2)}{c}" for g, c in zip(groups, cells, strict=True))
              + f" | {1e6 * np.mean(costs):7.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
