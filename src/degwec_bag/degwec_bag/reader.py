"""Read rosbag2 MCAP bag directories as serialized messages (no rclpy, no decoding).

:class:`BagReader` opens a closed bag (``metadata.yaml`` plus its MCAP files, each with its
summary) and iterates the messages in log-time order.  :func:`scan_mcap` reads one MCAP file
front to back without its summary and stops cleanly at a truncated or corrupt tail; it is the
basis of ``degwec bag repair``.

Public API: :class:`BagReader`, :class:`BagMessage`, :class:`ScanResult`, :func:`scan_mcap`.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Callable, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import breakup_chunk

from degwec_bag.errors import BagFormatError
from degwec_bag.metadata import BagMetadata, TopicInfo, read_metadata

__all__ = ["BagMessage", "BagReader", "ScanResult", "scan_mcap"]

#: The 8 bytes that open and close every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_DECODE_ERRORS = (McapError, struct.error, ValueError, EOFError, KeyError, OSError)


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

    @staticmethod
    def _open(file_path: Path, stream: IO[bytes]) -> SeekingReader:
        try:
            reader = SeekingReader(stream)
            summary = reader.get_summary()
        except _DECODE_ERRORS as exc:
            raise BagFormatError(
                f"{file_path}: not a complete MCAP file ({type(exc).__name__}: {exc}); if the "
                f"recorder was killed, run 'degwec bag repair {file_path.parent}'") from None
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

        Raises
        ------
        BagFormatError
            If a chunk cannot be read or decompressed.
        """
        wanted = None if topics is None else list(topics)
        for file_path, reader in self._readers:
            try:
                iterator = reader.iter_messages(topics=wanted, starting_at=start_ns,
                                                ending_before=end_ns, log_time_order=True)
                for schema, channel, message in iterator:
                    yield BagMessage(
                        topic=channel.topic,
                        type=self._types.get(channel.topic, schema.name if schema else ""),
                        data=message.data, log_time_ns=message.log_time,
                        publish_time_ns=message.publish_time, sequence=message.sequence,
                        schema=schema)
            except _DECODE_ERRORS as exc:
                raise BagFormatError(f"{file_path}: corrupt data ({type(exc).__name__}: "
                                     f"{exc})") from None


@dataclass
class ScanResult:
    """What :func:`scan_mcap` found in one MCAP file."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    chunk_compression: str = ""
    complete: bool = False
    error: str = ""
    valid_bytes: int = 0


def _read_exact(stream: IO[bytes], length: int) -> bytes | None:
    data = stream.read(length)
    return data if len(data) == length else None


def scan_mcap(path: str | Path,
              on_message: Callable[[Message], None] | None = None) -> ScanResult:
    """Read every intact record of an MCAP file, front to back; the summary's records are
    read through (to the footer) but not used.

    Messages are collected in :attr:`ScanResult.messages`, or handed to ``on_message`` (which
    keeps memory flat for large files).

    Stops at the first truncated or corrupt record (a chunk whose CRC or decompression
    fails counts as corrupt) and says why in :attr:`ScanResult.error`; schemas, channels and
    messages before that point are returned.  A file is :attr:`ScanResult.complete` only
    with its footer and the closing magic: one cut anywhere in the summary (the recorder
    killed while closing) is not.

    Raises
    ------
    BagFormatError
        If the file does not start with the MCAP magic.
    """
    path = Path(path)
    result = ScanResult()
    with open(path, "rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagFormatError(f"{path}: not an MCAP file (bad magic)")
        result.valid_bytes = len(MCAP_MAGIC)
        while True:
            head = _read_exact(stream, _RECORD_HEADER.size)
            if head is None:
                result.error = "file ends before the footer (truncated)"
                break
            opcode, length = _RECORD_HEADER.unpack(head)
            body = _read_exact(stream, length)
            if body is None:
                result.error = (f"record (opcode {opcode:#04x}) at byte {result.valid_bytes} is "
                                "cut off (truncated)")
                break
            try:
                done = _take_record(result, opcode, body, on_message)
            except _DECODE_ERRORS as exc:
                result.error = (f"corrupt record at byte {result.valid_bytes} "
                                f"({type(exc).__name__}: {exc})")
                break
            result.valid_bytes += _RECORD_HEADER.size + length
            if done:
                if stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC:
                    result.complete = True
                else:
                    result.error = "file ends after the footer without the closing magic"
                break
    return result


def _take_record(result: ScanResult, opcode: int, body: bytes,
                 on_message: Callable[[Message], None] | None) -> bool:
    emit = on_message if on_message is not None else result.messages.append
    data = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.HEADER:
        result.header = Header.read(data)
    elif opcode == Opcode.SCHEMA:
        schema = Schema.read(data)
        result.schemas[schema.id] = schema
    elif opcode == Opcode.CHANNEL:
        channel = Channel.read(data)
        result.channels[channel.id] = channel
    elif opcode == Opcode.MESSAGE:
        emit(Message.read(data, len(body)))
    elif opcode == Opcode.CHUNK:
        chunk = Chunk.read(data)
        records = breakup_chunk(chunk, validate_crc=True)
        if not result.chunk_compression:
            result.chunk_compression = chunk.compression
        for record in records:
            if isinstance(record, Schema):
                result.schemas[record.id] = record
            elif isinstance(record, Channel):
                result.channels[record.id] = record
            elif isinstance(record, Message):
                emit(record)
    elif opcode == Opcode.FOOTER:
        return True
    return False
