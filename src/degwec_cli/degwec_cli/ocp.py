"""``degwec ocp``: the ground-truth optimal control problem over a long window.

Solves Problem 2 once over ``[t0, t0 + window]`` (default 320 s, the paper's ground truth) with
perfect knowledge of the wave and writes ``ocp.csv`` (u, states, accumulated J1/J2, excitation
per node), ``ocp.json`` (summary) and ``ocp.png`` into ``--out``.
"""

from __future__ import annotations

import argparse

from degwec_cli.paths import FAILURE_STATUS, check_dir, writing_into
from degwec_cli.study_options import (
    add_wave_arguments,
    error,
    mpc_options_from_args,
    parse_floats,
    waves_from_args,
)
from degwec_experiments.figure_style import format_duration
from degwec_experiments.ground_truth import solve_ground_truth, write_ground_truth
from degwec_experiments.plots import sea_title
from degwec_ros.timegrid import DEFAULT_STEP_S
from degwec_system.options import in_option_words

__all__ = ["add_arguments", "main"]

#: The option of each argument or field the ground truth's messages name.
_OPTIONS = {"window_s": "--window", "horizon_s": "--window", "duration_s": "--window"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_wave_arguments(parser, multiple=False, forecast=False)
    g = parser.add_argument_group("optimal control problem")
    g.add_argument("--t0", type=float, default=0.0, metavar="S",
                   help="start of the window on the wave's time axis [s] (default %(default)s)")
    g.add_argument("--window", type=float, default=320.0, metavar="S",
                   help="length of the window = OCP horizon [s] (default %(default)s)")
    g.add_argument("--step", type=float, default=DEFAULT_STEP_S, metavar="S",
                   help="discretisation step [s] (default %(default)s)")
    g.add_argument("--w2", type=float, default=0.4,
                   help="damage weight, w1 = 1 - w2 (default %(default)s)")
    g.add_argument("--x0", type=parse_floats, default=None, metavar="TH,DE,Z1,Z2,Z3",
                   help="initial state theta, delta, z1, z2, z3 (default: the parameters')")
    g.add_argument("--u0", type=float, default=0.0, help="input at t0 [kV^2] (default 0)")
    g.add_argument("--mpc-option", action="append", default=[], metavar="FIELD=VALUE",
                   help="an MpcConfig field, e.g. solver=fatrop (repeatable)")
    parser.add_argument("--out", metavar="DIR", default="runs/ocp",
                        help="output directory (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true", help="no PNG")


def main(args: argparse.Namespace) -> int:
    try:
        if not 0.0 <= args.w2 <= 1.0:
            raise ValueError(f"--w2 {args.w2!r}: expected a number in [0, 1]")
        wave = waves_from_args(args, 1)[0]
        options = mpc_options_from_args(args)
        check_dir(args.out, "--out")
        gt = solve_ground_truth(wave, t0=args.t0, window_s=args.window, step_s=args.step,
                                weights=(1.0 - args.w2, args.w2), x0=args.x0, u0=args.u0,
                                mpc_options=options)
    except ValueError as exc:  # the ground truth names its arguments: name the options
        return error("ocp", in_option_words(str(exc), options=_OPTIONS))
    except OSError as exc:  # checked paths, so a failure while working
        return error("ocp", exc, FAILURE_STATUS)
    with writing_into(args.out, "--out"):
        paths = write_ground_truth(gt, args.out, plot=not args.no_plots,
                                   sea=sea_title(wave))
    s = gt.summary()
    print(f"OCP over [{s['t0_s']:g}, {s['t0_s'] + s['window_s']:g}] s ({s['n_intervals']} "
          f"intervals) on {wave.label}, w2 = {args.w2:g}: {s['status']} after "
          f"{s['iterations']} iterations, build {format_duration(s['build_time_s'])}, solve "
          f"{format_duration(s['solve_time_s'])}")
    print(f"J1 = {s['J1_MJ']:.6f} MJ (with storage {s['J1_with_storage_MJ']:.6f} MJ), "
          f"J2 = {s['J2']:.6g}")
    print("wrote " + ", ".join(paths.values()))
    return 0 if gt.success else 1
