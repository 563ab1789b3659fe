"""``degwec weight-study``: the adaptive weight controller for several seas and damage targets.

Default: three seas, J_d = 0.3 and 0.5, t_bd = the run's end (3000 s, or what the record
allows), evaluation every 25 s, initial index 6; plus the fixed-weight front of the first sea
(the paper's last figure).  Writes ``weight_study.csv/.json`` (damage vs target, energy, best
admissible fixed weight), ``weight_study.png`` (damage, weight index and energy over time, a
column per sea), ``weight_front.csv`` and ``weight_vs_front.png``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from degwec_bringup.experiments.options import (
        add_loop_arguments,
        add_sweep_arguments,
        add_wave_arguments,
        parse_floats,
    )
    from degwec_bringup.experiments.pareto import PAPER_W2
    from degwec_plant.scenario import SUPERVISORS

    add_wave_arguments(parser, multiple=True)
    parser.add_argument("--count", type=int, default=3, metavar="N",
                        help="number of seas when no columns/seeds are given (default 3)")
    g = parser.add_argument_group("weight controller")
    g.add_argument("--targets", type=parse_floats, default=[0.3, 0.5], metavar="JD1,JD2",
                   help="damage targets J_d (default 0.3,0.5)")
    g.add_argument("--target-time", type=float, default=0.0, metavar="T_BD",
                   help="t_bd [s] (default: the end of the run)")
    g.add_argument("--eval-every", type=float, default=25.0, metavar="S",
                   help="evaluation interval [s] (default %(default)s)")
    g.add_argument("--initial-index", type=int, default=6, metavar="I",
                   help="initial weight index 1..15 (default %(default)s)")
    g.add_argument("--supervisor", choices=SUPERVISORS, default="heuristic",
                   help="rule of the adaptive runs: heuristic (the paper's) or budget "
                        "(default %(default)s)")
    g.add_argument("--front-waves", type=int, default=1, metavar="N",
                   help="compute the fixed-weight front for the first N seas (default 1; "
                        "0 = none)")
    g.add_argument("--front-w2", type=parse_floats, default=list(PAPER_W2), metavar="W,...",
                   help="weights of the fixed-weight front (default: the paper's 17)")
    add_loop_arguments(parser, duration=3000.0)
    add_sweep_arguments(parser, default_out="degwec_weight_study")


def main(args: argparse.Namespace) -> int:
    import sys

    from degwec_bringup.cli.paths import check_dir, writing_into
    from degwec_bringup.experiments.options import (
        error,
        fit_duration,
        format_table,
        mpc_options_from_args,
        run_sweep,
        waves_from_args,
        write_table,
    )
    from degwec_bringup.experiments.pareto import (
        FRONT_COLUMNS,
        energy_spread_pct,
        front_rows,
        pareto_cases,
    )
    from degwec_bringup.experiments.sweep import SweepError
    from degwec_bringup.experiments.weight_study import (
        TABLE_COLUMNS,
        adaptive_cases,
        adaptive_rows,
        target_energy_differences,
    )

    try:
        waves = waves_from_args(args, args.count)
        check_dir(args.out, "--out")
        duration, note = fit_duration(waves, args.t0, args.duration, args.horizon, args.step)
        if note:
            print(note, file=sys.stderr)
        target_time = args.target_time or duration
        options = mpc_options_from_args(args)
        adaptive = adaptive_cases(
            waves, args.targets, duration_s=duration, target_time_s=target_time, t0=args.t0,
            horizon_s=args.horizon, step_s=args.step, plant=args.plant,
            eval_every_s=args.eval_every, initial_index=args.initial_index,
            supervisor=args.supervisor, mpc_options=options, ros=args.ros)
        fixed = pareto_cases(waves[:max(0, args.front_waves)], args.front_w2,
                             duration_s=duration, t0=args.t0, horizon_s=args.horizon,
                             step_s=args.step, plant=args.plant, mpc_options=options,
                             ros=args.ros)
        results = run_sweep([*adaptive.values(), *fixed.values()], args)
    except (ValueError, OSError, SweepError) as exc:
        return error("weight-study", exc)
    front = front_rows(fixed, results)
    rows = adaptive_rows(adaptive, results, front)
    with writing_into(args.out, "--out") as out:
        write_table(out / "weight_study.csv", rows, TABLE_COLUMNS)
        if front:
            write_table(out / "weight_front.csv", front, FRONT_COLUMNS)
        if not args.no_plots:
            from degwec_bringup.experiments.plots import plot_pareto, plot_weight_study, seas_title

            traces = {k: results[c.key]["result"]["trace"] for k, c in adaptive.items()}
            plot_weight_study(traces, out / "weight_study.png",
                              title=f"adaptive weights: {seas_title(waves)}, {duration:g} s\n"
                                    f"t_bd = {target_time:g} s, evaluation every "
                                    f"{args.eval_every:g} s, initial index "
                                    f"{args.initial_index}")
            if front:
                front_waves = {r["wave"] for r in front}
                points = [{**r, "J1_MJ": -r["energy_MJ"]} for r in rows
                          if r["wave"] in front_waves]
                plot_pareto(front, out / "weight_vs_front.png", adaptive=points,
                            title=f"adaptive against fixed weights: "
                                  f"{seas_title(waves[:args.front_waves])}, {duration:g} s, "
                                  f"t_bd = {target_time:g} s")
    print(f"{duration:g} s runs, t_bd = {target_time:g} s, evaluation every "
          f"{args.eval_every:g} s")
    print(format_table(rows, TABLE_COLUMNS))
    for wave, diff in target_energy_differences(rows).items():
        print(f"{wave}: energy of the highest target minus the lowest: {diff:.2f} %")
    for wave, spread in energy_spread_pct(front).items():
        print(f"{wave}: fixed-weight energy spread {spread:.2f} %")
    print(f"wrote {out / 'weight_study.csv'} (+ .json, .png)")
    return 0
