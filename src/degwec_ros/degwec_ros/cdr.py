"""Fast CDR encoding and decoding of the project's hot-path messages (no rclpy needed).

``trajectory_msgs/JointTrajectory`` (forecast, plan, prediction) and ``sensor_msgs/JointState``
(state, costs, weights) and ``diagnostic_msgs/DiagnosticArray`` (status) both ways;
``rosgraph_msgs/Clock`` and ``geometry_msgs/WrenchStamped`` are only encoded, and the stamp
of any message with a header can be read.

Why: a forecast, a plan and a prediction are JointTrajectory messages of N + 1 = 121 points.
Building or reading them through the generated Python classes creates one
``JointTrajectoryPoint`` and one ``Duration`` object per point, which costs several
milliseconds per message, about as much as a solve; a JointState or a status of two dozen
key/values costs about twice as much to build and serialize through the classes as here
(45 against 22 us, 160 against 100 us), and reading them costs 65 against 15 us and 145
against 98 us (``bench/bench_cdr.py``).  The nodes therefore publish the
serialized bytes built here (``Publisher.publish(bytes)``) and read the bytes of raw
subscriptions; what travels is the standard message, so ``ros2 topic echo``, rosbag2 and
every other reader see ordinary messages.

Two ways of reading:

* the decoders (:func:`decode_trajectory`, :func:`decode_joint_state`,
  :func:`decode_diagnostic_array`) read any message of the type in a supported
  encapsulation;
* the template readers (:func:`read_named_values`, :func:`read_trajectory`) accept only the
  layout this module's encoders write for the expected joint names (and time step), and read
  the stamp and the doubles at their known offsets.  Every other byte of the message except
  alignment padding (whose content a serializer need not zero) is compared with a reference
  encoding, so bytes they accept always mean what they return; for any other message
  (another frame id, other names, counts or times, big endian ...) they return None and the
  caller decodes.  They make a per-step message cost a few microseconds to read.

Format: the CDR encapsulation of the DDS wire format (OMG CDR / XCDR version 1, as used by the
ROS 2 middlewares): a 4-byte header (``00 01 00 00`` little endian, ``00 00 00 00`` big
endian), then the fields in declaration order, every primitive aligned to its size relative to
the first byte after the header, strings as a uint32 length (including the terminating NUL)
and the bytes, sequences as a uint32 count and the elements (an empty sequence has no
elements and hence no alignment padding).  Other encapsulations (e.g. XCDR version 2) are
refused with :class:`CdrError`; callers may then fall back to the middleware's deserializer.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["CdrError", "Trajectory", "encode_trajectory", "decode_trajectory", "read_trajectory",
           "TRAJECTORY_FIELDS", "JointStateData", "encode_joint_state", "decode_joint_state",
           "read_named_values", "Status", "encode_diagnostic_array", "decode_diagnostic_array",
           "decode_header_stamp", "encode_clock", "encode_wrench_stamped"]

#: The float64 sequences of a JointTrajectoryPoint, in declaration order.
TRAJECTORY_FIELDS = ("positions", "velocities", "accelerations", "effort")

_HEADER_LE = b"\x00\x01\x00\x00"
_MAX_STRING = 1 << 16
_MAX_ITEMS = 1 << 24


class CdrError(ValueError):
    """Bytes that are not a message of the expected type in a supported CDR encapsulation."""


@dataclass(frozen=True)
class Trajectory:
    """A decoded JointTrajectory.

    ``samples[field]`` is an array of shape (n_points, n_values) if every point has the same
    number of values in that field, else a list of 1-D arrays (one per point);
    ``times_ns[j]`` is the ``time_from_start`` of point j in nanoseconds.
    """

    stamp_ns: int
    frame_id: str
    joint_names: tuple[str, ...]
    times_ns: np.ndarray
    samples: dict[str, object]

    @property
    def n_points(self) -> int:
        return int(self.times_ns.size)


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw) + 1) + raw + b"\x00"


@functools.lru_cache(maxsize=64)
def _record(order: str, field_index: int, n_values: int, pad: int) -> np.dtype:
    """A point whose only non-empty sequence is field ``field_index`` (``n_values`` doubles
    after ``pad`` bytes of padding), as a structured dtype of byte order ``order``."""
    u4, names, formats, offsets = order + "u4", [], [], []
    end = 0
    for i in range(len(TRAJECTORY_FIELDS)):
        names.append(f"count{i}")
        formats.append(u4)
        offsets.append(end)
        end += 4
        if i == field_index and n_values:
            names.append("values")
            formats.append((order + "f8", (n_values,)))
            offsets.append(end + pad)
            end += pad + 8 * n_values
    names += ["sec", "nanosec"]
    formats += [order + "i4", u4]
    offsets += [end, end + 4]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": end + 8})


def _encoded_points(values: np.ndarray, field_index: int, step_ns: int, offset: int) -> bytes:
    """The points of :func:`encode_trajectory`, starting ``offset`` bytes after the header.

    A point without padding is 4 * 4 (the four sequence counts) + 8 * n_values + 8 (the
    duration) bytes, a multiple of 8: only the first point may need 4 bytes of padding
    before its doubles, after it every point's doubles are aligned.  So the points are
    fixed-size records, built at once with a structured dtype, and the first point's
    padding is inserted afterwards.
    """
    n_points, n_values = values.shape
    points = np.zeros(n_points, dtype=_record("<", field_index, n_values, 0))
    points[f"count{field_index}"] = n_values
    if n_values:
        points["values"] = values
    sec, nanosec = np.divmod(np.arange(n_points, dtype=np.int64) * step_ns, 1_000_000_000)
    points["sec"] = sec
    points["nanosec"] = nanosec
    data = points.tobytes()
    at = 4 * (field_index + 1)  # where the doubles start in an unpadded point
    pad = -(offset + at) % 8 if n_values and n_points else 0
    return data[:at] + b"\x00" * pad + data[at:] if pad else data


class _Empty(dict):
    """(n, 0) read-only empty arrays by n."""

    def __missing__(self, n: int) -> np.ndarray:
        arr = np.empty((n, 0))
        arr.setflags(write=False)
        if len(self) < 64:
            self[n] = arr
        return arr


_EMPTY = _Empty()


def _single_field_points(view: memoryview, reader: _Reader, n_points: int,
                         counts: list[int]):
    """Points laid out as :func:`_encoded_points` writes them (one non-empty sequence, the
    same count in every point), read as structured records; None for any other layout."""
    nonzero = [i for i, n in enumerate(counts) if n]
    if len(nonzero) > 1:
        return None
    field_index = nonzero[0] if nonzero else 0
    n_values = counts[field_index]
    start = reader.pos
    pad = -(start - 4 + 4 * (field_index + 1)) % 8 if n_values else 0
    first, rest = _record(reader.order, field_index, n_values, pad), \
        _record(reader.order, field_index, n_values, 0)
    end = start + first.itemsize + (n_points - 1) * rest.itemsize
    if end > reader.end:
        return None
    # The first point was read by the caller already; the others are records whose counts
    # must all be the first point's.
    records = np.frombuffer(view, dtype=rest, count=n_points - 1,
                            offset=start + first.itemsize)
    for i, n in enumerate(counts):
        if not (records[f"count{i}"] == n).all():
            return None
    head = np.frombuffer(view, dtype=first, count=1, offset=start)[0]
    times = np.empty(n_points, dtype=np.int64)
    times[0] = int(head["sec"]) * 1_000_000_000 + int(head["nanosec"])
    np.multiply(records["sec"], 1_000_000_000, out=times[1:], dtype=np.int64)
    times[1:] += records["nanosec"]
    samples: dict[str, object] = {f: _EMPTY[n_points] for f in TRAJECTORY_FIELDS}
    if n_values:
        values = np.empty((n_points, n_values), dtype=float)
        values[0] = head["values"]
        values[1:] = records["values"]
        samples[TRAJECTORY_FIELDS[field_index]] = values
    reader.pos = end
    return times, samples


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


def decode_trajectory(data: bytes) -> Trajectory:
    """Decode the bytes of a serialized JointTrajectory; raises :class:`CdrError`."""
    view, reader = _open(data)
    sec, nanosec = reader.unpack("iI", 4)
    frame_id = reader.string()
    n_names = reader.count()
    names = tuple(reader.string() for _ in range(n_names))
    n_points = reader.count()
    samples = _regular_points(view, reader, n_points) if n_points else None
    if samples is None:
        samples = _points(reader, n_points)
    times, samples = samples
    return Trajectory(stamp_ns=sec * 1_000_000_000 + nanosec, frame_id=frame_id,
                      joint_names=names, times_ns=times, samples=samples)


def _open(data: bytes) -> tuple[memoryview, _Reader]:
    """A reader positioned after the encapsulation header; CdrError for other encodings."""
    view = memoryview(data)
    if len(view) < 4:
        raise CdrError(f"{len(view)} bytes: too short for a CDR message")
    header = bytes(view[:4])
    if header[:2] == b"\x00\x01":
        order = "<"
    elif header[:2] == b"\x00\x00":
        order = ">"
    else:
        raise CdrError(f"encapsulation {header[:2].hex()}: expected CDR (0000 or 0001)")
    return view, _Reader(view, order)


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

    __slots__ = ("layout", "values_at", "shape", "stride")

    def __init__(self, names: tuple[str, ...], field: str, width: int, step_ns: int,
                 n_points: int) -> None:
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
        variable = [(4, 12), *w.pads, (at, at + pad)]
        variable += [(self.values_at + j * self.stride,
                      self.values_at + j * self.stride + 8 * width)
                     for j in range(n_points if width else 0)]
        self.layout = _Layout(ref, variable)

    def read(self, data: bytes) -> tuple[int, np.ndarray] | None:
        if not self.layout.matches(data):
            return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        values = np.ndarray(self.shape, dtype="<f8", buffer=data, offset=self.values_at,
                            strides=(self.stride, 8))
        return sec * 1_000_000_000 + nanosec, np.array(values, dtype=float)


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


def _points(reader: _Reader, n_points: int) -> tuple[np.ndarray, dict[str, object]]:
    """Read ``n_points`` points one field at a time (any layout)."""
    times = np.empty(n_points, dtype=np.int64)
    lengths = np.empty((n_points, 4), dtype=np.int64)
    chunks: dict[str, list[np.ndarray]] = {f: [] for f in TRAJECTORY_FIELDS}
    dtype = np.dtype(reader.order + "f8")
    for j in range(n_points):
        for i, field in enumerate(TRAJECTORY_FIELDS):
            n = reader.count()
            lengths[j, i] = n
            chunks[field].append(reader.doubles(n, dtype))
        t_sec, t_nanosec = reader.unpack("iI", 4)
        times[j] = t_sec * 1_000_000_000 + t_nanosec
    samples: dict[str, object] = {}
    for i, field in enumerate(TRAJECTORY_FIELDS):
        if n_points and np.all(lengths[:, i] == lengths[0, i]):
            samples[field] = (np.concatenate(chunks[field]).reshape(n_points, lengths[0, i])
                              if lengths[0, i] else np.empty((n_points, 0)))
        else:
            samples[field] = chunks[field] if n_points else np.empty((0, 0))
    return times, samples


def _regular_points(view: memoryview, reader: _Reader, n_points: int):
    """Vectorized read of points that all have the counts of the first point, else None.

    The offsets of every count, value block and time are computed for that hypothesis and
    the counts are then checked against the bytes, so a message with another layout is
    never misread: it returns None and is read point by point.
    """
    start = reader.pos
    counts = []
    for _ in TRAJECTORY_FIELDS:
        n = reader.count()
        counts.append(n)
        reader.doubles(n, np.dtype(reader.order + "f8"))
    reader.pos = start
    fast = _single_field_points(view, reader, n_points, counts)
    if fast is not None:
        return fast
    # Offsets inside a point depend only on whether it starts 8-aligned (phase 0) or not.
    templates = {}
    for phase in (0, 4):
        pos = 4 + phase  # an absolute offset with that phase
        count_at, value_at = [], []
        for n in counts:
            pos += -pos % 4
            count_at.append(pos)
            pos += 4
            if n:
                pos += -(pos - 4) % 8
            value_at.append(pos)
            pos += 8 * n
        pos += -pos % 4
        base = 4 + phase
        templates[phase] = (np.asarray(count_at) - base, np.asarray(value_at) - base,
                            pos - base, pos + 8 - base)
    size = {phase: t[3] for phase, t in templates.items()}
    p0 = (start - 4) % 8
    p1 = (p0 + size[p0]) % 8
    j = np.arange(n_points, dtype=np.int64)
    if p1 == p0:
        starts = start + j * size[p0]
    elif (p1 + size[p1]) % 8 == p1:
        starts = start + size[p0] + (j - 1) * size[p1]
        starts[0] = start
    else:
        starts = start + (j // 2) * (size[p0] + size[p1]) + (j % 2) * size[p0]
    pos = int(starts[-1]) + size[int((starts[-1] - 4) % 8)]
    phases = (starts - 4) % 8
    if pos > reader.end:
        return None
    count_at = np.where(phases[:, None] == 0, templates[0][0], templates[4][0]) + starts[:, None]
    value_at = np.where(phases[:, None] == 0, templates[0][1], templates[4][1]) + starts[:, None]
    time_at = np.where(phases == 0, templates[0][2], templates[4][2]) + starts
    words = np.frombuffer(view, dtype=reader.order + "u4", count=pos // 4)
    if not np.array_equal(words[count_at // 4], np.broadcast_to(
            np.asarray(counts, dtype=np.uint32), count_at.shape)):
        return None
    time_index = time_at // 4
    seconds = words[time_index].astype(np.int64)
    seconds[seconds >= 1 << 31] -= 1 << 32  # int32
    times = seconds * 1_000_000_000 + words[time_index + 1].astype(np.int64)
    floats = np.frombuffer(view, dtype=reader.order + "f8", count=(pos - 4) // 8, offset=4)
    samples: dict[str, object] = {}
    for i, field in enumerate(TRAJECTORY_FIELDS):
        if counts[i]:
            index = ((value_at[:, i] - 4) // 8)[:, None] + np.arange(counts[i])
            samples[field] = floats[index]
        else:
            samples[field] = np.empty((n_points, 0))
    reader.pos = pos
    return times, samples


_struct = functools.lru_cache(maxsize=None)(struct.Struct)


class _Reader:
    """Sequential reader of CDR primitives with alignment relative to the payload start."""

    __slots__ = ("view", "order", "pos", "end")

    def __init__(self, view: memoryview, order: str) -> None:
        self.view = view
        self.order = order
        self.pos = 4
        self.end = len(view)

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def _need(self, n: int) -> None:
        if self.pos + n > self.end:
            raise CdrError(f"truncated message: {n} bytes needed at offset {self.pos - 4}, "
                           f"{self.end - self.pos} left")

    def unpack(self, fmt: str, align: int) -> tuple:
        self._align(align)
        packer = _struct(self.order + fmt)
        self._need(packer.size)
        values = packer.unpack_from(self.view, self.pos)
        self.pos += packer.size
        return values

    def count(self) -> int:
        self.pos += -(self.pos - 4) % 4
        if self.pos + 4 > self.end:
            self._need(4)
        (n,) = _struct(self.order + "I").unpack_from(self.view, self.pos)
        self.pos += 4
        if n > _MAX_ITEMS:
            raise CdrError(f"sequence of {n} elements at offset {self.pos - 8}: implausible")
        return n

    def string(self) -> str:
        n = self.count()
        if n > _MAX_STRING:
            raise CdrError(f"string of {n} bytes: longer than {_MAX_STRING}")
        self._need(n)
        start = self.pos
        self.pos += n
        if n == 0:
            return ""
        if self.view[start + n - 1] != 0:
            raise CdrError("string without its terminating NUL")
        try:
            return str(self.view[start:start + n - 1], "utf-8")
        except UnicodeDecodeError as exc:
            raise CdrError(f"string is not UTF-8: {exc}") from None

    def string_list(self, n: int) -> list[str]:
        """``n`` consecutive strings (what :meth:`string` reads n times, with less overhead
        per string: key/value lists are long)."""
        view, pos, end = self.view, self.pos, self.end
        unpack = _struct(self.order + "I").unpack_from
        out = []
        try:
            for _ in range(n):
                pos += -(pos - 4) % 4
                (size,) = unpack(view, pos)
                pos += 4
                if size == 0:
                    out.append("")
                    continue
                if size > _MAX_STRING or pos + size > end:
                    raise CdrError(f"string of {size} bytes at offset {pos - 8}: beyond the "
                                   "message or implausible")
                if view[pos + size - 1] != 0:
                    raise CdrError("string without its terminating NUL")
                out.append(str(view[pos:pos + size - 1], "utf-8"))
                pos += size
        except struct.error:
            raise CdrError(f"truncated message: a string length needed at offset {pos - 4}") \
                from None
        except UnicodeDecodeError as exc:
            raise CdrError(f"string is not UTF-8: {exc}") from None
        self.pos = pos
        return out

    def doubles(self, n: int, dtype: np.dtype) -> np.ndarray:
        if n == 0:
            return np.empty(0)
        self._align(8)
        self._need(8 * n)
        values = np.frombuffer(self.view, dtype=dtype, count=n, offset=self.pos)
        self.pos += 8 * n
        return values


# --------------------------------------------------------------------------------------------
# sensor_msgs/JointState and diagnostic_msgs/DiagnosticArray
# --------------------------------------------------------------------------------------------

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
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        if not -(1 << 31) <= sec < 1 << 31:
            raise ValueError(f"stamp {stamp_ns!r} ns: outside the int32 seconds of a Time")
        self._align(4)
        self.out += struct.pack("<iI", sec, nanosec)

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


def decode_header_stamp(data: bytes) -> int:
    """``header.stamp`` [ns] of a serialized message that starts with a ``std_msgs/Header``
    (or a ``builtin_interfaces/Time``, e.g. ``rosgraph_msgs/Clock``); raises CdrError."""
    _view, reader = _open(data)
    sec, nanosec = reader.unpack("iI", 4)
    return sec * 1_000_000_000 + nanosec


def encode_clock(stamp_ns: int) -> bytes:
    """Serialized ``rosgraph_msgs/Clock`` (CDR little endian)."""
    w = _Writer()
    w.stamp(stamp_ns)
    return bytes(w.out)


def encode_wrench_stamped(stamp_ns: int, frame_id: str, force=(0.0, 0.0, 0.0),
                          torque=(0.0, 0.0, 0.0)) -> bytes:
    """Serialized ``geometry_msgs/WrenchStamped`` (CDR little endian)."""
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.fixed_doubles([*force, *torque])
    return bytes(w.out)


def encode_joint_state(stamp_ns: int, names: Sequence[str], position=(), velocity=(),
                       effort=(), frame_id: str = "") -> bytes:
    """Serialized ``sensor_msgs/JointState`` (CDR little endian)."""
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.strings(names)
    for values in (position, velocity, effort):
        w.doubles(values)
    return bytes(w.out)


@dataclass(frozen=True)
class JointStateData:
    """A decoded ``sensor_msgs/JointState``."""

    stamp_ns: int
    frame_id: str
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def decode_joint_state(data: bytes) -> JointStateData:
    """Decode the bytes of a serialized JointState; raises :class:`CdrError`."""
    _view, reader = _open(data)
    sec, nanosec = reader.unpack("iI", 4)
    frame_id = reader.string()
    names = tuple(reader.string() for _ in range(reader.count()))
    dtype = np.dtype(reader.order + "f8")
    position, velocity, effort = (np.array(reader.doubles(reader.count(), dtype), dtype=float)
                                  for _ in range(3))
    return JointStateData(sec * 1_000_000_000 + nanosec, frame_id, names, position, velocity,
                          effort)


class _NamedValuesTemplate:
    """The bytes :func:`encode_joint_state` writes for fixed names and ``position`` only."""

    __slots__ = ("layout", "values_at", "n")

    def __init__(self, names: tuple[str, ...]) -> None:
        self.n = len(names)
        w = _Writer()
        w.header(0, "")
        w.strings(names)
        w.count(self.n)
        if self.n:
            w._align(8)
        self.values_at = len(w.out)
        w.out += bytes(8 * self.n)
        w.count(0)
        w.count(0)
        self.layout = _Layout(bytes(w.out), [(4, 12), *w.pads,
                                             (self.values_at, self.values_at + 8 * self.n)])

    def read(self, data: bytes) -> tuple[int, np.ndarray] | None:
        if not self.layout.matches(data):
            return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        values = np.frombuffer(data, dtype="<f8", count=self.n, offset=self.values_at)
        return sec * 1_000_000_000 + nanosec, values.astype(float)


_named_values_template = functools.lru_cache(maxsize=32)(_NamedValuesTemplate)


def read_named_values(data: bytes, names: Sequence[str]) -> tuple[int, np.ndarray] | None:
    """``(stamp_ns, position)`` if ``data`` are exactly the bytes :func:`encode_joint_state`
    writes for these names with only ``position`` set (empty frame id), else None.

    Everything but the stamp and the doubles is compared with a reference encoding.
    """
    return _named_values_template(tuple(names)).read(data)


@dataclass(frozen=True)
class Status:
    """One ``diagnostic_msgs/DiagnosticStatus``: level (0 OK, 1 WARN, 2 ERROR, 3 STALE),
    name, message, hardware id and the key/value pairs (both strings)."""

    level: int
    name: str
    message: str = ""
    hardware_id: str = ""
    values: tuple[tuple[str, str], ...] = ()


def decode_diagnostic_array(data: bytes) -> tuple[int, str, list[Status]]:
    """``(stamp_ns, frame_id, statuses)`` of a serialized ``diagnostic_msgs/DiagnosticArray``;
    raises :class:`CdrError`."""
    _view, reader = _open(data)
    sec, nanosec = reader.unpack("iI", 4)
    frame_id = reader.string()
    statuses = []
    for _ in range(reader.count()):
        (level,) = reader.unpack("B", 1)
        name, message, hardware_id = reader.string(), reader.string(), reader.string()
        flat = reader.string_list(2 * reader.count())
        values = tuple(zip(flat[::2], flat[1::2], strict=True))
        statuses.append(Status(level, name, message, hardware_id, values))
    return sec * 1_000_000_000 + nanosec, frame_id, statuses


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
