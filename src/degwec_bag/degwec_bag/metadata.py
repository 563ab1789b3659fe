"""``metadata.yaml`` of a rosbag2 bag directory (version 9, as rosbag2 Jazzy writes it).

Public API: :class:`TopicInfo`, :class:`FileInfo`, :class:`BagMetadata`,
:func:`read_metadata`, :func:`write_metadata`, :data:`METADATA_FILENAME`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from degwec_bag.errors import BagFormatError, BagWriteError
from degwec_bag.qos import QosError, parse_profiles

__all__ = [
    "METADATA_FILENAME",
    "ROSBAG2_VERSION",
    "BagMetadata",
    "FileInfo",
    "TopicInfo",
    "read_metadata",
    "write_metadata",
]

METADATA_FILENAME = "metadata.yaml"
ROSBAG2_VERSION = 9
_ROOT_KEY = "rosbag2_bagfile_information"


@dataclass
class TopicInfo:
    """One recorded topic (rosbag2's ``topic_metadata`` plus its message count)."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0


@dataclass
class FileInfo:
    """One storage file of the bag; times in [ns] on the recording clock."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagMetadata:
    """Contents of ``metadata.yaml``; times in [ns] on the recording clock."""

    topics: list[TopicInfo] = field(default_factory=list)
    files: list[FileInfo] = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)
    compression_format: str = ""
    compression_mode: str = ""
    storage_identifier: str = "mcap"
    ros_distro: str = "jazzy"
    version: int = ROSBAG2_VERSION

    def topic(self, name: str) -> TopicInfo:
        """The :class:`TopicInfo` of topic ``name`` (KeyError naming the known topics)."""
        for info in self.topics:
            if info.name == name:
                return info
        raise KeyError(f"topic {name!r} not in bag (topics: {[t.name for t in self.topics]})")

    def to_dict(self) -> dict[str, Any]:
        """The YAML document, with every key rosbag2 Jazzy writes, in its order."""
        return {_ROOT_KEY: {
            "version": self.version,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": int(self.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "message_count": int(self.message_count),
            "topics_with_message_count": [
                {"topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": list(t.offered_qos_profiles),
                    "type_description_hash": t.type_description_hash,
                 },
                 "message_count": int(t.message_count)}
                for t in self.topics],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": [f.path for f in self.files],
            "files": [
                {"path": f.path,
                 "starting_time": {"nanoseconds_since_epoch": int(f.starting_time_ns)},
                 "duration": {"nanoseconds": int(f.duration_ns)},
                 "message_count": int(f.message_count)}
                for f in self.files],
            "custom_data": dict(self.custom_data) if self.custom_data else None,
            "ros_distro": self.ros_distro,
        }}

    def to_yaml(self) -> str:
        """``metadata.yaml`` text."""
        return yaml.safe_dump(self.to_dict(), default_flow_style=False, sort_keys=False,
                              width=1000)

    @classmethod
    def from_dict(cls, document: Any, source: str = "metadata") -> BagMetadata:
        """Parse a metadata document (versions 4..9); :class:`BagFormatError` if malformed."""
        try:
            info = document[_ROOT_KEY]
            topics = []
            for entry in info.get("topics_with_message_count") or []:
                meta = entry["topic_metadata"]
                topics.append(TopicInfo(
                    name=str(meta["name"]), type=str(meta["type"]),
                    serialization_format=str(meta.get("serialization_format", "cdr")),
                    offered_qos_profiles=parse_profiles(meta.get("offered_qos_profiles")),
                    type_description_hash=str(meta.get("type_description_hash") or ""),
                    message_count=int(entry.get("message_count", 0))))
            files = []
            for entry in info.get("files") or []:
                files.append(FileInfo(
                    path=str(entry["path"]),
                    starting_time_ns=int(entry["starting_time"]["nanoseconds_since_epoch"]),
                    duration_ns=int(entry["duration"]["nanoseconds"]),
                    message_count=int(entry["message_count"])))
            if not files:
                files = [FileInfo(path=str(p)) for p in info.get("relative_file_paths") or []]
            return cls(
                topics=topics, files=files,
                starting_time_ns=int(info["starting_time"]["nanoseconds_since_epoch"]),
                duration_ns=int(info["duration"]["nanoseconds"]),
                message_count=int(info["message_count"]),
                custom_data={str(k): str(v) for k, v in (info.get("custom_data") or {}).items()},
                compression_format=str(info.get("compression_format") or ""),
                compression_mode=str(info.get("compression_mode") or ""),
                storage_identifier=str(info["storage_identifier"]),
                ros_distro=str(info.get("ros_distro") or ""),
                version=int(info["version"]))
        except (KeyError, TypeError, ValueError, AttributeError, QosError) as exc:
            raise BagFormatError(
                f"{source}: not a rosbag2 metadata document ({type(exc).__name__}: {exc})"
            ) from None


def read_metadata(bag_dir: str | Path) -> BagMetadata:
    """Read ``<bag_dir>/metadata.yaml``.

    Raises
    ------
    BagFormatError
        If the file is missing (hint: ``degwec bag repair``), not YAML or malformed.
    """
    path = Path(bag_dir) / METADATA_FILENAME
    if not path.is_file():
        raise BagFormatError(
            f"{path} not found: {bag_dir} is not a closed rosbag2 bag (if the recorder was "
            f"killed, run 'degwec bag repair {bag_dir}')")
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BagFormatError(f"{path}: unreadable ({exc})") from None
    return BagMetadata.from_dict(document, source=str(path))


def write_metadata(bag_dir: str | Path, metadata: BagMetadata) -> Path:
    """Write ``<bag_dir>/metadata.yaml`` atomically and durably (temporary file, synced,
    renamed; then the directory synced): after a crash at any moment the file is either
    the previous one or the new one, whole.

    Raises
    ------
    BagWriteError
        If the directory is not writable or the disk is full.
    """
    path = Path(bag_dir) / METADATA_FILENAME
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as stream:
            stream.write(metadata.to_yaml())
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
        sync_directory(path.parent)
    except OSError as exc:
        raise BagWriteError(f"cannot write {path}: {exc}") from exc
    return path


def sync_directory(directory: str | Path) -> None:
    """fsync a directory, so that the files created or renamed in it survive a power loss
    (a no-op where directories cannot be opened, e.g. on Windows)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a directory: nothing more can be done
    finally:
        os.close(fd)
