"""Write rosbag2-compatible MCAP bag directories from pre-serialized CDR messages (no rclpy).

A bag directory ``<bag>/`` holds ``<bag>_0.mcap`` (``_1.mcap`` ... after a split) and, once the
writer is closed, ``metadata.yaml``.  Each MCAP file has the ``ros2`` profile, one ``ros2msg``
schema per message type (the full dependency text, as rosbag2 writes it), one ``cdr`` channel
per topic with the ``offered_qos_profiles`` and ``topic_type_hash`` channel metadata, and the
messages in chunks (zstd-compressed by default, as rosbag2's MCAP storage does) with message
indexes, chunk indexes and statistics in the summary.  The MCAP records are written by the
``mcap`` package's :class:`mcap.writer.Writer`; this module adds the rosbag2 layer (schemas,
channel metadata, ``metadata.yaml``, file splitting) and decides when a chunk is written.

Messages are written as they are given: the bytes are never decoded.  Log times must be
non-decreasing; a message with an earlier log time than its predecessor is stored with the
predecessor's time (counted in :attr:`BagWriter.time_regressions`), so that each file is in
log-time order.

Crash safety: a chunk is written to the file (and handed to the operating system) as soon as
it reaches ``chunk_size`` bytes or is older than ``flush_interval_s``; each chunk carries the
schema and channel records declared since the previous one, so a process killed mid-run leaves
a file whose complete chunks ``degwec bag repair`` recovers with their topics.  Closing syncs
each finished file and ``metadata.yaml`` (and the directory entries) to disk.

Public API: :class:`BagWriter`, :data:`COMPRESSIONS`, :data:`DEFAULT_CHUNK_SIZE`,
:data:`DEFAULT_COMPRESSION`.

Example
-------
>>> with BagWriter("/tmp/run1") as bag:                        # doctest: +SKIP
...     bag.write("/degwec/weight_ctrl/index", "std_msgs/msg/Int32",
...               b"\\x00\\x01\\x00\\x00\\x06\\x00\\x00\\x00", log_time_ns=0)
"""

from __future__ import annotations

import importlib
import os
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, Iterable

from mcap.exceptions import UnsupportedCompressionError
from mcap.writer import CompressionType, Writer

from degwec_bag import schema as schema_lookup
from degwec_bag.errors import BagError, BagWriteError
from degwec_bag.metadata import BagMetadata, FileInfo, TopicInfo, write_metadata
from degwec_bag.qos import QosError, dump_profiles_yaml, parse_profiles

__all__ = ["BagWriter", "McapFile", "COMPRESSIONS", "DEFAULT_CHUNK_SIZE", "DEFAULT_COMPRESSION",
           "library_string"]

#: Chunk size [bytes, uncompressed]: small enough that a killed recorder loses little.
DEFAULT_CHUNK_SIZE = 256 * 1024
#: Supported chunk compressions and the library's names for them.
_COMPRESSION_TYPES = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                      "lz4": CompressionType.LZ4}
COMPRESSIONS = tuple(_COMPRESSION_TYPES)
#: Chunk compression of a new bag (rosbag2's MCAP storage compresses chunks with zstd too).
DEFAULT_COMPRESSION = "zstd"
#: Per-message bytes of an MCAP message record besides its data (opcode, length, channel id,
#: sequence, log and publish time) [bytes].
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
#: Chunk size handed to the library: never reached, this module decides when a chunk ends
#: (it has to know which messages are in the file, and close chunks by age too).
_NO_LIBRARY_CHUNKING = 1 << 62


def library_string() -> str:
    """Writer identification stored in each MCAP header."""
    try:
        mcap_version = version("mcap")
    except PackageNotFoundError:
        mcap_version = "unknown"
    return f"degwec_bringup bag writer (rosbag2 v9 layout); mcap-python {mcap_version}"


def _check_compression(compression: str) -> None:
    """Refuse an unknown chunk compression, or one whose package is not installed.

    Raises
    ------
    BagError
        With the bad value and the accepted ones, or the missing package.
    """
    if compression not in _COMPRESSION_TYPES:
        raise BagError(f"unknown chunk compression {compression!r}: expected one of "
                       f"{COMPRESSIONS}")
    module = {"zstd": "zstandard", "lz4": "lz4.frame"}.get(compression)
    if module is not None:
        try:
            importlib.import_module(module)
        except ImportError:
            raise BagError(f"{compression} chunk compression needs the "
                           f"{module.split('.')[0]!r} package") from None


class McapFile:
    """One MCAP file being written through :class:`mcap.writer.Writer`.

    The object is also the library writer's output stream (``write``/``tell``/``flush``), so
    that it counts the bytes in the file without asking the operating system.
    """

    def __init__(self, path: Path, compression: str, fsync: bool) -> None:
        self.path = path
        self._fsync = fsync
        self._stream = open(path, "xb")  # never overwrite an existing recording
        self._offset = 0
        try:
            self._writer = Writer(self, chunk_size=_NO_LIBRARY_CHUNKING,
                                  compression=_COMPRESSION_TYPES[compression])
        except UnsupportedCompressionError as exc:
            self._stream.close()
            raise BagError(f"{compression} chunk compression: {exc}") from None
        self.channel_counts: dict[int, int] = {}
        self.message_count = 0
        self.persisted_count = 0
        self.start_time = 0
        self.end_time = 0
        #: Uncompressed bytes of the open chunk's messages [bytes].
        self.chunk_bytes = 0
        self._chunk_messages = 0
        self.chunk_opened_at = 0.0
        self._writer.start(profile="ros2", library=library_string())

    # -- output stream of the library writer --------------------------------------------
    def write(self, data: bytes | bytearray | memoryview) -> int:
        self._write(data)
        return len(data)

    def _write(self, data: bytes | bytearray | memoryview) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        self._stream.flush()

    # -- records ---------------------------------------------------------------------------
    @property
    def bytes_written(self) -> int:
        """Bytes in the file so far plus the open chunk [bytes]."""
        return self._offset + self.chunk_bytes

    def add_schema(self, name: str, data: bytes) -> int:
        """Declare a ``ros2msg`` schema; returns its id (1, 2, ... in declaration order)."""
        return self._writer.register_schema(name=name, encoding="ros2msg", data=data)

    def add_channel(self, topic: str, schema_id: int, metadata: dict[str, str]) -> int:
        """Declare a ``cdr`` channel; returns its id (1, 2, ... in declaration order)."""
        channel_id = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                                   schema_id=schema_id, metadata=metadata)
        self.channel_counts[channel_id] = 0
        return channel_id

    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int,
                    data: bytes) -> None:
        if not self._chunk_messages:
            self.chunk_opened_at = time.monotonic()
            if not self.message_count:
                self.start_time = log_time
        self._writer.add_message(channel_id=channel_id, log_time=log_time, data=data,
                                 publish_time=publish_time, sequence=sequence)
        self.chunk_bytes += _MESSAGE_OVERHEAD + len(data)
        self._chunk_messages += 1
        self.message_count += 1
        self.end_time = log_time
        self.channel_counts[channel_id] += 1

    def finish_chunk(self) -> None:
        """Write the open chunk and its message indexes, and hand them to the OS."""
        if not self._chunk_messages:
            return
        self._writer.flush()  # ends the chunk, writes it and flushes this stream
        if self._fsync:
            os.fsync(self._stream.fileno())
        self.persisted_count += self._chunk_messages
        self._chunk_messages = 0
        self.chunk_bytes = 0

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._writer.add_metadata(name, values)

    def close(self) -> None:
        """Write the last chunk, the summary, the footer and the magic; sync the file."""
        self._writer.finish()
        self.persisted_count += self._chunk_messages
        self._chunk_messages = 0
        # A finished file is synced whatever the per-chunk setting: once its bag is closed,
        # nothing (a crash of the recording process, a power loss) may take it back.
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    def abort(self) -> None:
        """Close the file handle without writing anything more (after an I/O error)."""
        try:
            self._stream.close()
        except OSError:
            pass


class _Topic:
    __slots__ = ("info", "channel_id", "schema_id", "sequence", "channel_metadata")

    def __init__(self, info: TopicInfo, channel_id: int, schema_id: int,
                 channel_metadata: dict[str, str]) -> None:
        self.info = info
        self.channel_id = channel_id
        self.schema_id = schema_id
        self.sequence = 0
        self.channel_metadata = channel_metadata


class BagWriter:
    """Writer of one rosbag2 bag directory (MCAP storage, rosbag2 metadata version 9).

    Parameters
    ----------
    path
        Bag directory to create.  It must not exist, or be an empty directory.
    chunk_size
        Uncompressed chunk size at which a chunk is written [bytes].
    compression
        Chunk compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    flush_interval_s
        A non-empty chunk older than this is written by :meth:`flush_due` and by the next
        :meth:`write` [s]; ``0`` disables the age limit.
    max_file_size
        Split to a new file once a file reaches this size [bytes]; ``0``: no split.
    max_file_duration_ns
        Split to a new file once a file spans this much log time [ns]; ``0``: no split.
    fsync
        Also ``fsync`` each written chunk (survives power loss, costs throughput).
    custom_data
        rosbag2 ``custom_data`` (string -> string) stored in metadata.yaml.

    Raises
    ------
    BagWriteError
        If the directory cannot be created or written.
    BagError
        For bad arguments (non-empty directory, unknown compression ...).
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = DEFAULT_COMPRESSION, flush_interval_s: float = 1.0,
                 max_file_size: int = 0, max_file_duration_ns: int = 0, fsync: bool = False,
                 custom_data: dict[str, str] | None = None) -> None:
        _check_compression(compression)
        if chunk_size < 1024:
            raise BagError(f"chunk_size {chunk_size} bytes is too small: expected >= 1024")
        if flush_interval_s < 0 or max_file_size < 0 or max_file_duration_ns < 0:
            raise BagError("flush_interval_s, max_file_size and max_file_duration_ns must be "
                           ">= 0")
        self.path = Path(path)
        self.name = self.path.name
        if not self.name:
            raise BagError(f"bag path {str(path)!r} has no directory name")
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._flush_interval = float(flush_interval_s)
        self._max_file_size = int(max_file_size)
        self._max_file_duration = int(max_file_duration_ns)
        self._fsync = bool(fsync)
        self.custom_data = dict(custom_data or {})
        self._topics: dict[str, _Topic] = {}
        self._by_channel: dict[int, _Topic] = {}
        self._schemas: dict[str, tuple[int, bytes]] = {}
        self._files: list[FileInfo] = []
        self._file: McapFile | None = None
        self._last_log_time = 0
        self._persisted_in_closed_files = 0
        self.time_regressions = 0
        self.message_count = 0
        self._start_time: int | None = None
        self._closed = False
        self.failed: BagWriteError | None = None
        if self.path.exists():
            if not self.path.is_dir():
                raise BagError(f"bag path {self.path} exists and is not a directory")
            if any(self.path.iterdir()):
                raise BagError(f"bag directory {self.path} exists and is not empty: choose a "
                               "new path (recordings are never overwritten)")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._open_file()
        except OSError as exc:
            raise BagWriteError(f"cannot create bag {self.path}: {exc}") from exc

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- files ----------------------------------------------------------------------------
    @property
    def file_paths(self) -> list[Path]:
        """Paths of the storage files written so far (including the open one)."""
        return [self.path / f.path for f in self._files]

    def _open_file(self) -> None:
        relative = f"{self.name}_{len(self._files)}.mcap"
        self._file = McapFile(self.path / relative, self._compression, self._fsync)
        self._files.append(FileInfo(path=relative))
        # Declared in the same order as in the first file: the ids stay the same.
        for type_name, (schema_id, data) in self._schemas.items():
            assert self._file.add_schema(type_name, data) == schema_id
        for topic in self._topics.values():
            assert self._file.add_channel(topic.info.name, topic.schema_id,
                                          topic.channel_metadata) == topic.channel_id

    def _close_file(self) -> None:
        assert self._file is not None
        current = self._file
        self._file = None
        info = self._files[-1]
        info.message_count = current.message_count
        info.starting_time_ns = current.start_time
        info.duration_ns = max(0, current.end_time - current.start_time)
        current.add_metadata("rosbag2", {"serialized_metadata": self._metadata().to_yaml(),
                                         "ROS_DISTRO": "jazzy"})
        current.close()
        self._persisted_in_closed_files += current.persisted_count

    @property
    def persisted_message_count(self) -> int:
        """Messages in chunks already handed to the operating system (these survive a
        killed process and are recovered by ``degwec bag repair``)."""
        current = self._file.persisted_count if self._file is not None else 0
        return self._persisted_in_closed_files + current

    def _fail(self, exc: OSError, doing: str) -> BagWriteError:
        error = BagWriteError(f"bag {self.path}: {doing} failed: {exc}")
        error.__cause__ = exc
        self.failed = error
        if self._file is not None:
            self._file.abort()
        return error

    def _check_open(self) -> None:
        if self.failed is not None:
            raise self.failed
        if self._closed:
            raise BagError(f"bag {self.path} is closed")

    # -- topics ---------------------------------------------------------------------------
    def add_topic(self, topic: str, msg_type: str,
                  offered_qos_profiles: Iterable[dict[str, Any]] | str = (),
                  type_description_hash: str | None = None,
                  message_definition: str | None = None) -> int:
        """Declare a topic; returns its channel id (for :meth:`write_channel`).

        ``msg_type`` is ``pkg/msg/Type``; its schema text and type hash are looked up in the
        installed interface package unless given.  Declaring a known topic again with the same
        type returns the existing channel id.

        Raises
        ------
        BagError
            Bad topic name, a second type for the same topic, or an unknown message type.
        """
        self._check_open()
        if not topic.startswith("/"):
            raise BagError(f"topic name {topic!r} must be absolute (start with '/')")
        try:
            msg_type = schema_lookup.normalize_type_name(msg_type)
        except schema_lookup.SchemaError as exc:
            raise BagError(str(exc)) from None
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.info.type != msg_type:
                raise BagError(f"topic {topic} already recorded as {existing.info.type}, "
                               f"not {msg_type}")
            return existing.channel_id
        try:
            profiles = parse_profiles(offered_qos_profiles)
        except QosError as exc:
            raise BagError(f"cannot record {topic}: {exc}") from None
        try:
            if type_description_hash is None:
                type_description_hash = schema_lookup.type_hash(msg_type)
            if message_definition is None and msg_type not in self._schemas:
                message_definition = schema_lookup.message_definition(msg_type)
        except schema_lookup.SchemaError as exc:
            raise BagError(f"cannot record {topic}: {exc}") from None
        try:
            if msg_type not in self._schemas:
                data = (message_definition or "").encode("utf-8")
                self._schemas[msg_type] = (self._file.add_schema(msg_type, data), data)
            schema_id = self._schemas[msg_type][0]
            metadata = {"offered_qos_profiles": dump_profiles_yaml(profiles),
                        "topic_type_hash": type_description_hash}
            channel_id = self._file.add_channel(topic, schema_id, metadata)
            entry = _Topic(TopicInfo(name=topic, type=msg_type, offered_qos_profiles=profiles,
                                     type_description_hash=type_description_hash),
                           channel_id, schema_id, metadata)
        except OSError as exc:
            raise self._fail(exc, f"declaring topic {topic}") from exc
        self._topics[topic] = entry
        self._by_channel[channel_id] = entry
        return channel_id

    def topics(self) -> list[TopicInfo]:
        """The declared topics with their message counts so far."""
        return [t.info for t in self._topics.values()]

    # -- messages -------------------------------------------------------------------------
    def write(self, topic: str, msg_type: str | None, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Write one serialized message, declaring the topic on first use.

        Parameters
        ----------
        topic
            Absolute topic name.
        msg_type
            ``pkg/msg/Type`` (may be ``None`` for an already declared topic).
        data
            CDR-serialized message, stored as is.
        log_time_ns
            Receive time on the recording clock [ns].
        publish_time_ns
            Publish time [ns]; defaults to ``log_time_ns``.
        """
        entry = self._topics.get(topic)
        if entry is None:
            if msg_type is None:
                raise BagError(f"topic {topic} is not declared: give its message type")
            self.add_topic(topic, msg_type)
            entry = self._topics[topic]
        elif msg_type is not None and msg_type != entry.info.type:
            if schema_lookup.normalize_type_name(msg_type) != entry.info.type:
                raise BagError(f"topic {topic} is recorded as {entry.info.type}, not {msg_type}")
        self.write_channel(entry.channel_id, data, log_time_ns, publish_time_ns)

    def write_channel(self, channel_id: int, data: bytes, log_time_ns: int,
                      publish_time_ns: int | None = None) -> None:
        """Write one serialized message to a channel id from :meth:`add_topic` (hot path)."""
        if self.failed is not None or self._closed:
            self._check_open()
        entry = self._by_channel[channel_id]
        log_time = int(log_time_ns)
        if log_time < self._last_log_time:
            self.time_regressions += 1
            log_time = self._last_log_time
        self._last_log_time = log_time
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        file = self._file
        try:
            if (self._max_file_duration and file.message_count
                    and log_time - file.start_time >= self._max_file_duration):
                self._split()
                file = self._file
            entry.sequence += 1
            file.add_message(channel_id, entry.sequence, log_time, publish_time, data)
            if file.chunk_bytes >= self._chunk_size:
                file.finish_chunk()
                if self._max_file_size and file.bytes_written >= self._max_file_size:
                    self._split()
            elif (self._flush_interval
                  and time.monotonic() - file.chunk_opened_at >= self._flush_interval):
                file.finish_chunk()
        except OSError as exc:
            raise self._fail(exc, "writing a message") from exc
        entry.info.message_count += 1
        self.message_count += 1
        if self._start_time is None:
            self._start_time = log_time

    def flush_due(self) -> bool:
        """Write the open chunk if it is older than ``flush_interval_s``; True if written."""
        self._check_open()
        file = self._file
        if (not file.chunk_bytes or not self._flush_interval
                or time.monotonic() - file.chunk_opened_at < self._flush_interval):
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Write the open chunk now."""
        self._check_open()
        try:
            self._file.finish_chunk()
        except OSError as exc:
            raise self._fail(exc, "writing a chunk") from exc

    def _split(self) -> None:
        self._close_file()
        self._open_file()

    # -- closing --------------------------------------------------------------------------
    def _metadata(self) -> BagMetadata:
        start = self._start_time or 0
        return BagMetadata(
            topics=[TopicInfo(**vars(t.info)) for t in self._topics.values()],
            files=[FileInfo(**vars(f)) for f in self._files],
            starting_time_ns=start,
            duration_ns=max(0, self._last_log_time - start) if self.message_count else 0,
            message_count=self.message_count,
            custom_data=dict(self.custom_data))

    def close(self) -> BagMetadata:
        """Finish the open file (summary, index, footer) and write ``metadata.yaml``.

        Closing twice is harmless.  After a write error the file handle is released and
        :class:`BagWriteError` is raised; the bag can then be recovered with ``degwec bag
        repair``.
        """
        if self._closed:
            return self._metadata()
        self._closed = True
        if self.failed is not None:
            raise self.failed
        if self.time_regressions:
            self.custom_data["log_time_regressions"] = str(self.time_regressions)
        try:
            self._close_file()
            metadata = self._metadata()
        except OSError as exc:
            raise self._fail(exc, "closing the bag") from exc
        write_metadata(self.path, metadata)
        return metadata
