"""``degwec forecast-study``: closed loops with the perfect, a noisy and the causal AR forecast.

Default: two seas, horizons 10, 20, 30, 45, 60 s, the models perfect, noisy (10 % error at the
end of the horizon) and ar (the AR forecaster's defaults), 600 s, fixed w2 = 0.4, nominal
plant.  Per (sea, model, horizon): energy, damage, the objective w1 J1 + w2 J2, the energy
and objective against the perfect forecast, and the forecast skill per lead band.  Writes
``forecast_study.csv/.json``, ``forecast_study.png`` (energy against the perfect forecast and
the objective vs horizon), ``forecast_skill.png`` (skill vs lead time at the longest horizon)
and, with ``--adaptive``, ``forecast_damage.png`` (damage and weight index over time).
"""

from __future__ import annotations

import argparse
import math

from degwec_cli.simulate import add_forecast_arguments
from degwec_cli.study import Study
from degwec_cli.study_options import (
    add_loop_arguments,
    add_sweep_arguments,
    add_wave_arguments,
    format_table,
    mpc_options_from_args,
    parse_floats,
    waves_from_args,
    write_table,
)
from degwec_experiments.forecast_study import (
    DEFAULT_HORIZONS_S,
    FORECAST_MODELS,
    best_horizon,
    columns_for,
    forecast_cases,
    study_rows,
)
from degwec_experiments.plots import (
    plot_forecast_damage,
    plot_forecast_skill,
    plot_forecast_study,
    seas_title,
)
from degwec_weight_ctrl.budget import SUPERVISORS

__all__ = ["add_arguments", "main", "ForecastStudy"]


def _models(text: str) -> list[str]:
    models = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in models if m not in FORECAST_MODELS]
    if not models or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected comma-separated forecast models out of "
            f"{','.join(FORECAST_MODELS)}")
    return models


def _ar_options(args: argparse.Namespace) -> dict:
    return {"order": args.ar_order, "window_s": args.ar_window,
            "fit_interval_s": args.ar_fit_interval,
            "refit_interval_s": args.ar_refit_interval, "ridge": args.ar_ridge}


class ForecastStudy(Study):
    """``degwec forecast-study`` on the :class:`~degwec_cli.study.Study` skeleton (the
    duration fits the longest horizon)."""

    command = "forecast-study"
    table = "forecast_study.csv"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_wave_arguments(parser, multiple=True, forecast=False)  # the models are a list here
        parser.add_argument("--count", type=int, default=2, metavar="N",
                            help="number of seas when no columns/seeds are given (default 2)")
        g = parser.add_argument_group("forecasts")
        g.add_argument("--horizons", type=parse_floats, default=list(DEFAULT_HORIZONS_S),
                       metavar="H1,H2,...", help="MPC horizons [s] (default 10,20,30,45,60)")
        g.add_argument("--forecasts", type=_models, default=list(FORECAST_MODELS),
                       metavar="M1,M2,...", help="forecast models out of perfect, noisy, ar "
                       "(default: all three; perfect always runs, the reference)")
        add_forecast_arguments(g, model=False, forecast_error=0.1)
        g.add_argument("--skill-from", type=float, default=0.0, metavar="S",
                       help="score the forecasts made from t0 + S on (default 0: the whole run; "
                            "e.g. 120 leaves out the AR model's warm-up, 72 s of history with "
                            "the defaults)")
        w = parser.add_argument_group("weights")
        w.add_argument("--w2", type=float, default=0.4,
                       help="fixed damage weight, w1 = 1 - w2, and the weights of the objective "
                            "column (default %(default)s)")
        w.add_argument("--adaptive", action="store_true",
                       help="run the adaptive weight supervisor instead of the fixed --w2")
        w.add_argument("--supervisor", choices=SUPERVISORS, default="heuristic",
                       help="rule of --adaptive: heuristic (the paper's) or budget "
                            "(default %(default)s)")
        w.add_argument("--target", type=float, default=0.3, metavar="J_D",
                       help="damage target J_d of --adaptive (default %(default)s)")
        w.add_argument("--target-time", type=float, default=0.0, metavar="T_BD",
                       help="t_bd of --adaptive [s] (default: the end of the run)")
        w.add_argument("--eval-every", type=float, default=25.0, metavar="S",
                       help="evaluation interval of --adaptive [s] (default %(default)s)")
        w.add_argument("--initial-index", type=int, default=6, metavar="I",
                       help="initial weight index 1..15 of --adaptive (default %(default)s)")
        add_loop_arguments(parser, duration=600.0, horizon=False)
        add_sweep_arguments(parser, default_out="runs/forecast-study")

    def seas(self, args: argparse.Namespace) -> list:
        if not (math.isfinite(args.forecast_error) and args.forecast_error >= 0):
            raise ValueError(f"--forecast-error {args.forecast_error!r}: expected a finite "
                             "relative error >= 0")
        waves = waves_from_args(args, args.count)
        if not (math.isfinite(args.skill_from) and 0 <= args.skill_from < args.duration):
            raise ValueError(f"--skill-from {args.skill_from!r}: expected a time in "
                             f"[0, --duration = {args.duration:g}) s")
        return waves

    def horizon_s(self, args: argparse.Namespace) -> float:
        return max(args.horizons)

    def cases(self, args: argparse.Namespace) -> list:
        self.target_time = target_time = args.target_time or self.duration
        self.study = forecast_cases(
            self.waves, args.horizons, args.forecasts, duration_s=self.duration, t0=args.t0,
            step_s=args.step, plant=args.plant, w2=args.w2, adaptive=args.adaptive,
            damage_target=args.target, target_time_s=target_time,
            eval_every_s=args.eval_every, initial_index=args.initial_index,
            supervisor=args.supervisor, forecast_error=args.forecast_error,
            forecast_seed=args.forecast_seed,
            ar_options=_ar_options(args), mpc_options=mpc_options_from_args(args),
            ros=args.ros)
        return list(self.study.values())

    def write(self, args, out, results) -> None:
        rows = self.rows = study_rows(self.study, results, args.w2, adaptive=args.adaptive,
                                      skill_from_s=args.skill_from)
        self.columns = columns_for(rows, args.adaptive)
        self.weights = (f"adaptive (J_d = {args.target:g}, t_bd = {self.target_time:g} s, "
                        f"evaluation every {args.eval_every:g} s, initial index "
                        f"{args.initial_index})" if args.adaptive else f"w2 = {args.w2:g}")
        write_table(out / self.table, rows, self.columns)
        if args.no_plots:
            return
        what = (f"{seas_title(self.waves)}, {self.duration:g} s, {self.weights}, "
                f"{args.plant} plant, noisy error {args.forecast_error:g}")
        plot_forecast_study(rows, out / "forecast_study.png",
                            title=f"perfect, noisy and AR forecasts: {what}")
        since = f" from t0 + {args.skill_from:g} s" if args.skill_from else ""
        plot_forecast_skill(rows, out / "forecast_skill.png",
                            title=f"skill of the forecasts the MPC received{since}, "
                                  f"horizon {max(args.horizons):g} s: {what}")
        if args.adaptive:
            longest = max(args.horizons)
            traces = {(w, m): results[c.key]["result"]["trace"]
                      for (w, m, h), c in self.study.items() if h == longest}
            plot_forecast_damage(traces, {w: args.target for w, _ in traces},
                                 out / "forecast_damage.png",
                                 title=f"adaptive weights, horizon {longest:g} s: {what}")

    def report(self, args: argparse.Namespace) -> None:
        rows = self.rows
        print(f"{self.duration:g} s runs, {self.weights}, {args.plant} plant")
        print(format_table(rows, [c for c in self.columns
                                  if c not in ("duration_s", "fallbacks")]))
        for wave in sorted({r["wave"] for r in rows}):
            # per forecast, the horizon at which it harvested most (not a ranking of models)
            for model in sorted({r["forecast"] for r in rows}):
                best = best_horizon(rows, wave, model)
                energy = max(r["energy_MJ"] for r in rows
                             if r["wave"] == wave and r["forecast"] == model)
                print(f"{wave}, {model} forecast: its most energy at horizon {best:g} s "
                      f"({energy:.4f} MJ)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    ForecastStudy().add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    return ForecastStudy().main(args)
