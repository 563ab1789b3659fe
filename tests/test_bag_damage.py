"""A damaged bag loses only its damage: repair, reading and the report keep every intact chunk.

Real bags written by ``BagWriter`` with small chunks (many of them) are damaged three ways:
one chunk's payload overwritten (its framing intact), 200 bytes flipped at random (seeded;
framing broken here and there), and a file cut in the middle.  Each intact chunk's messages
must survive ``degwec bag repair``, chunk by chunk as in the original, and the repair report
must name what was lost.  ``BagReader`` (and so ``degwec report``) reads past a damaged chunk
of a closed bag with one line naming the file and the chunk.
"""

from __future__ import annotations

import io
import random
import struct
import warnings
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk

from degwec_bag import BagReader, BagWriter, read_metadata, repair_bag
from degwec_bag.errors import BagDamageWarning
from degwec_bag.reader import scan_mcap
from degwec_cli.main import main as degwec_main

INT32 = "std_msgs/msg/Int32"
TOPICS = ("/r/a", "/r/b", "/r/c")


def _cdr(value: int) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<i", value)


def _write(path: Path, n: int = 3000, compression: str = "zstd") -> Path:
    """A closed bag of ``n`` messages on three topics in chunks of about 2 KB."""
    with BagWriter(path, chunk_size=2048, compression=compression,
                   flush_interval_s=0) as bag:
        for i in range(n):
            topic = TOPICS[0] if i % 3 else TOPICS[1 + (i // 3) % 2]
            bag.write(topic, INT32, _cdr(i), 1_000_000 * i)
    return path / f"{path.name}_0.mcap"


def _chunks(mcap: Path) -> list[tuple[int, int, list[tuple[str, int, bytes]]]]:
    """(start, end [byte], messages) of each chunk of an intact file, in file order."""
    with open(mcap, "rb") as stream:
        summary = make_reader(stream).get_summary()
    data = mcap.read_bytes()
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start = index.chunk_start_offset
        stream = ReadDataStream(io.BytesIO(data[start + 9:start + index.chunk_length]))
        records = breakup_chunk(Chunk.read(stream), validate_crc=True)
        out.append((start, start + index.chunk_length,
                    [(topics[r.channel_id], r.log_time, r.data) for r in records
                     if hasattr(r, "log_time")]))
    return out


def _messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with BagReader(bag) as reader:
        return [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]


def _expected(chunks, damaged: set[int]) -> list[tuple[str, int, bytes]]:
    return [m for i, (_, _, msgs) in enumerate(chunks) if i not in damaged for m in msgs]


def _hit(chunks, positions) -> set[int]:
    """Chunks that hold at least one of the byte positions."""
    return {i for i, (start, end, _) in enumerate(chunks)
            if any(start <= p < end for p in positions)}


def test_the_bag_has_many_chunks(tmp_path):
    chunks = _chunks(_write(tmp_path / "b"))
    assert len(chunks) > 40 and sum(len(c[2]) for c in chunks) == 3000


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_one_overwritten_chunk_loses_only_that_chunk(tmp_path, compression):
    mcap = _write(tmp_path / "b", compression=compression)
    chunks = _chunks(mcap)
    victim = len(chunks) // 2
    start, end, lost = chunks[victim]
    data = bytearray(mcap.read_bytes())
    payload = start + 9 + 40 + len(compression if compression != "none" else "") + 8
    data[payload:end] = bytes(random.Random(1).randrange(256) for _ in range(end - payload))
    mcap.write_bytes(bytes(data))

    report = repair_bag(tmp_path / "b")
    assert report.repaired == ["b_0.mcap"]
    assert _messages(tmp_path / "b") == _expected(chunks, {victim})
    (line,) = report.losses["b_0.mcap"]
    assert f"1 chunk at byte {start} ({end - start} bytes)" in line, line
    assert f"{len(lost)} messages" in line, line
    first, last = lost[0][1] * 1e-9, lost[-1][1] * 1e-9
    assert f"log time {first:.3f}-{last:.3f} s" in line, line
    assert f"on {', '.join(sorted({m[0] for m in lost}))}" in line, line
    assert report.lost_messages == len(lost)
    assert f"lost to damage: {len(lost)} messages" in report.summary()
    assert read_metadata(tmp_path / "b").message_count == 3000 - len(lost)
    assert repair_bag(tmp_path / "b").repaired == []  # the repaired bag is intact


def test_a_damaged_chunk_is_read_past_by_the_reader_with_one_line(tmp_path):
    mcap = _write(tmp_path / "b")
    chunks = _chunks(mcap)
    victim = 7
    start, end, _ = chunks[victim]
    data = bytearray(mcap.read_bytes())
    data[start + 80:start + 120] = bytes(40)
    mcap.write_bytes(bytes(data))
    with BagReader(tmp_path / "b") as reader:
        with pytest.warns(BagDamageWarning, match=f"damaged chunk at byte {start}"):
            got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
        assert got == _expected(chunks, {victim})
        (line,) = reader.damage
        assert line.startswith(f"{mcap}: damaged chunk at byte {start} (")
    with BagReader(tmp_path / "b") as reader, warnings.catch_warnings():
        warnings.simplefilter("ignore", BagDamageWarning)
        only_b = [m.log_time_ns for m in reader.messages(topics=["/r/b"], start_ns=10**9)]
    assert only_b == sorted(t for topic, t, _ in _expected(chunks, {victim})
                            if topic == "/r/b" and t >= 10**9)


def test_200_random_flipped_bytes_lose_only_the_chunks_they_hit(tmp_path):
    mcap = _write(tmp_path / "b")
    chunks = _chunks(mcap)
    data = bytearray(mcap.read_bytes())
    rng = random.Random(25)
    # the data section from the first chunk to the end of the last one (the summary stays)
    positions = rng.sample(range(chunks[0][0], chunks[-1][1]), 200)
    for p in positions:
        data[p] ^= 1 << rng.randrange(8)
    mcap.write_bytes(bytes(data))
    hit = _hit(chunks, positions)
    assert 0 < len(hit) < len(chunks)

    report = repair_bag(tmp_path / "b")
    got = _messages(tmp_path / "b")
    assert got == _expected(chunks, hit)
    lines = report.losses["b_0.mcap"]
    assert lines and all("at byte" in line for line in lines)
    # every damaged chunk is inside a reported loss
    spans = [(int(line.split("at byte ")[1].split()[0]),
              int(line.split("(")[1].split()[0])) for line in lines]
    for i in hit:
        start = chunks[i][0]
        assert any(offset <= start < offset + length for offset, length in spans), (i, lines)


def test_broken_framing_is_resynchronised_and_counted_from_the_summary(tmp_path):
    mcap = _write(tmp_path / "b")
    chunks = _chunks(mcap)
    # a 4 KB block over the end of one chunk, its message indexes and the next chunks' headers
    block_start = chunks[10][1] - 100
    data = bytearray(mcap.read_bytes())
    data[block_start:block_start + 4096] = bytes(random.Random(3).randrange(256)
                                                 for _ in range(4096))
    mcap.write_bytes(bytes(data))
    hit = _hit(chunks, range(block_start, block_start + 4096))
    scan = scan_mcap(mcap, on_message=lambda m: None)
    assert scan.complete and scan.losses
    report = repair_bag(tmp_path / "b")
    assert _messages(tmp_path / "b") == _expected(chunks, hit)
    lost = sum(len(chunks[i][2]) for i in hit)
    assert report.lost_messages == lost, report.summary()
    assert set(report.lost_topics) <= set(TOPICS)


def test_a_cut_file_with_a_damaged_chunk_keeps_the_chunks_on_both_sides(tmp_path):
    mcap = _write(tmp_path / "b")
    chunks = _chunks(mcap)
    data = bytearray(mcap.read_bytes())
    start, end, lost = chunks[5]
    data[start + 70:start + 90] = b"\xff" * 20
    cut = (chunks[30][0] + chunks[30][1]) // 2  # in the middle of chunk 30
    mcap.write_bytes(bytes(data[:cut]))
    (tmp_path / "b" / "metadata.yaml").unlink()  # as a killed recorder leaves it
    report = repair_bag(tmp_path / "b")
    assert _messages(tmp_path / "b") == _expected(chunks[:30], {5})
    (line,) = report.losses["b_0.mcap"]
    assert f"at byte {start}" in line and f"{len(lost)} messages" in line  # message indexes
    assert "truncated" in report.problems["b_0.mcap"]


def test_report_and_bag_info_of_a_damaged_bag_say_so_in_one_line(tmp_path, capsys):
    mcap = _write(tmp_path / "b")
    chunks = _chunks(mcap)
    start = chunks[3][0]
    data = bytearray(mcap.read_bytes())
    data[start + 60:start + 100] = bytes(40)
    mcap.write_bytes(bytes(data))
    code = degwec_main(["report", str(tmp_path / "b"), "--no-plots", "-o",
                        str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 0, err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"degwec report: warning: {mcap}: damaged chunk at byte {start}")
    assert (tmp_path / "r" / "summary.json").is_file()
    # a damaged summary: bag info names the file and the repair
    data = bytearray(mcap.read_bytes())
    data[-40:-8] = b"\xee" * 32
    mcap.write_bytes(bytes(data))
    for argv in (["bag", "info", str(tmp_path / "b")],
                 ["report", str(tmp_path / "b"), "--no-plots", "-o", str(tmp_path / "r2")]):
        code = degwec_main(argv)
        out, err = capsys.readouterr()
        assert code == 1, (argv, err)
        (line,) = err.strip().splitlines()
        assert str(mcap) in line and "degwec bag repair" in line, line
        assert "Traceback" not in err
