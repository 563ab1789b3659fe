"""``degwec bag {info,repair} DIR``: inspect a bag, or recover one left by a killed recorder."""

from __future__ import annotations

import argparse
import sys

from degwec_bag import BagError, BagReader, repair_bag

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    info = verbs.add_parser("info", help="topics, types, counts, duration of a bag")
    info.add_argument("bag", help="bag directory")
    repair = verbs.add_parser(
        "repair", help="rebuild MCAP index/summary and metadata.yaml after a crash")
    repair.add_argument("bag", help="bag directory")
    repair.add_argument("--keep-backup", action="store_true",
                        help="keep each rewritten file as <file>.mcap.orig")


def _info(path: str) -> int:
    with BagReader(path) as reader:
        meta = reader.metadata
        print(f"bag:        {reader.path}")
        print(f"storage:    {meta.storage_identifier} (rosbag2 version {meta.version}, "
              f"{meta.ros_distro})")
        print(f"files:      {', '.join(f.path for f in meta.files)}")
        print(f"duration:   {meta.duration_ns * 1e-9:.3f} s")
        print(f"start:      {meta.starting_time_ns * 1e-9:.3f} s")
        print(f"messages:   {meta.message_count}")
        width = max((len(t.name) for t in meta.topics), default=10)
        for t in meta.topics:
            qos = ", ".join(f"{q['reliability']}/{q['durability']}"
                            for q in t.offered_qos_profiles) or "-"
            print(f"  {t.name:<{width}}  {t.type:<36} {t.message_count:>8}  qos: {qos}")
    return 0


def main(args: argparse.Namespace) -> int:
    try:
        if args.verb == "info":
            return _info(args.bag)
        report = repair_bag(args.bag, keep_backup=args.keep_backup)
        print(report.summary())
        return 0
    except BagError as exc:
        print(f"degwec bag {args.verb}: error: {exc}", file=sys.stderr)
        return 1
