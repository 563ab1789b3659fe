"""Recover a damaged bag or one whose recorder was killed: rebuild MCAP files and metadata.

A recorder killed with SIGKILL (or a power cut) leaves ``<bag>_N.mcap`` files without summary
and footer, possibly ending in half a chunk, and no ``metadata.yaml``; a damaged disk or copy
leaves chunks that do not read.  :func:`repair_bag` reads each file front to back
(:func:`~degwec_bag.reader.scan_mcap`), keeps every intact chunk (a damaged one is skipped,
and past broken framing the scan resynchronises at the next valid chunk), rewrites the file
with index, statistics and footer, and writes ``metadata.yaml`` from the channels' metadata
(type, offered QoS, type hash) and the recovered messages.  The report says what was lost:
chunks, time span, message count and topics where the file tells them.  Complete files
without damage are left untouched.

Public API: :func:`repair_bag`, :class:`RepairReport`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from degwec_bag.errors import BagFormatError, BagWriteError
from degwec_bag.metadata import (
    METADATA_FILENAME,
    BagMetadata,
    FileInfo,
    TopicInfo,
    read_metadata,
    write_metadata,
)
from degwec_bag.qos import QosError, parse_profiles
from degwec_bag.reader import ChunkLoss, ScanResult, scan_mcap
from degwec_bag.writer import DEFAULT_CHUNK_SIZE, McapFile

__all__ = ["RepairReport", "repair_bag"]

_FILE_INDEX = re.compile(r"_(\d+)\.mcap$")


@dataclass
class RepairReport:
    """Outcome of :func:`repair_bag`, one entry per MCAP file."""

    bag: Path
    files: list[str] = field(default_factory=list)
    repaired: list[str] = field(default_factory=list)
    messages: int = 0
    problems: dict[str, str] = field(default_factory=dict)
    losses: dict[str, list[str]] = field(default_factory=dict)
    """Per file, one line per damaged stretch skipped (:meth:`ChunkLoss.describe`)."""
    lost_messages: int | None = 0
    """Messages lost to damage, where every loss tells its count (``None``: unknown)."""
    lost_topics: list[str] = field(default_factory=list)
    """Topics with lost messages (as far as the message indexes tell)."""

    def summary(self) -> str:
        """Human-readable account of what was done and what was lost."""
        lines = [f"bag {self.bag}: {len(self.files)} file(s), {self.messages} messages"]
        for name in self.files:
            if name in self.repaired:
                lines.append(f"  {name}: repaired ({self.problems.get(name, '')})")
                lines.extend(f"    lost: {line}" for line in self.losses.get(name, []))
            else:
                lines.append(f"  {name}: complete, unchanged")
        if any(self.losses.values()):
            count = "an unknown number of" if self.lost_messages is None else \
                str(self.lost_messages)
            topics = f" on {', '.join(self.lost_topics)}" if self.lost_topics else ""
            lines.append(f"lost to damage: {count} messages{topics}")
        return "\n".join(lines)


def _sort_key(path: Path) -> tuple[int, str]:
    match = _FILE_INDEX.search(path.name)
    return (int(match.group(1)) if match else 1 << 30, path.name)


def repair_bag(bag_dir: str | Path, keep_backup: bool = False) -> RepairReport:
    """Rebuild the MCAP files' summaries and ``metadata.yaml`` of ``bag_dir``.

    Parameters
    ----------
    bag_dir
        The bag directory.
    keep_backup
        Keep each rewritten original as ``<file>.mcap.orig``.

    Raises
    ------
    BagFormatError
        If ``bag_dir`` holds no ``.mcap`` file or a file is not MCAP at all.
    BagWriteError
        If the repaired files or ``metadata.yaml`` cannot be written.
    """
    bag = Path(bag_dir)
    if not bag.is_dir():
        raise BagFormatError(f"bag {bag} is not a directory")
    files = sorted((p for p in bag.glob("*.mcap") if p.is_file()), key=_sort_key)
    if not files:
        raise BagFormatError(f"bag {bag} holds no .mcap file: nothing to repair")
    report = RepairReport(bag=bag)
    topics: dict[str, TopicInfo] = {}
    file_infos: list[FileInfo] = []
    first, last, total = None, None, 0
    lost_topics: set[str] = set()
    for path in files:
        info, outcome = _repair_file(path, topics, keep_backup)
        report.files.append(path.name)
        if outcome is not None:
            problem, losses, lost, names = outcome
            report.repaired.append(path.name)
            report.problems[path.name] = problem
            report.losses[path.name] = losses
            report.lost_messages = None if lost is None or report.lost_messages is None \
                else report.lost_messages + lost
            lost_topics.update(names)
        file_infos.append(info)
        if info.message_count:
            first = info.starting_time_ns if first is None else min(first,
                                                                    info.starting_time_ns)
            end = info.starting_time_ns + info.duration_ns
            last = end if last is None else max(last, end)
            total += info.message_count
    report.messages = total
    report.lost_topics = sorted(lost_topics)
    custom: dict[str, str] = {}
    old = bag / METADATA_FILENAME
    if old.is_file():
        try:
            custom = read_metadata(bag).custom_data
        except BagFormatError:
            custom = {}
    if report.repaired:
        custom["repaired_by"] = "degwec bag repair"
    metadata = BagMetadata(
        topics=list(topics.values()), files=file_infos,
        starting_time_ns=first or 0, duration_ns=(last - first) if total else 0,
        message_count=total, custom_data=custom)
    write_metadata(bag, metadata)
    return report


def _repair_file(path: Path, topics: dict[str, TopicInfo], keep_backup: bool
                 ) -> tuple[FileInfo, tuple[str, list[str], int | None, list[str]] | None]:
    """Scan (and if needed rewrite) one file; returns its FileInfo and, for a rewritten file,
    (what was wrong, one line per loss, messages lost or ``None``, topics with losses);
    ``None`` if the file was complete and intact and is left as it is."""
    probe = scan_mcap(path, on_message=lambda message: None)
    tmp = path.with_name(path.name + ".repair")
    counts: dict[int, int] = {}
    times: list[int] = []
    orphans = [0]  # messages of channels whose declaration was lost

    def count(message) -> None:
        counts[message.channel_id] = counts.get(message.channel_id, 0) + 1
        if not times:
            times.extend((message.log_time, message.log_time))
        else:
            times[0] = min(times[0], message.log_time)
            times[1] = max(times[1], message.log_time)

    if probe.intact:
        scan = scan_mcap(path, on_message=count)
        outcome = None
    else:
        compression = probe.chunk_compression or "none"
        if tmp.exists():
            tmp.unlink()
        try:
            out = McapFile(tmp, compression, fsync=True)
            # old channel id -> id in the rewritten file (ids are given in declaration order)
            channel_ids: dict[int, int] = {}
            schema_ids: dict[int, int] = {}
            for channel_id, channel in sorted(probe.channels.items()):
                schema = probe.schemas.get(channel.schema_id)
                if schema is not None and schema.id not in schema_ids:
                    schema_ids[schema.id] = out.add_schema(schema.name, schema.data)
                channel_ids[channel_id] = out.add_channel(
                    channel.topic, schema_ids.get(channel.schema_id, 0), channel.metadata)

            def copy(message) -> None:
                new_id = channel_ids.get(message.channel_id)
                if new_id is None:
                    orphans[0] += 1
                    return  # message of a channel whose declaration was lost
                count(message)
                out.add_message(new_id, message.sequence, message.log_time,
                                message.publish_time, message.data)
                if out.chunk_bytes >= DEFAULT_CHUNK_SIZE:
                    out.finish_chunk()

            scan = scan_mcap(path, on_message=copy)
            out.close()
            if keep_backup:
                os.replace(path, path.with_name(path.name + ".orig"))
            os.replace(tmp, path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)  # no half-written copy left next to the bag's files
            raise BagWriteError(f"cannot rewrite {path}: {exc}") from exc
        outcome = _outcome(probe, orphans[0])
    for channel_id, channel in sorted(scan.channels.items()):
        schema = scan.schemas.get(channel.schema_id)
        msg_type = schema.name if schema is not None else ""
        entry = topics.get(channel.topic)
        if entry is None:
            try:
                profiles = parse_profiles(channel.metadata.get("offered_qos_profiles", ""))
            except QosError:
                profiles = []
            entry = topics[channel.topic] = TopicInfo(
                name=channel.topic, type=msg_type, offered_qos_profiles=profiles,
                type_description_hash=channel.metadata.get("topic_type_hash", ""),
                serialization_format=channel.message_encoding or "cdr")
        entry.message_count += counts.get(channel_id, 0)
    start, end = (times[0], times[1]) if times else (0, 0)
    info = FileInfo(path=path.name, starting_time_ns=start, duration_ns=end - start,
                    message_count=sum(counts.values()))
    return info, outcome


def _outcome(probe: ScanResult, orphans: int
             ) -> tuple[str, list[str], int | None, list[str]]:
    """What was wrong with a rewritten file and what it lost."""
    parts = []
    if probe.losses:
        n = len(probe.losses)
        parts.append(f"{n} damaged stretch{'es' if n > 1 else ''} skipped, {probe.chunks} "
                     "intact chunks kept")
    if probe.summary_damage:
        parts.append(f"damaged summary: {probe.summary_damage}")
    if probe.error:
        parts.append(probe.error)
    lines = [loss.describe(probe.channels) for loss in probe.losses]
    if orphans:
        lines.append(f"{orphans} messages of intact chunks on channels whose declaration was "
                     "in a lost chunk")
    per_channel = probe.lost_per_channel()
    if per_channel is not None:
        # the summary's statistics less what was read: exact, whatever the losses tell
        lost = sum(per_channel.values()) + orphans
        names = sorted(ChunkLoss(0, 0, "", channel_ids=tuple(per_channel)).topics(
            probe.channels))
    else:
        counts = [loss.messages for loss in probe.losses]
        lost = None if any(c is None for c in counts) else sum(counts) + orphans
        names = sorted({name for loss in probe.losses for name in loss.topics(probe.channels)})
    return "; ".join(parts) or "summary rebuilt", lines, lost, names
