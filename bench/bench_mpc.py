#!/usr/bin/env python3
"""Solver benchmark of the MPC: the same as ``degwec bench`` (see ``degwec bench --help``).

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_mpc.py ...``)::

    bench/bench_mpc.py --configs baseline,default --duration 60
"""

import sys

import _env  # noqa: F401 - first: a clear message outside the project's environment

from degwec_cli.main import main as degwec


def main(argv=None) -> int:
    return degwec(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
