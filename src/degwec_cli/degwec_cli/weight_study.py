"""``degwec weight-study``: the weight supervisors for several seas and damage targets.

Default: three stationary seas, both supervisors (the paper's heuristic and the budget rule),
J_d = 0.3 and 0.5, t_bd = the run's end (3000 s, or what the record allows), evaluation every
25 s, initial index 6; plus the fixed-weight front of the first sea (the paper's Fig. 5).
``--sea-schedules`` adds seas whose state changes over the run.  Writes ``weight_study.csv/
.json`` (damage at t_bd vs target, energy, best admissible fixed weight),
``weight_summary.csv`` (per supervisor), ``weight_study.png`` (sea state, damage, weight index
and energy over time, a column per sea: the paper's Fig. 4), ``weight_front.csv`` and
``weight_vs_front.png`` (a panel per sea with a front: the paper's Fig. 5).
"""

from __future__ import annotations

import argparse

from degwec_cli.simulate import forecast_from_args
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
from degwec_experiments.pareto import (
    FRONT_COLUMNS,
    PAPER_W2,
    energy_spread_pct,
    front_rows,
    pareto_cases,
)
from degwec_experiments.plots import plot_weight_front, plot_weight_study, seas_title
from degwec_experiments.sweep import wave_name
from degwec_experiments.weight_study import (
    SUMMARY_COLUMNS,
    TABLE_COLUMNS,
    adaptive_cases,
    adaptive_rows,
    sea_state_series,
    supervisor_summary,
    target_energy_differences,
)
from degwec_plant.wave_spec import WaveSpec
from degwec_weight_ctrl.budget import SUPERVISORS

__all__ = ["add_arguments", "main", "WeightStudy"]


def _supervisors(text: str) -> list[str]:
    names = [v.strip() for v in text.split(",") if v.strip()]
    bad = [n for n in names if n not in SUPERVISORS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a comma-separated list of {', '.join(SUPERVISORS)}")
    return list(dict.fromkeys(names))


def _front_count(text: str) -> int:
    if text == "all":
        return -1
    try:
        value = int(text)
    except ValueError:
        value = -2
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of seas >= 0 or 'all'")
    return value


def _paths(text: str) -> list[str]:
    paths = [v.strip() for v in text.split(",") if v.strip()]
    if not paths:
        raise argparse.ArgumentTypeError(f"{text!r}: expected FILE[,FILE...]")
    return paths


def _changing_seas(args: argparse.Namespace) -> list:
    """One generated sea per ``--sea-schedules`` file, with the scale and forecast options."""
    if args.schedule_seed < 0:
        raise ValueError(f"--schedule-seed {args.schedule_seed}: expected an integer >= 0")
    return [WaveSpec(seed=args.schedule_seed, scale=args.wave_scale, sea_schedule=path,
                     **forecast_from_args(args)) for path in args.sea_schedules]


class WeightStudy(Study):
    """``degwec weight-study`` on the :class:`~degwec_cli.study.Study` skeleton."""

    command = "weight-study"
    table = "weight_study.csv"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_wave_arguments(parser, multiple=True)
        parser.add_argument("--count", type=int, default=3, metavar="N",
                            help="number of stationary seas when no columns/seeds are given "
                                 "(default 3; 0 = only the --sea-schedules seas)")
        g = parser.add_argument_group("changing seas")
        g.add_argument("--sea-schedules", type=_paths, default=[], metavar="FILE,...",
                       help="add one generated sea per sea-state schedule (YAML or CSV, see the "
                            "docs/model.md), after the stationary seas")
        g.add_argument("--schedule-seed", type=int, default=1, metavar="S",
                       help="seed of the --sea-schedules seas (default %(default)s)")
        g = parser.add_argument_group("weight controller")
        g.add_argument("--supervisors", type=_supervisors, default=["heuristic", "budget"],
                       metavar="NAME,...",
                       help="weight supervisors to compare: heuristic (the paper's), budget "
                            "(default: both)")
        g.add_argument("--targets", type=parse_floats, default=[0.3, 0.5], metavar="JD1,JD2",
                       help="damage targets J_d (default 0.3,0.5)")
        g.add_argument("--target-time", type=float, default=0.0, metavar="T_BD",
                       help="t_bd [s] (default: the end of the run)")
        g.add_argument("--eval-every", type=float, default=25.0, metavar="S",
                       help="evaluation interval [s] (default %(default)s)")
        g.add_argument("--initial-index", type=int, default=6, metavar="I",
                       help="initial weight index 1..15 (default %(default)s)")
        g.add_argument("--front-waves", type=_front_count, default=1, metavar="N",
                       help="compute the fixed-weight front for the first N seas, or 'all' "
                            "(default 1; 0 = none)")
        g.add_argument("--front-w2", type=parse_floats, default=list(PAPER_W2), metavar="W,...",
                       help="weights of the fixed-weight front (default: the paper's 17)")
        add_loop_arguments(parser, duration=3000.0)
        add_sweep_arguments(parser, default_out="runs/weight-study")

    def seas(self, args: argparse.Namespace) -> list:
        if args.count < 0:
            raise ValueError(f"--count {args.count}: expected a number of seas >= 0")
        waves = waves_from_args(args, args.count) + _changing_seas(args)
        if not waves:
            raise ValueError("no sea: expected --count N > 0, --seeds, --wave-columns or "
                             "--sea-schedules")
        return waves

    def cases(self, args: argparse.Namespace) -> list:
        duration = self.duration
        self.target_time = args.target_time or duration
        options = mpc_options_from_args(args)
        self.adaptive = adaptive_cases(
            self.waves, args.targets, duration_s=duration, target_time_s=self.target_time,
            supervisors=args.supervisors, t0=args.t0, horizon_s=args.horizon, step_s=args.step,
            plant=args.plant, eval_every_s=args.eval_every, initial_index=args.initial_index,
            mpc_options=options, ros=args.ros)
        self.front_waves = (self.waves if args.front_waves < 0
                            else self.waves[:args.front_waves])
        self.fixed = pareto_cases(self.front_waves, args.front_w2, duration_s=duration,
                                  t0=args.t0, horizon_s=args.horizon, step_s=args.step,
                                  plant=args.plant, mpc_options=options, ros=args.ros)
        return [*self.adaptive.values(), *self.fixed.values()]

    def write(self, args, out, results) -> None:
        duration, target_time = self.duration, self.target_time
        front = self.front = front_rows(self.fixed, results)
        rows = self.rows = adaptive_rows(self.adaptive, results, front)
        self.summary = supervisor_summary(rows)
        write_table(out / self.table, rows, TABLE_COLUMNS)
        write_table(out / "weight_summary.csv", self.summary, SUMMARY_COLUMNS)
        if front:
            write_table(out / "weight_front.csv", front, FRONT_COLUMNS)
        if args.no_plots:
            return
        traces = {k: results[c.key]["result"]["trace"] for k, c in self.adaptive.items()}
        states = {wave_name(w): sea_state_series(w, args.t0, duration) for w in self.waves}
        plot_weight_study(
            traces, out / "weight_study.png", sea_states=states,
            budget_lines={jd: (args.t0, target_time) for jd in args.targets},
            title=f"adaptive weights ({', '.join(args.supervisors)}): "
                  f"{seas_title(self.waves)}, {duration:g} s\nt_bd = {target_time:g} s, "
                  f"evaluation every {args.eval_every:g} s, initial index "
                  f"{args.initial_index}")
        if front:
            plot_weight_front(front, rows, out / "weight_vs_front.png",
                              title=f"adaptive against fixed weights: "
                                    f"{seas_title(self.front_waves)}, {duration:g} s, "
                                    f"t_bd = {target_time:g} s")

    def report(self, args: argparse.Namespace) -> None:
        print(f"{self.duration:g} s runs, t_bd = {self.target_time:g} s, evaluation every "
              f"{args.eval_every:g} s")
        print(format_table(self.rows, TABLE_COLUMNS))
        print(format_table(self.summary, SUMMARY_COLUMNS))
        for (wave, supervisor), diff in target_energy_differences(self.rows).items():
            print(f"{wave}, {supervisor}: energy of the highest target minus the lowest: "
                  f"{diff:.2f} %")
        for wave, spread in energy_spread_pct(self.front).items():
            print(f"{wave}: fixed-weight energy spread {spread:.2f} %")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    WeightStudy().add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    return WeightStudy().main(args)
