#!/usr/bin/env python3
"""What ``degwec bag repair`` keeps of a damaged bag: one 4 KB block overwritten, 200 bytes
flipped at random.

Each damage is applied to a copy of the bag's first MCAP file (seeded, in the middle of the
data section for the block; over the whole data section for the flips), then the copy is
repaired.  The script prints, per damage, the messages and the log-time span kept against
the original, and the repair's own account of what was lost.

Make a long bag first, e.g. ``degwec run --duration 3000 --out runs/long`` (1-2 min).

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_bag_damage.py ...``)::

    bench/bench_bag_damage.py runs/long/bag
    bench/bench_bag_damage.py runs/long/bag --seed 3 --flips 500 --block 16384
"""

from __future__ import annotations

import argparse
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

import _env  # noqa: F401 - first: a clear message outside the project's environment
from mcap.reader import make_reader

from degwec_bag import read_metadata, repair_bag


def _data_section(mcap: Path) -> tuple[int, int]:
    """First byte of the first chunk and end of the last one [byte]."""
    with open(mcap, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    return (min(c.chunk_start_offset for c in chunks),
            max(c.chunk_start_offset + c.chunk_length for c in chunks))


def _damage(data: bytearray, kind: str, section: tuple[int, int], rng: random.Random,
            block: int, flips: int) -> None:
    first, end = section
    if kind == "block":
        start = (first + end) // 2
        data[start:start + block] = bytes(rng.randrange(256) for _ in range(block))
    else:
        for position in rng.sample(range(first, end), flips):
            data[position] ^= 1 << rng.randrange(8)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="a closed bag directory (it is not modified)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    parser.add_argument("--block", type=int, default=4096,
                        help="bytes of the overwritten block (default 4096)")
    parser.add_argument("--flips", type=int, default=200,
                        help="bytes flipped at random (default 200)")
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    original = read_metadata(bag)
    mcap = bag / original.files[0].path
    section = _data_section(mcap)
    with open(mcap, "rb") as stream:
        n_chunks = len(make_reader(stream).get_summary().chunk_indexes)
    print(f"original: {original.message_count} messages over "
          f"{original.duration_ns * 1e-9:.1f} s, {n_chunks} chunks, "
          f"{mcap.stat().st_size / 1e6:.1f} MB")
    for kind in ("block", "flips"):
        with tempfile.TemporaryDirectory(prefix="degwec-damage-") as tmp:
            copy = Path(tmp) / "bag"
            copy.mkdir()
            data = bytearray(mcap.read_bytes())
            _damage(data, kind, section, random.Random(args.seed), args.block, args.flips)
            (copy / "bag_0.mcap").write_bytes(bytes(data))
            shutil.copy(bag / "metadata.yaml", copy / "metadata.yaml")
            started = time.perf_counter()
            report = repair_bag(copy)
            elapsed = time.perf_counter() - started
            kept = read_metadata(copy)
            what = (f"{args.block} B block" if kind == "block"
                    else f"{args.flips} flipped bytes")
            print(f"{what}: kept {kept.message_count} of {original.message_count} messages, "
                  f"{kept.duration_ns * 1e-9:.1f} of {original.duration_ns * 1e-9:.1f} s "
                  f"(repair {elapsed:.1f} s)")
            for line in report.summary().splitlines()[1:]:
                print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
