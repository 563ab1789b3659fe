"""``degwec estimation-study``: closed loops from measurements (the Kalman filter of
degwec_estimator) per sea, sensor set, excitation model, forecast and plant mismatch, each
against its full-information twin.

Default: one sea, the sensor sets default, angle-only, 2hz and noisy, the models ho and rw,
the perfect and the AR forecast, no mismatch, 600 s, horizon 60 s, fixed w2 = 0.4, the fine
plant.  Per case: excitation NRMSE, θ and δ RMSE, the worst z NRMSE, the estimator's cost per
step against the MPC solve, energy and damage, and both relative to full information.
Writes ``estimation_study.csv/.json`` (every case and its reference),
``estimation_summary.csv/.json`` (over the seas), ``estimation_nrmse.png`` and
``estimation_energy.png``.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable, Sequence

from degwec_cli.study import Study
from degwec_cli.study_options import (
    add_sweep_arguments,
    add_wave_arguments,
    format_table,
    mpc_options_from_args,
    waves_from_args,
    write_table,
)
from degwec_experiments.estimation_study import (
    DEFAULT_SENSOR_SETS,
    FORECASTS,
    MODELS,
    ROW_COLUMNS,
    SENSOR_SETS,
    SUMMARY_COLUMNS,
    TARGETS,
    estimation_cases,
    mismatch_label,
    parse_mismatch,
    study_rows,
    summary_rows,
)
from degwec_experiments.plots import (
    plot_estimation_energy,
    plot_estimation_nrmse,
    seas_title,
)

__all__ = ["add_arguments", "main", "EstimationStudyCommand"]


def _names(kind: str, known: Sequence[str]) -> Callable[[str], list[str]]:
    def parse(text: str) -> list[str]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        bad = [n for n in names if n not in known]
        if not names or bad:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected comma-separated {kind} out of {','.join(known)}")
        return names
    return parse


def _mismatches(text: str) -> list:
    try:
        return [parse_mismatch(item) for item in text.split(",") if item.strip()] or [()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _sensor_help() -> str:
    return "; ".join(f"{s.name}: {s.label()}" for s in SENSOR_SETS.values())


class EstimationStudyCommand(Study):
    """``degwec estimation-study`` on the :class:`~degwec_cli.study.Study` skeleton."""

    command = "estimation-study"
    table = "estimation_study.csv"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_wave_arguments(parser, multiple=True, forecast=False)
        parser.add_argument("--count", type=int, default=1, metavar="N",
                            help="number of seas when no columns/seeds are given (default 1)")
        g = parser.add_argument_group("estimation")
        g.add_argument("--sensor-sets", type=_names("sensor sets", list(SENSOR_SETS)),
                       default=list(DEFAULT_SENSOR_SETS), metavar="S1,S2,...",
                       help=f"named sensor sets (default {','.join(DEFAULT_SENSOR_SETS)}): "
                            f"{_sensor_help()}")
        g.add_argument("--estimator-models", type=_names("estimator models", list(MODELS)),
                       default=list(MODELS), metavar="M1,M2",
                       help="excitation models of the filter: ho (resonator bank), rw "
                            "(random walk) (default: both)")
        g.add_argument("--forecasts", type=_names("forecasts", list(FORECASTS)),
                       default=list(FORECASTS), metavar="F1,F2",
                       help="forecasts: perfect (the idealised reference), ar (fitted on the "
                            "estimated excitation; its full-information twin on the true one) "
                            "(default: both)")
        g.add_argument("--plant-params", type=_mismatches, default=[()],
                       metavar="NONE,NAME=FACTOR,...",
                       help="plant mismatches, comma-separated; each none or NAME=FACTOR "
                            "(several parameters joined by +), e.g. "
                            "none,capacitance_C0=1.1,stiffness=0.9 (default none)")
        f = parser.add_argument_group("forecast")
        f.add_argument("--ar-order", type=int, default=None, metavar="P",
                       help="AR forecast: number of coefficients (default: the forecaster's)")
        f.add_argument("--ar-window", type=float, default=None, metavar="S",
                       help="AR forecast: fitting window [s] (default: the forecaster's)")
        f.add_argument("--ar-refit-interval", type=float, default=None, metavar="S",
                       help="AR forecast: refit every S seconds (default: the forecaster's)")
        w = parser.add_argument_group("weights")
        w.add_argument("--w2", type=float, default=0.4,
                       help="fixed damage weight, w1 = 1 - w2 (default %(default)s)")
        w.add_argument("--estimator-w2", type=float, default=None, metavar="W2",
                       help="damage weight of the loops from measurements (default: --w2, "
                            "the weights of their full-information references); another "
                            "value compares at equal damage instead of equal weights")
        c = parser.add_argument_group("closed loop (the fine plant)")
        c.add_argument("--duration", type=float, default=600.0, metavar="S",
                       help="simulated time [s] (default %(default)s; shortened to fit a "
                            "record, see the note printed)")
        c.add_argument("--horizon", type=float, default=60.0, metavar="S",
                       help="MPC prediction horizon [s] (default %(default)s)")
        c.add_argument("--step", type=float, default=0.5, metavar="S",
                       help="MPC step = sampling period [s] (default %(default)s)")
        c.add_argument("--t0", type=float, default=0.0, metavar="S",
                       help="start time on the wave's time axis [s] (default %(default)s)")
        add_sweep_arguments(parser, default_out="runs/estimation-study")

    def seas(self, args: argparse.Namespace) -> list:
        if not (math.isfinite(args.w2) and 0.0 <= args.w2 <= 1.0):
            raise ValueError(f"--w2 {args.w2!r}: expected a weight in [0, 1]")
        if args.estimator_w2 is not None and not (
                math.isfinite(args.estimator_w2) and 0.0 <= args.estimator_w2 <= 1.0):
            raise ValueError(f"--estimator-w2 {args.estimator_w2!r}: expected a weight in "
                             "[0, 1]")
        if args.count < 1:
            raise ValueError(f"--count {args.count!r}: expected a number of seas >= 1")
        return waves_from_args(args, args.count)

    def cases(self, args: argparse.Namespace) -> list:
        ar = {name: value for name, value in (("order", args.ar_order),
                                               ("window_s", args.ar_window),
                                               ("refit_interval_s", args.ar_refit_interval))
              if value is not None}
        self.study = estimation_cases(
            self.waves, args.sensor_sets, args.estimator_models, args.forecasts,
            args.plant_params, duration_s=self.duration, t0=args.t0, horizon_s=args.horizon,
            step_s=args.step, w2=args.w2, estimator_w2=args.estimator_w2, ar_options=ar,
            mpc_options=mpc_options_from_args(args), ros=args.ros)
        return self.study.all_cases()

    def write(self, args, out, results) -> None:
        self.rows = study_rows(self.study, results)
        self.summary = summary_rows(self.rows)
        write_table(out / self.table, self.rows, ROW_COLUMNS)
        write_table(out / "estimation_summary.csv", self.summary, SUMMARY_COLUMNS)
        if args.no_plots:
            return
        what = (f"{seas_title(self.waves)}, {self.duration:g} s, horizon {args.horizon:g} s, "
                f"{self._weights(args)}")
        plot_estimation_nrmse(self.rows, out / "estimation_nrmse.png",
                              title=f"excitation estimate: {what}",
                              target=TARGETS["excitation_nrmse"])
        plot_estimation_energy(self.rows, out / "estimation_energy.png",
                               title=f"controlling from measurements against full "
                                     f"information: {what}")

    @staticmethod
    def _weights(args: argparse.Namespace) -> str:
        if args.estimator_w2 is None or args.estimator_w2 == args.w2:
            return f"w2 = {args.w2:g}"
        return f"w2 = {args.estimator_w2:g} from measurements, {args.w2:g} full information"

    def report(self, args: argparse.Namespace) -> None:
        mismatches = ", ".join(mismatch_label(m) for m in args.plant_params)
        print(f"{self.duration:g} s runs, horizon {args.horizon:g} s, {self._weights(args)}, "
              f"fine plant, mismatch {mismatches}")
        print(format_table(self.rows, [c for c in ROW_COLUMNS
                                       if c not in ("invalid_steps", "fallbacks",
                                                    "solve_ms_median", "delta_rmse_deg_s")]))
        print()
        print(format_table(self.summary, SUMMARY_COLUMNS))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    EstimationStudyCommand().add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    return EstimationStudyCommand().main(args)
