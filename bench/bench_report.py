#!/usr/bin/env python3
"""Wall time and peak memory of ``degwec report`` of a recorded bag.

Each repetition runs ``degwec report BAG -o <temporary directory>`` as a child process (the
command as a user runs it: imports, reading the bag, the summary and the figures) and times
it; the peak resident set size is that of the largest child so far
(``resource.getrusage(RUSAGE_CHILDREN)``: the children are alike, so it is one report's).

Make a long bag first, e.g. ``degwec run --duration 3000 --out runs/long`` (1-2 min; with
``--estimator kf`` the report draws ``estimation.png`` too).

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_report.py ...``)::

    bench/bench_report.py runs/long
    bench/bench_report.py runs/long/bag --repeat 5 --no-plots
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _env  # noqa: F401 - first: a clear message outside the project's environment


def _report(bag: str, out: Path, plots: bool) -> tuple[float, float]:
    """One ``degwec report`` child: (wall time [s], peak RSS of the children so far [MB])."""
    command = [sys.executable, "-m", "degwec_cli.main", "report", bag, "-o", str(out)]
    if not plots:
        command.append("--no-plots")
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        sys.exit(f"bench_report.py: degwec report failed ({result.returncode}):\n"
                 f"{result.stderr.strip()}")
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # kB on Linux
    return wall, peak_kb / 1024.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="bag directory (or a run directory holding bag/)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="reports in a row (default 3)")
    parser.add_argument("--no-plots", action="store_true",
                        help="summary only (degwec report --no-plots)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat: expected at least 1")
    walls, peaks = [], []
    with tempfile.TemporaryDirectory(prefix="bench_report_") as tmp:
        for k in range(args.repeat):
            wall, peak = _report(args.bag, Path(tmp) / f"r{k}", not args.no_plots)
            walls.append(wall)
            peaks.append(peak)
            print(f"run {k + 1}: {wall:.2f} s, peak RSS {peak:.0f} MB", flush=True)
    print(f"degwec report {args.bag}{' --no-plots' if args.no_plots else ''}: median "
          f"{statistics.median(walls):.2f} s (min {min(walls):.2f}, max {max(walls):.2f}) "
          f"over {len(walls)} runs, peak RSS {max(peaks):.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
