"""Read rosbag2 MCAP bag directories as serialized messages (no rclpy, no decoding).

:class:`BagReader` opens a closed bag (``metadata.yaml`` plus its MCAP files, each with its
summary) and iterates the messages in log-time order; a file with a damaged chunk is read
chunk by chunk past the damage (:attr:`BagReader.damage`, a :class:`BagDamageWarning`).
:func:`scan_mcap` reads one MCAP file front to back without its summary, skips damaged chunks
(:class:`ChunkLoss`) and stops cleanly at a truncated tail; it is the basis of ``degwec bag
repair``.

Public API: :class:`BagReader`, :class:`BagMessage`, :class:`ScanResult`, :class:`ChunkLoss`,
:func:`scan_mcap`, :func:`iter_scan`.
"""

from __future__ import annotations

import io
import mmap
import os
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Callable, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    MessageIndex,
    Schema,
    Statistics,
)
from mcap.stream_reader import breakup_chunk

from degwec_bag.errors import BagDamageWarning, BagFormatError
from degwec_bag.metadata import BagMetadata, TopicInfo, read_metadata

__all__ = ["BagMessage", "BagReader", "ChunkLoss", "ScanResult", "iter_scan", "scan_mcap"]

#: The 8 bytes that open and close every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_DECODE_ERRORS = (McapError, struct.error, ValueError, EOFError, KeyError, OSError,
                  OverflowError, MemoryError, UnicodeDecodeError)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, CDR bytes, times [ns] on the recording clock, and
    the schema record of its type as stored in the file (``None`` if the file has none)."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int = 0
    schema: Schema | None = None


class BagReader:
    """Reader of a closed rosbag2 bag directory with MCAP storage.

    Parameters
    ----------
    path
        The bag directory (holding ``metadata.yaml``).

    Raises
    ------
    BagFormatError
        If ``metadata.yaml`` is missing or malformed, the storage is not MCAP, a file is
        missing, or a file has no summary (truncated: ``degwec bag repair`` recovers it).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise BagFormatError(f"bag {self.path} is not a directory")
        self.metadata: BagMetadata = read_metadata(self.path)
        if self.metadata.storage_identifier != "mcap":
            raise BagFormatError(f"bag {self.path}: storage {self.metadata.storage_identifier!r}"
                                 " is not supported (only mcap)")
        if self.metadata.compression_mode:
            raise BagFormatError(f"bag {self.path}: rosbag2 {self.metadata.compression_mode} "
                                 "compression is not supported (MCAP chunk compression is)")
        self._streams: list[IO[bytes]] = []
        self._readers: list[tuple[Path, SeekingReader]] = []
        try:
            for info in self.metadata.files:
                file_path = self.path / info.path
                if not file_path.is_file():
                    raise BagFormatError(f"bag {self.path}: storage file {info.path} listed in "
                                         "metadata.yaml is missing")
                stream = open(file_path, "rb")
                self._streams.append(stream)
                reader = self._open(file_path, stream)
                self._readers.append((file_path, reader))
        except BaseException:
            self.close()
            raise
        self._types = {t.name: t.type for t in self.metadata.topics}
        #: One line per file found damaged while reading messages (see :meth:`messages`).
        self.damage: list[str] = []

    @staticmethod
    def _open(file_path: Path, stream: IO[bytes]) -> SeekingReader:
        try:
            reader = SeekingReader(stream)
            summary = reader.get_summary()
        except Exception as exc:  # noqa: BLE001 - any failure of a damaged summary
            raise BagFormatError(
                f"{file_path}: not a complete MCAP file ({_reason(exc)}); if the recorder "
                f"was killed or the file is damaged, run 'degwec bag repair "
                f"{file_path.parent}'") from None
        if summary is None:
            raise BagFormatError(f"{file_path}: MCAP file has no summary (truncated?); run "
                                 f"'degwec bag repair {file_path.parent}'")
        return reader

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Release the open files."""
        for stream in self._streams:
            stream.close()
        self._streams.clear()

    @property
    def topics(self) -> list[TopicInfo]:
        """Recorded topics (name, type, QoS, type hash, message count)."""
        return list(self.metadata.topics)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order, optionally only ``topics`` and log times in
        ``[start_ns, end_ns)`` [ns].

        A file in which a chunk cannot be read or decompressed is read on from its intact
        chunks (front to back, :func:`iter_scan`): the messages of the damaged chunks are
        missing, the others come in file order (log-time order for the files this package
        writes).  Once such a file is read to its end, :attr:`damage` gets one line naming
        the file and its first damaged chunk, and a :class:`BagDamageWarning` says the same.
        """
        wanted = None if topics is None else list(topics)
        for file_path, reader in self._readers:
            yielded = 0
            try:
                iterator = reader.iter_messages(topics=wanted, starting_at=start_ns,
                                                ending_before=end_ns, log_time_order=True)
                for schema, channel, message in iterator:
                    yield self._message(schema, channel, message)
                    yielded += 1
            except Exception as exc:  # noqa: BLE001 - any failure of a damaged chunk
                yield from self._read_damaged(file_path, reader, wanted, start_ns, end_ns,
                                              yielded, exc)

    def raw_messages(self, topics: Iterable[str] | None = None
                     ) -> Iterator[tuple[str, int, bytes, Schema | None]]:
        """The messages of ``topics`` (all if None) as ``(topic, log time [ns], CDR bytes,
        schema record)`` tuples, in file order: a streaming read many times faster than
        :meth:`messages` (no record objects, no merge by log time).

        The chunks of each file are read in the order of their offsets; within a file whose
        chunks were written in time order (every file this package writes), file order is
        log-time order.  A file whose chunks cannot all be read this way (a damaged chunk or
        CRC, a file without a chunk index) is read on as :meth:`messages` reads it: past the
        damage, with the same line in :attr:`damage` and the same warning.
        """
        wanted = None if topics is None else set(topics)
        for file_path, reader in self._readers:
            summary = reader.get_summary()
            channels: dict[int, tuple[str, Schema | None]] = {}
            for channel in summary.channels.values():
                if wanted is None or channel.topic in wanted:
                    channels[channel.id] = (channel.topic,
                                            summary.schemas.get(channel.schema_id))
            indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            if not indexes or not channels:
                if not indexes:  # messages outside chunks: the generic reader
                    for m in self._file_messages(file_path, reader, wanted):
                        yield m.topic, m.log_time_ns, m.data, m.schema
                continue
            selected = [c for c in indexes if wanted is None or not c.message_index_offsets
                        or any(i in channels for i in c.message_index_offsets)]
            yielded = 0
            try:
                with open(file_path, "rb") as stream:
                    for index in selected:  # one chunk in memory at a time
                        stream.seek(index.chunk_start_offset)
                        record = stream.read(index.chunk_length)
                        for item in _chunk_messages(record, 0, len(record), channels):
                            yield item
                            yielded += 1
            except Exception as exc:  # noqa: BLE001 - any failure of a damaged chunk
                for m in self._read_damaged(file_path, reader, None if wanted is None
                                            else list(wanted), None, None, yielded, exc):
                    yield m.topic, m.log_time_ns, m.data, m.schema

    def _file_messages(self, file_path: Path, reader: SeekingReader,
                       wanted: Iterable[str] | None) -> Iterator[BagMessage]:
        """The messages of one file as :meth:`messages` reads them."""
        wanted = None if wanted is None else list(wanted)
        yielded = 0
        try:
            for schema, channel, message in reader.iter_messages(topics=wanted,
                                                                 log_time_order=True):
                yield self._message(schema, channel, message)
                yielded += 1
        except Exception as exc:  # noqa: BLE001 - any failure of a damaged chunk
            yield from self._read_damaged(file_path, reader, wanted, None, None, yielded, exc)

    def _message(self, schema: Schema | None, channel: Channel,
                 message: Message) -> BagMessage:
        return BagMessage(
            topic=channel.topic, type=self._types.get(channel.topic, schema.name if schema
                                                      else ""),
            data=message.data, log_time_ns=message.log_time,
            publish_time_ns=message.publish_time, sequence=message.sequence, schema=schema)

    def _read_damaged(self, file_path: Path, reader: SeekingReader, wanted: list[str] | None,
                      start_ns: int | None, end_ns: int | None, skip: int,
                      exc: Exception) -> Iterator[BagMessage]:
        """The selected messages of the intact chunks of ``file_path`` after the first
        ``skip`` (those were read before the damage showed)."""
        summary = reader.get_summary()
        channels = dict(summary.channels) if summary is not None else {}
        schemas = dict(summary.schemas) if summary is not None else {}
        result, scanned = iter_scan(file_path)
        selected = 0
        for message in scanned:
            channel = channels.get(message.channel_id) or result.channels.get(
                message.channel_id)
            if channel is None or (wanted is not None and channel.topic not in wanted):
                continue
            if (start_ns is not None and message.log_time < start_ns) or (
                    end_ns is not None and message.log_time >= end_ns):
                continue
            selected += 1
            if selected <= skip:
                continue
            schema = schemas.get(channel.schema_id) or result.schemas.get(channel.schema_id)
            yield self._message(schema, channel, message)
        what = result.damage() or f"unreadable ({_reason(exc)})"
        line = (f"{file_path}: {what}: read the intact chunks only (messages of the damaged "
                f"ones are missing; 'degwec bag repair {self.path}' rewrites the bag without "
                "them)")
        self.damage.append(line)
        warnings.warn(BagDamageWarning(line), stacklevel=2)


@dataclass
class ChunkLoss:
    """A stretch of an MCAP file that :func:`scan_mcap` could not read and skipped.

    Either one chunk whose framing (opcode and length) is intact but whose payload is not
    (a CRC mismatch, a decompression error, records that do not parse), or the bytes between
    the last intact record and the next valid chunk when the framing itself is broken.
    Times and counts are ``None`` where nothing in the file tells them.
    """

    offset: int
    """First byte of the damaged record in the file [byte]."""
    length: int
    """Bytes skipped [bytes]."""
    reason: str
    """Why the stretch could not be read."""
    chunks: int | None = 1
    """Chunks lost in it (``None``: unknown)."""
    start_ns: int | None = None
    """Log time of the first lost message, or a lower bound [ns] (see :attr:`exact`)."""
    end_ns: int | None = None
    """Log time of the last lost message, or an upper bound [ns]."""
    messages: int | None = None
    """Messages lost (from the message indexes or the summary; ``None``: unknown)."""
    channel_ids: tuple[int, ...] = ()
    """Channels with lost messages (from the message indexes or the summary)."""
    exact: bool = True
    """Whether the times are the lost chunks' own (from their headers or the summary's chunk
    index) rather than the neighbouring intact chunks' bounds."""

    def describe(self, channels: dict[int, Channel] | None = None) -> str:
        """One-line account: where, how much, which time span, how many messages, topics."""
        if self.chunks == 0 and self.messages == 0:
            return (f"records outside chunks at byte {self.offset} ({self.length} bytes), no "
                    f"message lost: {self.reason}")
        if self.chunks is None:
            what = "unknown number of chunks"
        else:
            what = f"{self.chunks} chunk{'' if self.chunks == 1 else 's'}"
        text = f"{what} at byte {self.offset} ({self.length} bytes)"
        if self.start_ns is not None and self.end_ns is not None:
            span = f"{self.start_ns * 1e-9:.3f}-{self.end_ns * 1e-9:.3f} s"
            text += f", log time {span}" if self.exact else f", log time within {span}"
        elif self.start_ns is not None:
            text += f", log time after {self.start_ns * 1e-9:.3f} s"
        elif self.end_ns is not None:
            text += f", log time before {self.end_ns * 1e-9:.3f} s"
        text += (", messages unknown" if self.messages is None
                 else f", {self.messages} message{'' if self.messages == 1 else 's'}")
        names = self.topics(channels or {})
        if 0 < len(names) <= 4:
            text += f" on {', '.join(names)}"
        elif names:
            text += f" on {len(names)} topics"
        return f"{text}: {self.reason}"

    def topics(self, channels: dict[int, Channel]) -> list[str]:
        """Topic names of :attr:`channel_ids` (``channel N`` for an undeclared one)."""
        return sorted({channels[i].topic if i in channels else f"channel {i}"
                       for i in self.channel_ids})


@dataclass
class ScanResult:
    """What :func:`scan_mcap` found in one MCAP file."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    chunk_compression: str = ""
    complete: bool = False
    """The footer and the closing magic were read (the file may still hold damage)."""
    error: str = ""
    """Why the scan ended before the footer (empty for a complete file)."""
    valid_bytes: int = 0
    """End of the last intact record [byte]."""
    chunks: int = 0
    """Intact chunks read."""
    losses: list[ChunkLoss] = field(default_factory=list)
    """The damaged stretches that were skipped, in file order."""
    summary_damage: str = ""
    """Why a record of the summary section could not be read (empty if none was damaged)."""
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    """The summary's chunk index records, where the summary could be read."""
    statistics: Statistics | None = None
    """The summary's statistics record, where it could be read."""
    channel_counts: dict[int, int] = field(default_factory=dict)
    """Messages read per channel id."""

    def lost_per_channel(self) -> dict[int, int] | None:
        """Messages lost per channel id (the summary's counts less those read), ``None``
        without the summary's statistics."""
        if self.statistics is None:
            return None
        lost = {channel_id: count - self.channel_counts.get(channel_id, 0)
                for channel_id, count in self.statistics.channel_message_counts.items()}
        return {channel_id: count for channel_id, count in lost.items() if count > 0}

    @property
    def intact(self) -> bool:
        """Complete and without any damaged record."""
        return self.complete and not self.losses and not self.summary_damage

    def damage(self) -> str:
        """One line on the damage (the first damaged chunk and how many were lost)."""
        if not self.losses:
            return self.summary_damage and f"damaged summary ({self.summary_damage})"
        first = self.losses[0]
        more = len(self.losses) - 1
        text = f"damaged chunk at byte {first.offset} ({first.reason})"
        return text + (f" and {more} more damaged stretch{'es' if more > 1 else ''}"
                       if more else "")


#: Fixed bytes of a chunk record's body besides the compression name: start and end time,
#: uncompressed size, CRC, the name's length, the records' length [bytes].
_CHUNK_FIXED = struct.Struct("<QQQII")
_CHUNK_MIN = _CHUNK_FIXED.size + 8
#: Compression names a chunk may carry ("" is none).
_CHUNK_COMPRESSIONS = ("", "zstd", "lz4")
#: Largest uncompressed chunk accepted [bytes]: a larger size is a damaged header.
_MAX_UNCOMPRESSED = 1 << 32
_OPCODES = frozenset(int(op) for op in Opcode)
#: Records of the summary section: damage there loses no message.
_SUMMARY_OPCODES = frozenset({Opcode.CHUNK_INDEX, Opcode.STATISTICS, Opcode.SUMMARY_OFFSET,
                              Opcode.METADATA, Opcode.METADATA_INDEX, Opcode.ATTACHMENT,
                              Opcode.ATTACHMENT_INDEX, Opcode.DATA_END})


def _chunk_header(buf, pos: int, size: int) -> tuple[int, int, int, int, str, int] | None:
    """The header of a chunk record at ``pos`` whose framing is consistent: (start time,
    end time, uncompressed size, CRC, compression, offset of the compressed records);
    ``None`` if there is no such record there."""
    if pos + 9 + _CHUNK_MIN > size:
        return None
    opcode, length = _RECORD_HEADER.unpack_from(buf, pos)
    if opcode != Opcode.CHUNK or length < _CHUNK_MIN or pos + 9 + length > size:
        return None
    start, end, usize, crc, name_length = _CHUNK_FIXED.unpack_from(buf, pos + 9)
    if name_length > 4 or start > end or usize > _MAX_UNCOMPRESSED:
        return None
    name_at = pos + 9 + _CHUNK_FIXED.size
    if name_at + name_length + 8 > size:
        return None
    try:
        compression = bytes(buf[name_at:name_at + name_length]).decode("ascii")
    except UnicodeDecodeError:
        return None
    (data_length,) = struct.unpack_from("<Q", buf, name_at + name_length)
    if compression not in _CHUNK_COMPRESSIONS or \
            data_length != length - _CHUNK_MIN - name_length:
        return None
    return start, end, usize, crc, compression, name_at + name_length + 8


def _plausible(buf, pos: int, size: int) -> bool:
    """Whether a record could start at ``pos``: the end of the file, a known opcode with a
    sane length (one that runs past the end of the file is a truncated record), and a
    consistent header if it is a chunk."""
    if pos >= size:
        return pos == size
    if buf[pos] not in _OPCODES:
        return False
    if pos + _RECORD_HEADER.size > size:
        return True
    opcode, length = _RECORD_HEADER.unpack_from(buf, pos)
    if length >= _MAX_UNCOMPRESSED:
        return False
    if pos + _RECORD_HEADER.size + length > size:
        return True
    return opcode != Opcode.CHUNK or _chunk_header(buf, pos, size) is not None


_MESSAGE_HEAD = struct.Struct("<HIQ")  # channel id, sequence, log time (publish time next)


def _chunk_messages(buf, pos: int, size: int, channels: dict[int, tuple[str, Schema | None]]
                    ) -> list[tuple[str, int, bytes, Schema | None]]:
    """``(topic, log time [ns], data, schema)`` of the messages of ``channels`` in the chunk
    at ``pos``, in record order, without record objects.

    Raises
    ------
    Exception
        For a chunk that is not intact: inconsistent framing, a decompression error, a CRC
        mismatch, records that run past its end.
    """
    header = _chunk_header(buf, pos, size)
    if header is None:
        raise BagFormatError(f"no intact chunk at byte {pos}")
    usize, crc, compression, data_at = header[2:]
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    raw = buf[data_at:pos + 9 + length]
    if compression == "zstd":
        import zstandard

        records = zstandard.ZstdDecompressor().decompress(raw, max_output_size=usize)
    elif compression == "lz4":
        import lz4.frame

        records = lz4.frame.decompress(raw)
    else:
        records = raw
    if len(records) != usize:
        raise BagFormatError(f"chunk at byte {pos}: {len(records)} bytes, not {usize}")
    if crc and zlib.crc32(records) != crc:
        raise BagFormatError(f"chunk at byte {pos}: CRC mismatch")
    out = []
    at, end = 0, len(records)
    unpack_head, unpack_message = _RECORD_HEADER.unpack_from, _MESSAGE_HEAD.unpack_from
    message = int(Opcode.MESSAGE)  # (the summary's channels are used, not the chunk's)
    while at < end:
        opcode, n = unpack_head(records, at)
        body = at + 9
        at = body + n
        if at > end:
            raise BagFormatError(f"chunk at byte {pos}: a record runs past its end")
        if opcode == message:
            channel_id, _seq, log_time = unpack_message(records, body)
            target = channels.get(channel_id)
            if target is not None:
                out.append((target[0], log_time, records[body + 22:at], target[1]))
    return out


def _chunk_records(buf, pos: int, header: tuple) -> list:
    """The records of the chunk at ``pos`` (header from :func:`_chunk_header`).

    Raises
    ------
    Exception
        Whatever the CRC check, the decompressor or the record parser raise.
    """
    start, end, usize, crc, compression, data_at = header
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    chunk = Chunk(compression=compression, data=bytes(buf[data_at:pos + 9 + length]),
                  message_start_time=start, message_end_time=end, uncompressed_crc=crc,
                  uncompressed_size=usize)
    return breakup_chunk(chunk, validate_crc=True)


def _message_index_framed(buf, pos: int, length: int) -> bool:
    """Whether the message index record at ``pos`` is as long as its entries say."""
    if length < 6:
        return False
    (entries_length,) = struct.unpack_from("<I", buf, pos + _RECORD_HEADER.size + 2)
    return length == 6 + entries_length and entries_length % 16 == 0


def _read_record(buf, pos: int, size: int, record_type):
    """Parse the record of ``record_type`` at ``pos``; ``None`` if it is not there intact."""
    if pos + 9 > size:
        return None
    _, length = _RECORD_HEADER.unpack_from(buf, pos)
    if pos + 9 + length > size:
        return None
    try:
        data = ReadDataStream(io.BytesIO(bytes(buf[pos + 9:pos + 9 + length])))
        return record_type.read(data)
    except _DECODE_ERRORS:
        return None


class _Scanner:
    """One front-to-back pass over an MCAP file (the engine of :func:`scan_mcap`)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.result = ScanResult()
        #: log time at which the last intact chunk ended [ns] (a bound of a later loss)
        self._last_end: int | None = None

    def messages(self) -> Iterator[Message]:
        """The messages of every intact chunk (and of message records outside chunks), in
        file order; :attr:`result` is complete once the iterator is exhausted.

        Raises
        ------
        BagFormatError
            If the file does not start with the MCAP magic.
        """
        with open(self.path, "rb") as stream:
            if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise BagFormatError(f"{self.path}: not an MCAP file (bad magic)")
            size = os.fstat(stream.fileno()).st_size
            buf = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            yield from self._walk(buf, size)
            self._refine(buf, size)
        finally:
            buf.close()

    def _resync(self, buf, start: int, size: int) -> int | None:
        """Offset of the next valid chunk (one that decodes) or data-end record at or after
        ``start``; ``None`` if there is none."""
        pos = start
        end_at = -2  # next data-end candidate (-2: not searched yet, -1: none)
        while True:
            chunk_at = buf.find(b"\x06", pos)
            if end_at != -1 and end_at < pos:
                end_at = buf.find(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00", pos)
            candidates = [p for p in (chunk_at, end_at) if p >= 0]
            if not candidates:
                return None
            pos = min(candidates)
            if pos == end_at and pos + 13 + 9 <= size:
                opcode, length = _RECORD_HEADER.unpack_from(buf, pos + 13)
                if opcode in _OPCODES and pos + 22 + length <= size:
                    return pos
            elif pos == chunk_at:
                header = _chunk_header(buf, pos, size)
                if header is not None:
                    try:
                        _chunk_records(buf, pos, header)
                        return pos
                    except Exception:  # noqa: BLE001 - not a valid chunk: scan on
                        pass
            pos += 1

    def _walk(self, buf, size: int) -> Iterator[Message]:
        result = self.result
        pos = result.valid_bytes = len(MCAP_MAGIC)
        lost_chunk: ChunkLoss | None = None  # a damaged chunk whose message indexes follow
        while True:
            if pos == size:
                result.error = "file ends before the footer (truncated)"
                return
            head_fits = pos + _RECORD_HEADER.size <= size
            opcode, length = _RECORD_HEADER.unpack_from(buf, pos) if head_fits else (0, 0)
            end = pos + _RECORD_HEADER.size + length
            header = _chunk_header(buf, pos, size) if opcode == Opcode.CHUNK else None
            # a record of another kind is trusted only if a record can follow it: a damaged
            # length would otherwise swallow the chunks after it
            framed = head_fits and opcode in _OPCODES and end <= size and (
                header is not None if opcode == Opcode.CHUNK
                else opcode == Opcode.FOOTER or _plausible(buf, end, size))
            if framed and opcode == Opcode.MESSAGE_INDEX:
                framed = _message_index_framed(buf, pos, length)
            if not framed:
                lost_chunk = None
                following = self._resync(buf, pos + 1, size)
                if following is None:
                    if head_fits and opcode in _OPCODES:
                        result.error = (f"record (opcode {opcode:#04x}) at byte {pos} is cut "
                                        "off (truncated)")
                    else:
                        result.error = (f"unreadable from byte {pos} to the end of the file "
                                        f"({size - pos} bytes: truncated or damaged)")
                    return
                next_header = _chunk_header(buf, following, size)
                result.losses.append(ChunkLoss(
                    offset=pos, length=following - pos, chunks=None,
                    reason="record framing damaged, skipped to the next valid record",
                    start_ns=self._last_end,
                    end_ns=next_header[0] if next_header is not None else None,
                    exact=False))
                pos = following
                continue
            if opcode == Opcode.CHUNK:
                try:
                    records = _chunk_records(buf, pos, header)
                except Exception as exc:  # noqa: BLE001 - any failure of the payload
                    lost_chunk = ChunkLoss(offset=pos, length=end - pos,
                                           reason=_reason(exc), start_ns=header[0],
                                           end_ns=header[1])
                    result.losses.append(lost_chunk)
                else:
                    lost_chunk = None
                    result.chunks += 1
                    self._last_end = header[1]
                    if not result.chunk_compression:
                        result.chunk_compression = header[4]
                    for record in records:
                        if isinstance(record, Schema):
                            result.schemas[record.id] = record
                        elif isinstance(record, Channel):
                            result.channels[record.id] = record
                        elif isinstance(record, Message):
                            self._count(record)
                            yield record
            elif opcode == Opcode.MESSAGE_INDEX:
                if lost_chunk is not None:
                    index = _read_record(buf, pos, size, MessageIndex)
                    if index is not None:
                        lost_chunk.messages = (lost_chunk.messages or 0) + len(index.records)
                        lost_chunk.channel_ids += (index.channel_id,)
            else:
                lost_chunk = None
                try:
                    record = _other_record(opcode, bytes(buf[pos + 9:end]))
                except _DECODE_ERRORS as exc:
                    if opcode in _SUMMARY_OPCODES or opcode == Opcode.FOOTER:
                        result.summary_damage = result.summary_damage or \
                            f"record (opcode {opcode:#04x}) at byte {pos}: {_reason(exc)}"
                    elif opcode != Opcode.HEADER:
                        result.losses.append(ChunkLoss(
                            offset=pos, length=end - pos, chunks=0,
                            messages=1 if opcode == Opcode.MESSAGE else 0,
                            reason=f"record (opcode {opcode:#04x}) outside chunks: "
                                   f"{_reason(exc)}"))
                    if opcode == Opcode.FOOTER:
                        result.error = f"damaged footer at byte {pos}"
                        return
                else:
                    if isinstance(record, Header):
                        result.header = record
                    elif isinstance(record, Schema):
                        result.schemas[record.id] = record
                    elif isinstance(record, Channel):
                        result.channels[record.id] = record
                    elif isinstance(record, Message):
                        self._count(record)
                        yield record
                    elif isinstance(record, ChunkIndex):
                        result.chunk_indexes.append(record)
                    elif isinstance(record, Statistics):
                        result.statistics = record
            pos = result.valid_bytes = end
            if opcode == Opcode.FOOTER:
                if bytes(buf[end:end + len(MCAP_MAGIC)]) == MCAP_MAGIC:
                    result.complete = True
                else:
                    result.error = "file ends after the footer without the closing magic"
                return

    def _count(self, message: Message) -> None:
        counts = self.result.channel_counts
        counts[message.channel_id] = counts.get(message.channel_id, 0) + 1

    def _refine(self, buf, size: int) -> None:
        """Describe the losses of broken framing with the summary's chunk index, where the
        summary could be read: which chunks, their times and message counts."""
        result = self.result
        for loss in result.losses:
            indexes = [c for c in result.chunk_indexes
                       if loss.offset <= c.chunk_start_offset < loss.offset + loss.length]
            if loss.chunks == 0 or (loss.chunks is not None and loss.messages is not None):
                continue
            if loss.chunks is None and not indexes:
                if result.chunk_indexes:  # the summary knows every chunk: none was here
                    loss.chunks, loss.messages, loss.exact = 0, 0, True
                continue
            if loss.chunks is None:
                loss.chunks = len(indexes)
                loss.start_ns = min(c.message_start_time for c in indexes)
                loss.end_ns = max(c.message_end_time for c in indexes)
                loss.exact = True
            count, channels = 0, set(loss.channel_ids)
            for chunk in indexes:
                for channel_id, offset in chunk.message_index_offsets.items():
                    index = _read_record(buf, offset, size, MessageIndex)
                    if index is None or index.channel_id != channel_id:
                        count = None
                        break
                    count += len(index.records)
                    channels.add(channel_id)
                if count is None:
                    break
            if indexes and count is not None:
                loss.messages = count
            loss.channel_ids = tuple(sorted(channels))
        lost = result.lost_per_channel()
        unknown = [loss for loss in result.losses if loss.messages is None]
        if lost is not None and len(unknown) == 1:
            # the summary's statistics tell the total: the one loss without a count has the rest
            known = sum(loss.messages for loss in result.losses if loss.messages is not None)
            unknown[0].messages = max(0, sum(lost.values()) - known)
            if len(result.losses) == 1:
                unknown[0].channel_ids = tuple(sorted(lost))


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _other_record(opcode: int, body: bytes):
    """Parse a record that is neither a chunk nor a message index (``None`` for kinds the
    scan does not use)."""
    data = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.HEADER:
        return Header.read(data)
    if opcode == Opcode.SCHEMA:
        return Schema.read(data)
    if opcode == Opcode.CHANNEL:
        return Channel.read(data)
    if opcode == Opcode.MESSAGE:
        return Message.read(data, len(body))
    if opcode == Opcode.CHUNK_INDEX:
        return ChunkIndex.read(data)
    if opcode == Opcode.STATISTICS:
        return Statistics.read(data)
    if opcode == Opcode.FOOTER:
        return Footer.read(data)
    return None


def iter_scan(path: str | Path) -> tuple[ScanResult, Iterator[Message]]:
    """Like :func:`scan_mcap`, but pull-based: returns the result (filled in as the iterator
    advances, complete once it is exhausted) and the iterator over the messages."""
    scanner = _Scanner(Path(path))
    return scanner.result, scanner.messages()


def scan_mcap(path: str | Path,
              on_message: Callable[[Message], None] | None = None) -> ScanResult:
    """Read every intact record of an MCAP file, front to back; the summary's records are
    read through (to the footer) and only its chunk index is used (to describe losses).

    Messages are collected in :attr:`ScanResult.messages`, or handed to ``on_message`` (which
    keeps memory flat for large files).

    A damaged chunk whose framing (opcode and length) is intact (a CRC mismatch, a
    decompression error, records that do not parse) is skipped; where the framing itself is
    broken, the scan goes on at the next valid chunk record (one whose header is consistent
    and whose payload decodes).  Each skipped stretch is a :class:`ChunkLoss` in
    :attr:`ScanResult.losses`.  The scan ends at the footer, or at a truncated tail (no valid
    chunk after it) and says why in :attr:`ScanResult.error`.  A file is
    :attr:`ScanResult.complete` only with its footer and the closing magic: one cut anywhere
    in the summary (the recorder killed while closing) is not.

    Raises
    ------
    BagFormatError
        If the file does not start with the MCAP magic.
    """
    result, messages = iter_scan(path)
    emit = on_message if on_message is not None else result.messages.append
    for message in messages:
        emit(message)
    return result
