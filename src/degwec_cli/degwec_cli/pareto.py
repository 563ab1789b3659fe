"""``degwec pareto``: fixed-weight MPC over a list of damage weights, one front per sea.

Default weights: the supervisor's 15 weights ``w2 = 1 - linspace(0.05, 0.95, 15)`` plus the
extreme points 0.01 and 0.99.  Writes ``pareto_front.csv/.json`` (J1, J2, energy and solve
times per wave and weight) and ``pareto_front.png``.
"""

from __future__ import annotations

import argparse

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
    is_monotone,
    pareto_cases,
)
from degwec_experiments.plots import plot_pareto, seas_title

__all__ = ["add_arguments", "main", "ParetoStudy"]


class ParetoStudy(Study):
    """``degwec pareto`` on the :class:`~degwec_cli.study.Study` skeleton."""

    command = "pareto"
    table = "pareto_front.csv"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_wave_arguments(parser, multiple=True)
        parser.add_argument("--count", type=int, default=2, metavar="N",
                            help="number of seas when no columns/seeds are given (default 2)")
        parser.add_argument("--w2", type=parse_floats, default=list(PAPER_W2),
                            metavar="W,W,...",
                            help="damage weights (default: the 15 of the paper + 0.01 and "
                                 "0.99)")
        add_loop_arguments(parser, duration=3000.0)
        add_sweep_arguments(parser, default_out="runs/pareto")

    def seas(self, args: argparse.Namespace) -> list:
        if not all(0.0 <= w <= 1.0 for w in args.w2):
            raise ValueError(f"--w2 {args.w2!r}: expected weights in [0, 1]")
        return waves_from_args(args, args.count)

    def cases(self, args: argparse.Namespace) -> list:
        self.front = pareto_cases(self.waves, args.w2, duration_s=self.duration, t0=args.t0,
                                  horizon_s=args.horizon, step_s=args.step, plant=args.plant,
                                  mpc_options=mpc_options_from_args(args), ros=args.ros)
        return list(self.front.values())

    def write(self, args, out, results) -> None:
        self.rows = front_rows(self.front, results)
        write_table(out / self.table, self.rows, FRONT_COLUMNS)
        if not args.no_plots:
            plot_pareto(self.rows, out / "pareto_front.png",
                        title=f"fixed-weight MPC: {seas_title(self.waves)}, "
                              f"{self.duration:g} s, horizon {args.horizon:g} s, "
                              f"{args.plant} plant")

    def report(self, args: argparse.Namespace) -> None:
        print(format_table(self.rows, FRONT_COLUMNS))
        for wave, spread in energy_spread_pct(self.rows).items():
            print(f"{wave}: energy spread over the weights {spread:.2f} %")
        print(f"front monotone (more damage weight -> less damage): "
              f"{is_monotone(self.rows)}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    ParetoStudy().add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    return ParetoStudy().main(args)
