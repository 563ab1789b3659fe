#!/usr/bin/env python3
"""Solver benchmark of the MPC: the same as ``degwec bench`` (see ``degwec bench --help``)."""

import argparse
import sys

from degwec_mpc import cli_bench


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bench_mpc.py", description=cli_bench.__doc__)
    cli_bench.add_arguments(parser)
    return cli_bench.main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
