"""``degwec horizon-study``: MPC horizons against the ground-truth OCP over one window.

One ground-truth OCP over the window (default 320 s) and one nominal closed loop per horizon
(default: 10..77 s as in the paper) over the same window; prints and writes the deviation of
u_MPC from u_OCP (MAE, L2 norm, RMS), the energy difference and the solve times per horizon
(``horizon_study.csv/.json/.png``), and the inputs/angles of two horizons next to the ground
truth (``horizon_comparison.png``).
"""

from __future__ import annotations

import argparse
import sys

from degwec_cli.study import Study
from degwec_cli.study_options import (
    add_sweep_arguments,
    add_wave_arguments,
    format_table,
    mpc_options_from_args,
    parse_floats,
    waves_from_args,
    write_table,
)
from degwec_experiments.figure_style import format_duration
from degwec_experiments.ground_truth import GroundTruth, write_ground_truth
from degwec_experiments.horizon_study import (
    PAPER_HORIZONS_S,
    ROW_COLUMNS,
    analyse,
    closed_loop_inputs,
    horizon_cases,
)
from degwec_experiments.plots import plot_horizon_comparison, plot_horizon_study, sea_title
from degwec_experiments.sweep import wave_name
from degwec_ros.timegrid import DEFAULT_HORIZON_S, DEFAULT_STEP_S

__all__ = ["add_arguments", "main", "HorizonStudy"]


class HorizonStudy(Study):
    """``degwec horizon-study`` on the :class:`~degwec_cli.study.Study` skeleton (one window,
    no duration to fit)."""

    command = "horizon-study"
    table = "horizon_study.csv"
    fits_duration = False

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_wave_arguments(parser, multiple=False)
        g = parser.add_argument_group("horizon study")
        g.add_argument("--horizons", type=parse_floats, default=list(PAPER_HORIZONS_S),
                       metavar="H1,H2,...", help="MPC horizons [s] (default: 10..42 by 2, "
                       "then 45, 47, ..., 77, the paper's)")
        g.add_argument("--window", type=float, default=320.0, metavar="S",
                       help="window = ground-truth horizon = closed-loop duration [s] "
                            "(default %(default)s)")
        g.add_argument("--t0", type=float, default=0.0, metavar="S",
                       help="start of the window on the wave's time axis [s] "
                            "(default %(default)s)")
        g.add_argument("--step", type=float, default=DEFAULT_STEP_S, metavar="S",
                       help="MPC step = sampling period [s] (default %(default)s)")
        g.add_argument("--w2", type=float, default=0.4,
                       help="damage weight of OCP and MPC, w1 = 1 - w2 (default %(default)s)")
        g.add_argument("--compare", type=parse_floats, default=[12.0, DEFAULT_HORIZON_S],
                       metavar="H1,H2",
                       help="horizons shown next to the ground truth (default 12,60)")
        add_sweep_arguments(parser, default_out="runs/horizon-study")

    def seas(self, args: argparse.Namespace) -> list:
        waves = waves_from_args(args, 1)[:1]
        self.options = mpc_options_from_args(args)
        return waves

    def cases(self, args: argparse.Namespace) -> list:
        self.gt_case, self.loops = horizon_cases(
            self.waves[0], args.horizons, window_s=args.window, t0=args.t0, step_s=args.step,
            w2=args.w2, mpc_options=self.options, ocp_options=self.options, ros=args.ros)
        return [self.gt_case, *self.loops.values()]

    def write(self, args, out, results) -> None:
        gt = self.gt = GroundTruth.from_dict(results[self.gt_case.key]["result"])
        by_h = {h: results[c.key]["result"] for h, c in self.loops.items()}
        self.rows = analyse(gt, by_h, args.step)
        sea = sea_title(self.waves[0])
        write_table(out / self.table, self.rows, ROW_COLUMNS)
        write_ground_truth(gt, out, stem="ocp", plot=not args.no_plots, sea=sea)
        if not args.no_plots:
            title = (f"MPC against the ground-truth OCP\n{sea}, [{args.t0:g}, "
                     f"{args.t0 + args.window:g}] s, w2 = {args.w2:g}, nominal plant")
            plot_horizon_study(self.rows, out / "horizon_study.png", title=title)
            shown = [h for h in args.compare if h in by_h]
            missing = [h for h in args.compare if h not in by_h]
            if missing:
                left = ",".join(f"{h:g}" for h in missing)
                print(f"degwec horizon-study: note: --compare {left} not among the horizons "
                      f"run ({', '.join(f'{h:g}' for h in by_h)} s): left out of "
                      "horizon_comparison.png", file=sys.stderr)
            if shown:
                plot_horizon_comparison(
                    gt, {h: closed_loop_inputs(by_h[h]) for h in shown},
                    {h: [gt.xi[0, 0], *by_h[h]["trace"]["theta_rad"]] for h in shown},
                    out / "horizon_comparison.png", title=title)

    def report(self, args: argparse.Namespace) -> None:
        gt = self.gt
        print(f"ground truth on {wave_name(self.waves[0])}, [{args.t0:g}, "
              f"{args.t0 + args.window:g}] s, w2 = {args.w2:g}: J1 = {gt.J1_MJ:.6f} MJ, "
              f"J2 = {gt.J2:.6g} ({gt.status}, solve {format_duration(gt.solve_time_s)})")
        print(format_table(self.rows, ("horizon_s", "MAE_kV2", "L2_kV2_sqrt_s",
                                       "MAE_interior_kV2", "J1_MJ", "energy_diff_pct", "J2",
                                       "objective_gap_pct", "solve_ms_median",
                                       "solve_ms_p95")))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    HorizonStudy().add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    return HorizonStudy().main(args)
