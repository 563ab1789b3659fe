"""``degwec bag {info,repair} DIR``: inspect a bag, or recover a damaged one or one left by a
killed recorder.  DIR is a bag directory or a run directory holding ``bag/``
(:func:`find_bag`, shared with ``degwec report``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from degwec_bag import BagError, BagReader, repair_bag
from degwec_cli.paths import USAGE_STATUS

__all__ = ["add_arguments", "main", "find_bag", "NotABag"]

_EXPECTED = "expected a bag directory (metadata.yaml, .mcap files) or a run directory holding bag/"


class NotABag(Exception):
    """A path that is neither a bag nor a run directory holding one; ``str()`` is the
    one-line message (a bad input: exit status 2)."""


def _holds_bag(path: Path) -> bool:
    return path.is_dir() and ((path / "metadata.yaml").is_file()
                              or any(p.is_file() for p in path.glob("*.mcap")))


def find_bag(path: str | Path) -> Path:
    """The bag that ``path`` names: ``path`` itself if it holds ``metadata.yaml`` or ``.mcap``
    files, else ``path/bag`` if that does (the output directory of ``degwec run --out``).

    Raises
    ------
    NotABag
        If ``path`` does not exist, is a file, or holds no bag (the message says what was
        expected).
    """
    path = Path(path)
    if not path.exists():
        raise NotABag(f"{path}: no such directory: {_EXPECTED}")
    if not path.is_dir():
        raise NotABag(f"{path}: is a file: {_EXPECTED}")
    if _holds_bag(path):
        return path
    if _holds_bag(path / "bag"):
        return path / "bag"
    raise NotABag(f"{path} holds no bag: {_EXPECTED}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    info = verbs.add_parser("info", help="topics, types, counts, duration of a bag")
    info.add_argument("bag", help="bag directory (or a run directory holding bag/)")
    repair = verbs.add_parser(
        "repair", help="rebuild MCAP index/summary and metadata.yaml after a crash, keeping "
        "every intact chunk of a damaged file")
    repair.add_argument("bag", help="bag directory (or a run directory holding bag/)")
    repair.add_argument("--keep-backup", action="store_true",
                        help="keep each rewritten file as <file>.mcap.orig")


def _info(path: Path) -> int:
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
        bag = find_bag(args.bag)
    except NotABag as exc:
        print(f"degwec bag {args.verb}: error: {exc}", file=sys.stderr)
        return USAGE_STATUS
    try:
        if args.verb == "info":
            return _info(bag)
        report = repair_bag(bag, keep_backup=args.keep_backup)
        print(report.summary())
        return 0
    except BagError as exc:
        print(f"degwec bag {args.verb}: error: {exc}", file=sys.stderr)
        return 1
