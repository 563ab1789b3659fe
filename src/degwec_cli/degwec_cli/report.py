"""``degwec report BAG``: summary JSON and PNG plots of a recorded run."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from degwec_bag import BagError
from degwec_bag.errors import BagDamageWarning
from degwec_cli.bag import NotABag, find_bag
from degwec_cli.paths import USAGE_STATUS, check_dir, writing_into
from degwec_experiments.report import default_report_dir, write_report
from degwec_ros import topic_names as itf

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory (or a run directory holding bag/)")
    parser.add_argument("-o", "--out", default=None,
                        help="output directory (default: <bag>_report next to the bag)")
    parser.add_argument("--namespace", default=itf.DEFAULT_NAMESPACE,
                        help="topic prefix of the run (default %(default)s)")
    parser.add_argument("--no-plots", action="store_true", help="summary JSON only")


def main(args: argparse.Namespace) -> int:
    if args.out:
        check_dir(args.out, "-o")
    try:
        bag = find_bag(args.bag)
    except NotABag as exc:
        print(f"degwec report: error: {exc}", file=sys.stderr)
        return USAGE_STATUS
    out = args.out or str(default_report_dir(bag))
    try:
        with writing_into(out, "-o" if args.out else ""), \
                warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BagDamageWarning)
            summary = write_report(bag, args.out, namespace=args.namespace,
                                   plots=not args.no_plots)
    except BagError as exc:
        print(f"degwec report: error: {exc}", file=sys.stderr)
        return 1
    for warning in caught:
        if issubclass(warning.category, BagDamageWarning):
            # one line per damaged file: the report covers its intact chunks
            print(f"degwec report: warning: {warning.message}", file=sys.stderr)
        else:
            warnings.showwarning(warning.message, warning.category, warning.filename,
                                 warning.lineno)
    brief = {k: summary[k] for k in ("duration_s", "message_count", "final_costs", "input",
                                     "mpc", "weight_index") if k in summary}
    print(json.dumps(brief, indent=2))
    for path in summary["files"]:
        print(f"wrote {path}")
    return 0
