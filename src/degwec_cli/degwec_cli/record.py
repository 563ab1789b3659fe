"""``degwec record``: record the system's topics into a rosbag2 MCAP bag (Ctrl-C stops).

Runs :class:`~degwec_bag.nodes.recorder_node.RecorderNode` in this process; the same
node is the ``degwec-recorder`` console script (``--ros-args -p bag_path:=...``).
"""

from __future__ import annotations

import argparse

from degwec_bag.writer import (
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_COMPRESSION,
)
from degwec_cli.paths import check_dir
from degwec_ros import topics as itf

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="",
                        help="bag directory to create (default degwec_<date-time>)")
    parser.add_argument("--namespace", default=itf.DEFAULT_NAMESPACE,
                        help="record every topic under this prefix (default %(default)s)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="record only these absolute topic names")
    parser.add_argument("--regex", default="", help="record topics matching this regex")
    parser.add_argument("--exclude", default="", help="never record topics matching this regex")
    parser.add_argument("--no-clock", action="store_true", help="do not record /clock")
    parser.add_argument("--expected-topics", nargs="+", default=[], metavar="TOPIC",
                        help="topics whose subscription makes the status report ready")
    parser.add_argument("--compression", choices=COMPRESSIONS, default=DEFAULT_COMPRESSION,
                        help="MCAP chunk compression (default %(default)s)")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE,
                        help="chunk size [bytes] (default %(default)s)")
    parser.add_argument("--flush-interval", type=float, default=1.0,
                        help="write a chunk at the latest after this many seconds")
    parser.add_argument("--max-bag-size", type=int, default=0,
                        help="split into a new file at this size [bytes] (0: never)")
    parser.add_argument("--max-bag-duration", type=float, default=0.0,
                        help="split into a new file after this much recorded time [s]")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="stamp messages with /clock time (as the system's nodes do)")


def main(args: argparse.Namespace) -> int:
    if args.output:
        check_dir(args.output, "-o")  # before ROS starts: a bad path is refused at once
    from rclpy.parameter import Parameter

    from degwec_bag.nodes.recorder_node import record

    overrides = [
        Parameter("bag_path", value=args.output),
        Parameter("namespace", value=args.namespace),
        Parameter("topic_regex", value=args.regex),
        Parameter("exclude_regex", value=args.exclude),
        Parameter("include_clock", value=not args.no_clock),
        Parameter("compression", value=args.compression),
        Parameter("chunk_size", value=int(args.chunk_size)),
        Parameter("flush_interval_s", value=float(args.flush_interval)),
        Parameter("max_bag_size", value=int(args.max_bag_size)),
        Parameter("max_bag_duration_s", value=float(args.max_bag_duration)),
        Parameter("use_sim_time", value=bool(args.use_sim_time)),
    ]
    if args.topics:
        overrides.append(Parameter("topics", value=list(args.topics)))
    if args.expected_topics:
        overrides.append(Parameter("expected_topics", value=list(args.expected_topics)))
    return record(parameter_overrides=overrides, prog="degwec record: error")
