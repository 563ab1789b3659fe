"""Fast CDR encoding and reading of the project's per-step messages (no rclpy needed).

What is here, and the ``bench/bench_cdr.py`` figure that keeps it (median us per message,
message classes + rclpy's (de)serializer against these bytes; see that script):

* :func:`encode_trajectory` and :func:`read_trajectory`: forecast, plan and prediction
  (``trajectory_msgs/JointTrajectory``, N + 1 = 121 points), built and read every step by
  the wave, MPC and plant nodes.  The classes make one ``JointTrajectoryPoint`` and one
  ``Duration`` object per point: building costs 40 to 70 times, reading 80 to 110 times as
  much as here (about 1 ms against 15 to 25 us).
* :func:`encode_named_values` and :func:`read_named_values`: the named values of
  ``sensor_msgs/JointState`` (state, costs, weights; every step); about 4 times cheaper to
  build and to read than through the classes.
* :func:`encode_diagnostic_array`: the per-step statuses, about 2 times cheaper to build.
* :func:`encode_clock` (``rosgraph_msgs/Clock``, 5 times cheaper),
  :func:`encode_wrench_stamped` (the excitation, 4 times) and :func:`encode_joint_state`
  (the flap's joint state, 1.5 times; it also builds the named-values layout).
* :func:`encode_timed_trajectory` and :func:`read_timed_trajectory`: trajectories whose
  points carry their own times (the sensor samples of a period, ``plant/measurements``, and
  the excitation estimate at the sensor rate, ``estimator/excitation``; a few points per
  step, with lost samples left out), built like :func:`encode_trajectory`.
* :func:`encode_values_with_std` and :func:`read_values_with_std`: a ``sensor_msgs/JointState``
  with values in ``position`` and their standard deviations in ``effort``
  (``estimator/state``, every step), the named-values layout with one sequence more.
* :func:`read_header_stamp`: the stamp of a message that starts with a header (the wave
  node and the supervisor need only that of the state and the costs), 9 times cheaper than
  deserializing the message.

Readers of these standard types in any little-endian layout (any names, frame id and
counts), for ``degwec report`` of a recorded bag, are :mod:`degwec_ros.cdr_any`'s.

Anything else is read by the middleware's deserializer (:mod:`degwec_ros.messages` falls
back to it): a generic decoder here would cost as much to keep as it saves (reading a
status through the classes costs 1.6 times a hand-written decoder; a JointState the same).

The readers accept only the layout this module's encoders write for the expected joint
names (and time step), and read the stamp and the doubles at their known offsets.  Every
other byte of the message except alignment padding (whose content a serializer need not
zero) is compared with a reference encoding, so bytes they accept always mean what they
return; for any other message (another frame id, other names, counts or times, big
endian ...) they return None and the caller deserializes.  rclpy's serializer writes the
same bytes as the encoders here, so messages built from the classes are read fast too.
What travels is the standard message: ``ros2 topic echo``, rosbag2 and every other reader
see ordinary messages.

Format: the CDR encapsulation of the DDS wire format (OMG CDR / XCDR version 1, as used by the
ROS 2 middlewares), little endian: a 4-byte header ``00 01 00 00``, then the fields in
declaration order, every primitive aligned to its size relative to the first byte after the
header, strings as a uint32 length (including the terminating NUL) and the bytes, sequences
as a uint32 count and the elements (an empty sequence has no elements and hence no
alignment padding).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["TRAJECTORY_FIELDS", "encode_trajectory", "read_trajectory",
           "encode_timed_trajectory", "read_timed_trajectory", "encode_named_values",
           "read_named_values", "encode_values_with_std", "read_values_with_std",
           "encode_joint_state", "Status", "encode_diagnostic_array", "encode_clock",
           "encode_wrench_stamped", "read_header_stamp"]

#: The float64 sequences of a JointTrajectoryPoint, in declaration order.
TRAJECTORY_FIELDS = ("positions", "velocities", "accelerations", "effort")

_HEADER_LE = b"\x00\x01\x00\x00"
_NS_PER_S = 1_000_000_000


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw) + 1) + raw + b"\x00"


def _stamp(stamp_ns: int) -> bytes:
    """A ``builtin_interfaces/Time`` of ``stamp_ns`` [ns]."""
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    if not -(1 << 31) <= sec < 1 << 31:
        raise ValueError(f"stamp {stamp_ns!r} ns: outside the int32 seconds of a Time")
    return struct.pack("<iI", sec, nanosec)


class _Writer:
    """Sequential CDR (little endian) writer with alignment relative to the payload start."""

    __slots__ = ("out", "pads")

    def __init__(self) -> None:
        self.out = bytearray(_HEADER_LE)
        self.pads: list[tuple[int, int]] = []  # (start, end) of every alignment padding

    def _align(self, size: int) -> None:
        n = -(len(self.out) - 4) % size
        if n:
            self.pads.append((len(self.out), len(self.out) + n))
            self.out += b"\x00" * n

    def string(self, text: str) -> None:
        self._align(4)
        self.out += _string(text)

    def stamp(self, stamp_ns: int) -> None:
        self._align(4)
        self.out += _stamp(stamp_ns)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        """A ``std_msgs/Header``."""
        self.stamp(stamp_ns)
        self.string(frame_id)

    def strings(self, texts: Sequence[str]) -> None:
        """A ``string[]`` sequence."""
        self.count(len(texts))
        for text in texts:
            self.string(str(text))

    def count(self, n: int) -> None:
        self._align(4)
        self.out += struct.pack("<I", n)

    def doubles(self, values) -> None:
        arr = np.asarray(values, dtype="<f8").reshape(-1)
        self.count(arr.size)
        if arr.size:
            self._align(8)
            self.out += arr.tobytes()

    def fixed_doubles(self, values) -> None:
        """Doubles of a fixed-size field (e.g. a ``Vector3``): aligned, without a count."""
        self._align(8)
        self.out += np.asarray(values, dtype="<f8").reshape(-1).tobytes()

    def byte(self, value: int) -> None:
        self.out.append(value)


@functools.lru_cache(maxsize=64)
def _record(field_index: int, n_values: int) -> np.dtype:
    """A point whose only non-empty sequence is field ``field_index`` (``n_values`` doubles,
    no padding before them), as a structured little-endian dtype."""
    names, formats, offsets = [], [], []
    end = 0
    for i in range(len(TRAJECTORY_FIELDS)):
        names.append(f"count{i}")
        formats.append("<u4")
        offsets.append(end)
        end += 4
        if i == field_index and n_values:
            names.append("values")
            formats.append(("<f8", (n_values,)))
            offsets.append(end)
            end += 8 * n_values
    names += ["sec", "nanosec"]
    formats += ["<i4", "<u4"]
    offsets += [end, end + 4]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": end + 8})


def _encoded_points(values: np.ndarray, field_index: int, step_ns: int, offset: int,
                    times_ns: np.ndarray | None = None) -> bytes:
    """The points of :func:`encode_trajectory`, starting ``offset`` bytes after the header
    (point j at ``j * step_ns``, or at ``times_ns[j]`` when given).

    A point without padding is 4 * 4 (the four sequence counts) + 8 * n_values + 8 (the
    duration) bytes, a multiple of 8: only the first point may need 4 bytes of padding
    before its doubles, after it every point's doubles are aligned.  So the points are
    fixed-size records, built at once with a structured dtype, and the first point's
    padding is inserted afterwards.
    """
    n_points, n_values = values.shape
    points = np.zeros(n_points, dtype=_record(field_index, n_values))
    points[f"count{field_index}"] = n_values
    if n_values:
        points["values"] = values
    if times_ns is None:
        times_ns = np.arange(n_points, dtype=np.int64) * step_ns
    sec, nanosec = np.divmod(np.asarray(times_ns, dtype=np.int64), _NS_PER_S)
    points["sec"] = sec
    points["nanosec"] = nanosec
    data = points.tobytes()
    at = 4 * (field_index + 1)  # where the doubles start in an unpadded point
    pad = -(offset + at) % 8 if n_values and n_points else 0
    return data[:at] + b"\x00" * pad + data[at:] if pad else data


def encode_trajectory(stamp_ns: int, joint_names: Sequence[str], step_ns: int,
                      samples: np.ndarray, field: str = "positions",
                      frame_id: str = "") -> bytes:
    """Serialized JointTrajectory (CDR little endian) with one point per row of ``samples``.

    Point j carries row j in ``field`` (the other three sequences empty) and
    ``time_from_start = j * step_ns``.  ``stamp_ns`` is the header stamp in nanoseconds.
    """
    if field not in TRAJECTORY_FIELDS:
        raise ValueError(f"field {field!r}: expected one of {TRAJECTORY_FIELDS}")
    values = np.asarray(samples, dtype="<f8")
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim != 2:
        raise ValueError(f"samples of shape {values.shape}: expected (n_points, n_joints)")
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.strings(joint_names)
    w.count(values.shape[0])
    w.out += _encoded_points(values, TRAJECTORY_FIELDS.index(field), int(step_ns),
                             len(w.out) - 4)
    return bytes(w.out)


class _Layout:
    """Reference bytes of one message layout and its variable byte ranges (the stamp, the
    doubles and every alignment padding, whose content a serializer need not zero).

    :meth:`matches` compares every other byte with the reference: 32-bit words that are
    fixed throughout at once, the fixed bytes of the other words one by one.
    """

    __slots__ = ("size", "words", "word_ref", "bytes", "byte_ref")

    def __init__(self, reference: bytes, variable) -> None:
        size = len(reference)
        fixed = np.ones(size + -size % 4, dtype=bool)
        for start, end in variable:
            fixed[start:end] = False
        fixed[size:] = False
        per_word = fixed.reshape(-1, 4)
        whole = per_word.all(axis=1)
        self.words = np.flatnonzero(whole)
        self.bytes = np.flatnonzero(np.repeat(~whole, 4) & fixed)
        ref = np.frombuffer(reference + bytes(-size % 4), dtype=np.uint8)
        self.word_ref = ref.view("<u4")[self.words].tobytes()
        self.byte_ref = ref[self.bytes].tobytes()
        self.size = size

    def matches(self, data: bytes) -> bool:
        """True if ``data`` starts with this layout (trailing bytes, as some serializers
        leave after the last field, are ignored)."""
        if len(data) < self.size:
            return False
        head = np.frombuffer(data, dtype=np.uint8, count=self.size - self.size % 4)
        if head.view("<u4")[self.words].tobytes() != self.word_ref:
            return False
        return np.frombuffer(data, dtype=np.uint8, count=self.size)[
            self.bytes].tobytes() == self.byte_ref


class _TrajectoryTemplate:
    """The bytes :func:`encode_trajectory` writes for one layout, with the stamp and the
    doubles as the only variable parts (see :func:`read_trajectory`)."""

    __slots__ = ("layout", "values_at", "shape", "stride", "field")

    def time_offset(self, field: str) -> int:
        """Bytes from the start of a point's doubles to its ``time_from_start``."""
        return 8 * self.shape[1] + 4 * (len(TRAJECTORY_FIELDS) - 1
                                        - TRAJECTORY_FIELDS.index(field))

    def times(self, data: bytes) -> np.ndarray:
        """``time_from_start`` of every point [ns] of bytes :meth:`read` accepted."""
        n_points, width = self.shape
        if not n_points:
            return np.empty(0, dtype=np.int64)
        at = self.values_at + self.time_offset(self.field)
        sec = np.ndarray((n_points,), dtype="<i4", buffer=data, offset=at,
                         strides=(self.stride,))
        nanosec = np.ndarray((n_points,), dtype="<u4", buffer=data, offset=at + 4,
                             strides=(self.stride,))
        return sec.astype(np.int64) * _NS_PER_S + nanosec.astype(np.int64)

    def __init__(self, names: tuple[str, ...], field: str, width: int, step_ns: int,
                 n_points: int, timed: bool = False) -> None:
        w = _Writer()
        w.header(0, "")
        w.strings(names)
        w.count(n_points)
        ref = bytes(w.out) + _encoded_points(np.zeros((n_points, width)),
                                             TRAJECTORY_FIELDS.index(field), step_ns,
                                             len(w.out) - 4)
        at, pad, self.stride = _points_geometry(len(w.out), field, width, n_points)
        self.values_at = at + pad
        self.shape = (n_points, width)
        self.field = field
        variable = [(4, 12), *w.pads, (at, at + pad)]
        variable += [(self.values_at + j * self.stride,
                      self.values_at + j * self.stride + 8 * width)
                     for j in range(n_points if width else 0)]
        if timed:  # the time of each point (after its doubles and later counts) too
            variable += [(self.values_at + j * self.stride + self.time_offset(field),
                          self.values_at + j * self.stride + self.time_offset(field) + 8)
                         for j in range(n_points if width else 0)]
        self.layout = _Layout(ref, variable)

    def read(self, data: bytes) -> tuple[int, np.ndarray] | None:
        if not self.layout.matches(data):
            return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        if not all(self.shape):  # no doubles (and maybe no buffer past the counts)
            return sec * _NS_PER_S + nanosec, np.empty(self.shape)
        values = np.ndarray(self.shape, dtype="<f8", buffer=data, offset=self.values_at,
                            strides=(self.stride, 8))
        return sec * _NS_PER_S + nanosec, np.array(values, dtype=float)


def _points_geometry(points_at: int, field: str, width: int,
                     n_points: int) -> tuple[int, int, int]:
    """Where :func:`_encoded_points` puts the first point's doubles when the points start at
    ``points_at``: ``(offset before padding, padding, bytes per point)``."""
    at = points_at + 4 * (TRAJECTORY_FIELDS.index(field) + 1)
    pad = -(at - 4) % 8 if width and n_points else 0
    return at, pad, 4 * 4 + 8 * width + 8


@functools.lru_cache(maxsize=64)
def _trajectory_count_at(names: tuple[str, ...]) -> int:
    """Offset of the point count of a trajectory with these joints and an empty frame id."""
    w = _Writer()
    w.header(0, "")
    w.strings(names)
    w._align(4)
    return len(w.out)


_trajectory_template = functools.lru_cache(maxsize=32)(_TrajectoryTemplate)


def read_trajectory(data: bytes, joint_names: Sequence[str], field: str,
                    step_ns: int) -> tuple[int, np.ndarray] | None:
    """``(stamp_ns, samples)`` if ``data`` are exactly the bytes :func:`encode_trajectory`
    writes for these joints, field and step (empty frame id), else None.

    ``samples`` has one row per point and one column per joint.  The check compares every
    byte but the stamp and the doubles with a reference encoding (cached per layout), so
    accepted bytes carry exactly these names, counts and ``time_from_start = j * step_ns``.
    """
    names = tuple(joint_names)
    count_at = _trajectory_count_at(names)
    if len(data) < count_at + 4 or data[:4] != _HEADER_LE:
        return None
    (n_points,) = struct.unpack_from("<I", data, count_at)
    if field not in TRAJECTORY_FIELDS:
        return None
    width = len(names)
    _at, pad, stride = _points_geometry(count_at + 4, field, width, n_points)
    if len(data) < count_at + 4 + pad + n_points * stride:
        return None  # (before a template of that many points is built)
    return _trajectory_template(names, field, width, int(step_ns), n_points).read(data)


def encode_timed_trajectory(stamp_ns: int, joint_names: Sequence[str], times_ns,
                            samples: np.ndarray, field: str = "positions") -> bytes:
    """Serialized JointTrajectory (CDR little endian) with one point per row of ``samples``
    at ``time_from_start = times_ns[j]`` [ns, >= 0] (empty frame id): the layout of
    :func:`encode_trajectory` with times of the points' own."""
    if field not in TRAJECTORY_FIELDS:
        raise ValueError(f"field {field!r}: expected one of {TRAJECTORY_FIELDS}")
    values = np.asarray(samples, dtype="<f8")
    if values.ndim == 1:
        values = values[:, None]
    times = np.asarray(times_ns, dtype=np.int64).reshape(-1)
    if values.ndim != 2 or times.shape != (values.shape[0],):
        raise ValueError(f"samples of shape {values.shape} and {times.size} times: expected "
                         "(n_points, n_joints) and one time per point")
    if times.size and (times.min() < 0 or times.max() >= (1 << 31) * _NS_PER_S):
        raise ValueError("point times outside [0, 2^31) s: expected durations of a Duration")
    w = _Writer()
    w.header(stamp_ns, "")
    w.strings(joint_names)
    w.count(values.shape[0])
    w.out += _encoded_points(values, TRAJECTORY_FIELDS.index(field), 0, len(w.out) - 4,
                             times_ns=times)
    return bytes(w.out)


def read_timed_trajectory(data: bytes, joint_names: Sequence[str],
                          field: str) -> tuple[int, np.ndarray, np.ndarray] | None:
    """``(stamp_ns, times_ns, samples)`` if ``data`` are exactly the bytes
    :func:`encode_timed_trajectory` writes for these joints and field, else None.

    Every byte but the stamp, the doubles and the points' times is compared with a
    reference encoding (cached per number of points).
    """
    names = tuple(joint_names)
    count_at = _trajectory_count_at(names)
    if len(data) < count_at + 4 or data[:4] != _HEADER_LE or field not in TRAJECTORY_FIELDS:
        return None
    (n_points,) = struct.unpack_from("<I", data, count_at)
    width = len(names)
    _at, pad, stride = _points_geometry(count_at + 4, field, width, n_points)
    if not width or len(data) < count_at + 4 + pad + n_points * stride:
        return None
    template = _trajectory_template(names, field, width, 0, n_points, True)
    read = template.read(data)
    if read is None:
        return None
    return read[0], template.times(data), read[1]


def encode_joint_state(stamp_ns: int, names: Sequence[str], position=(), velocity=(),
                       effort=(), frame_id: str = "") -> bytes:
    """Serialized ``sensor_msgs/JointState`` (CDR little endian)."""
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.strings(names)
    for values in (position, velocity, effort):
        w.doubles(values)
    return bytes(w.out)


class _NamedValuesTemplate:
    """The bytes :func:`encode_joint_state` writes for fixed names and ``position`` only
    (empty frame id): built once per names, then only the stamp and the doubles change."""

    __slots__ = ("layout", "values_at", "n", "between", "tail")

    def __init__(self, names: tuple[str, ...]) -> None:
        self.n = len(names)
        reference = encode_joint_state(0, names, np.zeros(self.n))
        w = _Writer()  # the same bytes again, to learn the offsets and the padding
        w.header(0, "")
        w.strings(names)
        w.count(self.n)
        if self.n:
            w._align(8)
        self.values_at = len(w.out)
        end = self.values_at + 8 * self.n
        self.between = reference[12:self.values_at]  # frame id, names, count, padding
        self.tail = reference[end:]  # the empty velocity and effort
        self.layout = _Layout(reference, [(4, 12), *w.pads, (self.values_at, end)])

    def read(self, data: bytes) -> tuple[int, np.ndarray] | None:
        if not self.layout.matches(data):
            return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        values = np.frombuffer(data, dtype="<f8", count=self.n, offset=self.values_at)
        return sec * _NS_PER_S + nanosec, values.astype(float)

    def write(self, stamp_ns: int, values: Sequence[float]) -> bytes:
        doubles = np.asarray(values, dtype="<f8")
        if doubles.shape != (self.n,):
            raise ValueError(f"{doubles.size} values: expected {self.n}, one per name")
        return b"".join((_HEADER_LE, _stamp(stamp_ns), self.between, doubles.tobytes(),
                         self.tail))


_named_values_template = functools.lru_cache(maxsize=32)(_NamedValuesTemplate)


def encode_named_values(stamp_ns: int, names: Sequence[str], values: Sequence[float]) -> bytes:
    """Serialized ``sensor_msgs/JointState`` with ``values`` in ``position`` (velocity and
    effort empty, empty frame id): :func:`encode_joint_state` of these, from a template
    cached per names."""
    return _named_values_template(tuple(names)).write(stamp_ns, values)


def read_named_values(data: bytes, names: Sequence[str]) -> tuple[int, np.ndarray] | None:
    """``(stamp_ns, position)`` if ``data`` are exactly the bytes :func:`encode_named_values`
    writes for these names, else None.

    Everything but the stamp and the doubles is compared with a reference encoding.
    """
    return _named_values_template(tuple(names)).read(data)


class _ValuesWithStdTemplate:
    """The bytes :func:`encode_joint_state` writes for fixed names with ``position`` and
    ``effort`` (one value per name each, empty velocity and frame id)."""

    __slots__ = ("layout", "position_at", "effort_at", "n", "head", "middle", "tail")

    def __init__(self, names: tuple[str, ...]) -> None:
        self.n = n = len(names)
        reference = encode_joint_state(0, names, np.zeros(n), (), np.zeros(n))
        w = _Writer()  # the same bytes again, to learn the offsets and the padding
        w.header(0, "")
        w.strings(names)
        w.count(n)
        if n:
            w._align(8)
        self.position_at = len(w.out)
        w.out += bytes(8 * n)
        w.count(0)
        w.count(n)
        if n:
            w._align(8)
        self.effort_at = len(w.out)
        self.head = reference[12:self.position_at]
        self.middle = reference[self.position_at + 8 * n:self.effort_at]
        self.tail = reference[self.effort_at + 8 * n:]
        self.layout = _Layout(reference, [(4, 12), *w.pads,
                                          (self.position_at, self.position_at + 8 * n),
                                          (self.effort_at, self.effort_at + 8 * n)])

    def read(self, data: bytes) -> tuple[int, np.ndarray, np.ndarray] | None:
        if not self.layout.matches(data):
            return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        position = np.frombuffer(data, dtype="<f8", count=self.n, offset=self.position_at)
        effort = np.frombuffer(data, dtype="<f8", count=self.n, offset=self.effort_at)
        return sec * _NS_PER_S + nanosec, position.astype(float), effort.astype(float)

    def write(self, stamp_ns: int, values, stds) -> bytes:
        position = np.asarray(values, dtype="<f8")
        effort = np.asarray(stds, dtype="<f8")
        if position.shape != (self.n,) or effort.shape != (self.n,):
            raise ValueError(f"{position.size} values and {effort.size} deviations: expected "
                             f"{self.n} of each, one per name")
        # the padding before the effort depends on nothing but the names: the middle bytes
        # are fixed
        return b"".join((_HEADER_LE, _stamp(stamp_ns), self.head, position.tobytes(),
                         self.middle, effort.tobytes(), self.tail))


_values_with_std_template = functools.lru_cache(maxsize=8)(_ValuesWithStdTemplate)


def encode_values_with_std(stamp_ns: int, names: Sequence[str], values: Sequence[float],
                           stds: Sequence[float]) -> bytes:
    """Serialized ``sensor_msgs/JointState`` with ``values`` in ``position`` and their
    standard deviations ``stds`` in ``effort`` (velocity empty, empty frame id):
    :func:`encode_joint_state` of these, from a template cached per names."""
    return _values_with_std_template(tuple(names)).write(stamp_ns, values, stds)


def read_values_with_std(data: bytes,
                         names: Sequence[str]) -> tuple[int, np.ndarray, np.ndarray] | None:
    """``(stamp_ns, position, effort)`` if ``data`` are exactly the bytes
    :func:`encode_values_with_std` writes for these names, else None."""
    return _values_with_std_template(tuple(names)).read(data)


@dataclass(frozen=True)
class Status:
    """One ``diagnostic_msgs/DiagnosticStatus``: level (0 OK, 1 WARN, 2 ERROR, 3 STALE),
    name, message, hardware id and the key/value pairs (both strings)."""

    level: int
    name: str
    message: str = ""
    hardware_id: str = ""
    values: tuple[tuple[str, str], ...] = ()


def encode_diagnostic_array(stamp_ns: int, statuses: Sequence[Status],
                            frame_id: str = "") -> bytes:
    """Serialized ``diagnostic_msgs/DiagnosticArray`` (CDR little endian)."""
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.count(len(statuses))
    for status in statuses:
        if not 0 <= int(status.level) <= 255:
            raise ValueError(f"status level {status.level!r}: expected a byte (0..255)")
        w.byte(int(status.level))
        w.string(status.name)
        w.string(status.message)
        w.string(status.hardware_id)
        w.count(len(status.values))
        for key, value in status.values:
            w.string(key)
            w.string(value)
    return bytes(w.out)


def encode_clock(stamp_ns: int) -> bytes:
    """Serialized ``rosgraph_msgs/Clock`` (CDR little endian)."""
    return _HEADER_LE + _stamp(stamp_ns)


def encode_wrench_stamped(stamp_ns: int, frame_id: str, force=(0.0, 0.0, 0.0),
                          torque=(0.0, 0.0, 0.0)) -> bytes:
    """Serialized ``geometry_msgs/WrenchStamped`` (CDR little endian)."""
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.fixed_doubles([*force, *torque])
    return bytes(w.out)


def read_header_stamp(data: bytes) -> int | None:
    """``header.stamp`` [ns] of a serialized message that starts with a ``std_msgs/Header``
    (or a ``builtin_interfaces/Time``, e.g. ``rosgraph_msgs/Clock``) in CDR of either byte
    order; None for fewer than 12 bytes or another encapsulation."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from("<iI" if data[1] else ">iI", data, 4)
    return sec * _NS_PER_S + nanosec
