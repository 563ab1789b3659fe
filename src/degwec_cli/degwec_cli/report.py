"""``degwec report BAG``: summary JSON and PNG plots of a recorded run."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from degwec_bag import BagError
from degwec_cli.paths import check_dir, writing_into
from degwec_experiments.report import write_report
from degwec_ros import topics as itf

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory")
    parser.add_argument("-o", "--out", default=None,
                        help="output directory (default: <bag>_report next to the bag)")
    parser.add_argument("--namespace", default=itf.DEFAULT_NAMESPACE,
                        help="topic prefix of the run (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true", help="summary JSON only")


def main(args: argparse.Namespace) -> int:
    if args.out:
        check_dir(args.out, "-o")
    out = args.out or str(Path(args.bag) / "report")
    try:
        with writing_into(out, "-o" if args.out else ""):
            summary = write_report(args.bag, args.out, namespace=args.namespace,
                                   plots=not args.no_plots)
    except BagError as exc:
        print(f"degwec report: error: {exc}", file=sys.stderr)
        return 1
    brief = {k: summary[k] for k in ("duration_s", "message_count", "final_costs", "input",
                                     "mpc", "weight_index") if k in summary}
    print(json.dumps(brief, indent=2))
    for path in summary["files"]:
        print(f"wrote {path}")
    return 0
