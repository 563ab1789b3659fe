"""``degwec pareto``: fixed-weight MPC over a list of damage weights, one front per sea.

Default weights: the supervisor's 15 weights ``w2 = 1 - linspace(0.05, 0.95, 15)`` plus the
extreme points 0.01 and 0.99.  Writes ``pareto_front.csv/.json`` (J1, J2, energy and solve
times per wave and weight) and ``pareto_front.png``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from degwec_cli.study_options import (
        add_loop_arguments,
        add_sweep_arguments,
        add_wave_arguments,
        parse_floats,
    )
    from degwec_experiments.pareto import PAPER_W2

    add_wave_arguments(parser, multiple=True)
    parser.add_argument("--count", type=int, default=2, metavar="N",
                        help="number of seas when no columns/seeds are given (default 2)")
    parser.add_argument("--w2", type=parse_floats, default=list(PAPER_W2), metavar="W,W,...",
                        help="damage weights (default: the 15 of the paper + 0.01 and 0.99)")
    add_loop_arguments(parser, duration=3000.0)
    add_sweep_arguments(parser, default_out="degwec_pareto")


def main(args: argparse.Namespace) -> int:
    import sys

    from degwec_cli.paths import check_dir, writing_into
    from degwec_cli.study_options import (
        error,
        fit_duration,
        format_table,
        mpc_options_from_args,
        run_sweep,
        waves_from_args,
        write_table,
    )
    from degwec_experiments.pareto import (
        FRONT_COLUMNS,
        energy_spread_pct,
        front_rows,
        is_monotone,
        pareto_cases,
    )
    from degwec_experiments.sweep import SweepError

    try:
        if not all(0.0 <= w <= 1.0 for w in args.w2):
            raise ValueError(f"--w2 {args.w2!r}: expected weights in [0, 1]")
        waves = waves_from_args(args, args.count)
        check_dir(args.out, "--out")
        duration, note = fit_duration(waves, args.t0, args.duration, args.horizon, args.step)
        if note:
            print(note, file=sys.stderr)
        cases = pareto_cases(waves, args.w2, duration_s=duration, t0=args.t0,
                             horizon_s=args.horizon, step_s=args.step, plant=args.plant,
                             mpc_options=mpc_options_from_args(args), ros=args.ros)
        results = run_sweep(list(cases.values()), args)
    except (ValueError, OSError, SweepError) as exc:
        return error("pareto", exc)
    rows = front_rows(cases, results)
    with writing_into(args.out, "--out") as out:
        write_table(out / "pareto_front.csv", rows, FRONT_COLUMNS)
        if not args.no_plots:
            from degwec_experiments.plots import plot_pareto, seas_title

            plot_pareto(rows, out / "pareto_front.png",
                        title=f"fixed-weight MPC: {seas_title(waves)}, {duration:g} s, "
                              f"horizon {args.horizon:g} s, {args.plant} plant")
    print(format_table(rows, FRONT_COLUMNS))
    for wave, spread in energy_spread_pct(rows).items():
        print(f"{wave}: energy spread over the weights {spread:.2f} %")
    print(f"front monotone (more damage weight -> less damage): "
          f"{is_monotone(rows)}")
    print(f"wrote {out / 'pareto_front.csv'} (+ .json, .png)")
    return 0
