"""Readers of a few standard message types in any little-endian CDR layout (no rclpy needed).

:class:`JointStateReader` (``sensor_msgs/JointState``), :func:`read_trajectory_points`
(``trajectory_msgs/JointTrajectory``), :func:`read_diagnostic_array`
(``diagnostic_msgs/DiagnosticArray``) and :func:`read_wrench_stamped`
(``geometry_msgs/WrenchStamped``) read any names, frame id and counts, for ``degwec report``
of a recorded bag: they walk the message instead of comparing it with one reference
encoding (a trajectory's points must share one layout), and return None for bytes that are
not such a message (another byte order, cut off).  A 121-point plan: about 20 times cheaper
than mcap-ros2-support's pure-Python decoder (110 us against 2.4 ms); the report reads runs
of one layout cheaper still, through numpy views on many messages at once.

The fixed layouts of the nodes' per-step messages, their encoders and their fast readers are
:mod:`degwec_ros.cdr`'s (the format is described there).

Public API: :class:`JointStateView`, :class:`JointStateReader`, :class:`TrajectoryView`,
:func:`read_trajectory_points`, :class:`DiagnosticView`, :func:`read_diagnostic_array`,
:func:`read_wrench_stamped`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from degwec_ros.cdr import TRAJECTORY_FIELDS, Status

__all__ = ["JointStateView", "JointStateReader", "TrajectoryView", "read_trajectory_points",
           "DiagnosticView", "read_diagnostic_array", "read_wrench_stamped"]

_HEADER_LE = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
_I32 = struct.Struct("<i")


def _string_at(data: bytes, pos: int) -> tuple[str, int]:
    """The CDR string at ``pos`` (aligned to 4 first) and the offset after it (a length of
    0 or 1 is the empty string, as serializers differ there).

    Raises
    ------
    ValueError
        If the length leaves the buffer.
    """
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    end = pos + 4 + n
    if end > len(data):
        raise ValueError(f"string at byte {pos}: length {n} does not fit")
    return (str(data[pos + 4:end - 1], "utf-8") if n > 1 else ""), end


def _strings_at(data: bytes, pos: int) -> tuple[list[str], int]:
    """The CDR ``string[]`` at ``pos`` and the offset after it."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    if n > len(data) - pos:
        raise ValueError(f"sequence of {n} strings at byte {pos} does not fit")
    out = []
    for _ in range(n):
        text, pos = _string_at(data, pos)
        out.append(text)
    return out, pos


def _doubles_at(data: bytes, pos: int) -> tuple[int, int, int]:
    """``(offset of the doubles, count, offset after them)`` of the ``float64[]`` at
    ``pos`` (the doubles are not read)."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    if n:
        pos += -(pos - 4) % 8
    end = pos + 8 * n
    if end > len(data):
        raise ValueError(f"sequence of {n} doubles at byte {pos} does not fit")
    return pos, n, end


def _header_at(data: bytes) -> tuple[int, int, str, int]:
    """``(stamp sec, stamp nanosec, frame id, offset after the header)`` of a message that
    starts with a ``std_msgs/Header``; ValueError unless it is little-endian CDR."""
    if data[:2] != _HEADER_LE[:2]:
        raise ValueError("not little-endian CDR")
    sec, nanosec = _TIME.unpack_from(data, 4)
    frame_id, pos = _string_at(data, 12)
    return sec, nanosec, frame_id, pos


_READ_ERRORS = (ValueError, struct.error, UnicodeDecodeError, TypeError)


@dataclass(frozen=True)
class JointStateView:
    """A ``sensor_msgs/JointState`` as :class:`JointStateReader` reads it: the header stamp
    (seconds and nanoseconds as stored), the frame id, the names and the three float64
    sequences (float arrays of their own)."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    name: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class JointStateReader:
    """Reader of little-endian CDR ``sensor_msgs/JointState`` messages of any names, counts
    and frame id; calling it returns a :class:`JointStateView`, or None for bytes that are
    not such a message (another byte order, cut off: the caller deserializes).

    A message is read field by field once; the next one of the same length whose bytes
    equal it everywhere but in the stamp and the doubles (so the same frame id, names,
    counts and padding) is read at the same offsets without walking it (the names of its
    view are those of the first).  A stream of one layout costs a few slices per message.
    """

    __slots__ = ("_size", "_fixed", "_arrays", "_frame_id", "_names")

    def __init__(self) -> None:
        self._size = -1
        self._fixed: tuple[tuple[int, int, bytes], ...] = ()
        self._arrays: tuple[tuple[int, int], ...] = ()
        self._frame_id = ""
        self._names: list[str] = []

    @property
    def arrays(self) -> tuple[tuple[int, int], ...]:
        """``(offset [byte], count)`` of ``position``, ``velocity`` and ``effort`` in the
        layout of the last message read."""
        return self._arrays

    def _same_layout(self, data: bytes) -> bool:
        if len(data) != self._size:
            return False
        for start, end, ref in self._fixed:
            if data[start:end] != ref:
                return False
        return True

    def _learn(self, data: bytes) -> None:
        sec, nanosec, frame_id, pos = _header_at(data)
        names, pos = _strings_at(data, pos)
        arrays = []
        for _ in range(3):
            at, n, pos = _doubles_at(data, pos)
            arrays.append((at, n))
        cuts = [(0, 4), (12, arrays[0][0])]
        for (at, n), (nxt, _) in zip(arrays, arrays[1:] + [(len(data), 0)],
                                         strict=True):
            cuts.append((at + 8 * n, nxt))
        self._fixed = tuple((a, b, data[a:b]) for a, b in cuts if b > a)
        self._arrays = tuple(arrays)
        self._size, self._frame_id, self._names = len(data), frame_id, names

    def __call__(self, data: bytes) -> JointStateView | None:
        try:
            if not self._same_layout(data):
                self._learn(data)
            sec, nanosec = _TIME.unpack_from(data, 4)
            arrays = [np.frombuffer(data, dtype="<f8", count=n, offset=at).astype(float)
                      for at, n in self._arrays]
        except _READ_ERRORS:
            self._size = -1
            return None
        return JointStateView(sec, nanosec, self._frame_id, self._names, *arrays)


@dataclass(frozen=True)
class TrajectoryView:
    """A ``trajectory_msgs/JointTrajectory`` whose points all have the same layout, as read
    by :func:`read_trajectory_points`.

    ``values`` holds per point field (:data:`TRAJECTORY_FIELDS`) an (n_points, count) array
    and ``sec``/``nanosec`` the points' ``time_from_start`` as stored; all are read-only
    views on the message's bytes (copy what is kept beyond them).
    """

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    joint_names: list[str]
    sec: np.ndarray
    nanosec: np.ndarray
    values: dict[str, np.ndarray]

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.sec.size)


def _point_at(data: bytes, pos: int) -> tuple[tuple[int, ...], tuple[int, ...],
                                               tuple[int, ...], int, int]:
    """One JointTrajectoryPoint at ``pos``: ``(counts, offsets of the counts, offsets of
    the doubles, offset of time_from_start, offset after the point)``."""
    counts, count_at, offsets = [], [], []
    for _ in TRAJECTORY_FIELDS:
        pos += -(pos - 4) % 4
        count_at.append(pos)
        at, n, pos = _doubles_at(data, pos)
        counts.append(n)
        offsets.append(at)
    pos += -(pos - 4) % 4
    if pos + 8 > len(data):
        raise ValueError(f"point time at byte {pos} does not fit")
    return tuple(counts), tuple(count_at), tuple(offsets), pos, pos + 8


def read_trajectory_points(data: bytes) -> TrajectoryView | None:
    """Any little-endian CDR ``trajectory_msgs/JointTrajectory`` whose points carry the same
    number of values in each field (any names, frame id, counts and times), as strided views
    on ``data``; None for other bytes (points of differing layouts, another byte order, cut
    off: the caller deserializes).

    The first two points are read field by field.  When the second one is a multiple of 8
    bytes long, every later point with the same counts has its layout (the same alignment);
    the counts of all later points are checked at once, and the first point's doubles and
    time must lie on the same grid (only the padding before its doubles may differ).
    """
    try:
        sec, nanosec, frame_id, pos = _header_at(data)
        names, pos = _strings_at(data, pos)
        pos += -(pos - 4) % 4
        (n_points,) = _U32.unpack_from(data, pos)
        pos += 4
        if n_points == 0:
            empty = np.empty(0, dtype=np.int64)
            return TrajectoryView(sec, nanosec, frame_id, names, empty, empty,
                                  {f: np.empty((0, 0)) for f in TRAJECTORY_FIELDS})
        counts, _, offsets, time_at, end = _point_at(data, pos)
        stride = 8
        if n_points > 1:
            counts1, count_at1, offsets1, time1, end1 = _point_at(data, end)
            stride = end1 - end
            if counts1 != counts or stride % 8 or time1 - stride != time_at or any(
                    n and o1 - stride != o for n, o, o1 in zip(counts, offsets, offsets1,
                                                           strict=True)):
                return None
            if end + (n_points - 1) * stride > len(data):
                return None
            for n, at in zip(counts, count_at1, strict=True):
                later = np.ndarray((n_points - 1,), dtype="<u4", buffer=data, offset=at,
                                   strides=(stride,))
                if np.any(later != n):
                    return None
        point_sec = np.ndarray((n_points,), dtype="<i4", buffer=data, offset=time_at,
                               strides=(stride,))
        point_nanosec = np.ndarray((n_points,), dtype="<u4", buffer=data,
                                   offset=time_at + 4, strides=(stride,))
        values = {f: np.ndarray((n_points, n), dtype="<f8", buffer=data, offset=o,
                                strides=(stride, 8)) if n else np.empty((n_points, 0))
                  for f, n, o in zip(TRAJECTORY_FIELDS, counts, offsets, strict=True)}
    except _READ_ERRORS:
        return None
    return TrajectoryView(sec, nanosec, frame_id, names, point_sec, point_nanosec, values)


@dataclass(frozen=True)
class DiagnosticView:
    """A ``diagnostic_msgs/DiagnosticArray`` as :func:`read_diagnostic_array` reads it: the
    header stamp (seconds and nanoseconds as stored) and the statuses."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    status: list[Status]


def read_diagnostic_array(data: bytes) -> DiagnosticView | None:
    """Any little-endian CDR ``diagnostic_msgs/DiagnosticArray``, or None for bytes that
    are not one (another byte order, cut off).

    The strings are walked inline (a status of two dozen key/values is some 60 of them):
    a length, the bytes, the padding to the next length.  Every string length sits at a
    multiple of 4 from the start of the payload, as the padding is counted from the
    encapsulation header's end (offset 4), so ``(pos + 3) & -4`` aligns it.
    """
    if data[:2] != _HEADER_LE[:2] or len(data) < 16:
        return None
    unpack = _U32.unpack_from
    size = len(data)
    try:
        sec, nanosec = _TIME.unpack_from(data, 4)
        (n,) = unpack(data, 12)
        pos = 16 + n
        if pos > size:
            return None
        frame_id = str(data[16:pos - 1], "utf-8") if n > 1 else ""
        pos = (pos + 3) & -4
        (n_status,) = unpack(data, pos)
        pos += 4
        if n_status > size - pos:
            return None
        statuses = []
        for _ in range(n_status):
            level = data[pos]
            texts = []
            for _ in range(3):  # name, message, hardware id
                pos = (pos + 4) & -4  # past the level byte, or the string before
                (n,) = unpack(data, pos)
                start = pos + 4
                pos = start + n - 1  # at the string's terminating NUL
                texts.append(str(data[start:pos], "utf-8") if n > 1 else "")
            pos = (pos + 4) & -4
            (n_values,) = unpack(data, pos)
            pos += 4
            if n_values > size - pos:
                return None
            values = []
            append = values.append
            for _ in range(n_values):
                pos = (pos + 3) & -4
                (n,) = unpack(data, pos)
                start = pos + 4
                pos = start + n
                key = str(data[start:pos - 1], "utf-8") if n > 1 else ""
                pos = (pos + 3) & -4
                (n,) = unpack(data, pos)
                start = pos + 4
                pos = start + n
                append((key, str(data[start:pos - 1], "utf-8") if n > 1 else ""))
            if pos > size:
                return None
            statuses.append(Status(level, texts[0], texts[1], texts[2], tuple(values)))
    except (*_READ_ERRORS, IndexError):
        return None
    return DiagnosticView(sec, nanosec, frame_id, statuses)


_WRENCH = struct.Struct("<6d")


def read_wrench_stamped(data: bytes) -> tuple[int, int, tuple[float, ...]] | None:
    """``(stamp sec, stamp nanosec, (force x, y, z, torque x, y, z))`` of any little-endian
    CDR ``geometry_msgs/WrenchStamped``, or None for bytes that are not one."""
    try:
        sec, nanosec, _, pos = _header_at(data)
        return sec, nanosec, _WRENCH.unpack_from(data, pos + -(pos - 4) % 8)
    except _READ_ERRORS:
        return None
