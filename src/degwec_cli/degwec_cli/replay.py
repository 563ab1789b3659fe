"""``degwec replay BAG``: republish a bag's messages with the recorded timing.

Runs :class:`~degwec_bag.nodes.replay_node.BagPlayer` in this process (Ctrl-C stops).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory")
    parser.add_argument("-r", "--rate", type=float, default=1.0,
                        help="rate factor (default %(default)s)")
    parser.add_argument("-l", "--loop", action="store_true", help="play in a loop")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="replay only these topics")
    parser.add_argument("--regex", default="", help="replay topics matching this regex")
    parser.add_argument("--exclude", default="", help="skip topics matching this regex")
    parser.add_argument("--start-offset", type=float, default=0.0,
                        help="skip this many seconds of the bag's beginning")
    parser.add_argument("--clock", type=float, nargs="?", const=100.0, default=0.0,
                        metavar="HZ", help="publish /clock from the bag timeline "
                        "(default 100 Hz when given without a value)")
    parser.add_argument("--qos-profile-overrides-path", default="",
                        help="YAML file of per-topic QoS overrides (rosbag2 format)")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="wait up to S seconds for a subscriber on every topic")
    parser.add_argument("--no-progress", action="store_true", help="no progress line")


def main(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    from degwec_bag.nodes.replay_node import run_player

    if args.rate <= 0:
        print(f"degwec replay: error: --rate {args.rate}: expected a positive factor",
              file=sys.stderr)
        return 2
    overrides = [
        Parameter("bag_path", value=args.bag),
        Parameter("rate", value=float(args.rate)),
        Parameter("loop", value=bool(args.loop)),
        Parameter("topic_regex", value=args.regex),
        Parameter("exclude_regex", value=args.exclude),
        Parameter("start_offset_s", value=float(args.start_offset)),
        Parameter("clock_hz", value=float(args.clock)),
        Parameter("qos_overrides_path", value=args.qos_profile_overrides_path),
        Parameter("wait_for_subscribers_s", value=float(args.wait_for_subscribers)),
        Parameter("progress", value=not args.no_progress),
    ]
    if args.topics:
        overrides.append(Parameter("topics", value=list(args.topics)))
    return run_player(parameter_overrides=overrides)
