"""``degwec run``: the closed loop through the ROS 2 node processes (see :mod:`.runner`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from degwec_mpc.cli_simulate import (
    _Progress,
    add_output_arguments,
    add_scenario_arguments,
    check_output_arguments,
    print_summary,
    scenario_from_args,
    write_summary,
)

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    system = parser.add_argument_group("ROS system")
    system.add_argument("--realtime", type=float, default=0.0, metavar="FACTOR",
                        help="run in real time scaled by FACTOR (e.g. 1 or 10); default: "
                             "lockstep simulated time, as fast as the solver")
    system.add_argument("--out", metavar="DIR", default="",
                        help="write everything of the run here: DIR/bag (recording), "
                             "DIR/summary.json, DIR/trace.csv, DIR/logs/")
    system.add_argument("--bag", metavar="DIR", default="",
                        help="record all topics into this rosbag2 (MCAP) directory")
    system.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID of the run (default: derived from the pid)")
    system.add_argument("--network", action="store_true",
                        help="allow DDS discovery beyond this host (default: localhost only)")
    system.add_argument("--topic-prefix", default="/degwec", help="namespace of all topics")
    system.add_argument("--plan-timeout", type=float, default=10.0, metavar="S",
                        help="lockstep: wall time the plant waits for a plan before applying "
                             "u = 0 (default %(default)s)")
    system.add_argument("--solve-time-limit", type=float, default=None, metavar="S",
                        help="the MPC's wall-time limit per solve, 0 = none (default: none in "
                             "lockstep, 2 s in real time)")
    system.add_argument("--log-dir", default="", metavar="DIR",
                        help="directory for the nodes' logs (default: a temporary directory)")
    add_output_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from degwec_mpc.closed_loop import write_trace_csv
    from degwec_plant.params import ParameterError
    from degwec_plant.scenario import ScenarioError
    from degwec_plant.waves import WaveError

    from .runner import RunOptions, run_system

    if args.out:
        out = Path(args.out)
        if (out / "bag").exists():
            print(f"degwec run: error: {out / 'bag'} exists already: expected a new --out "
                  "directory (a bag is never overwritten)", file=sys.stderr)
            return 2
        args.bag = args.bag or str(out / "bag")
        args.summary = args.summary or str(out / "summary.json")
        args.trace = args.trace or str(out / "trace.csv")
        args.log_dir = args.log_dir or str(out / "logs")
    try:
        scenario = scenario_from_args(args)
        check_output_arguments(args)
        if args.realtime < 0:
            raise ScenarioError(f"--realtime = {args.realtime!r}: expected a factor > 0")
        options = RunOptions(realtime_factor=args.realtime, bag=args.bag,
                             domain_id=args.domain_id, network=args.network,
                             topic_prefix=args.topic_prefix, plan_timeout_s=args.plan_timeout,
                             solve_time_limit_s=args.solve_time_limit, log_dir=args.log_dir)
        summary = run_system(scenario, options,
                             progress=None if args.quiet else _Progress())
    except (ScenarioError, WaveError, ParameterError, ValueError) as exc:
        print(f"degwec run: error: {exc}", file=sys.stderr)
        return 2
    rows = summary.pop("rows")
    if args.summary:
        write_summary(args.summary, summary)
    if args.trace:
        write_trace_csv(args.trace, rows)
    print_summary(summary)
    for node, figures in summary["nodes"].items():
        print(f"  {node}: " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    if summary["bag"]:
        print(f"recording: {summary['bag']}")
    if summary.get("recorder_error"):
        print(f"degwec run: recording failed: {summary['recorder_error']}", file=sys.stderr)
    if summary["error"]:
        print(f"degwec run: error: {summary['error']}", file=sys.stderr)
        return 1
    if summary.get("recorder_error"):
        return 1
    if summary["interrupted"]:
        print("degwec run: interrupted; the summary holds what was gathered", file=sys.stderr)
        return 130
    return 0
