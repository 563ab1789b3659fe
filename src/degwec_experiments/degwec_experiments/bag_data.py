"""A recorded bag as numpy arrays: one :class:`TopicData` per topic.

:func:`load_bag` streams the bag and turns each message into numbers as it arrives, each topic
into a :class:`TopicData` with per-type numeric fields (layouts in :mod:`degwec_ros.topic_names`):
the per-step types from their CDR bytes (:mod:`degwec_ros.cdr`, runs of one layout at once
through numpy views), anything else with the ``ros2msg`` schema stored in the bag
(mcap-ros2-support's decoder: no rclpy deserializer, no installed message package needed).
What a run's data mean (its series, summary and description) is
:mod:`degwec_experiments.report_data`'s, which also exports this module's API.

Public API: :class:`TopicData`, :func:`load_bag`, :data:`COUNTED_ONLY`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from degwec_bag import BagReader
from degwec_ros import cdr_any
from degwec_ros import topic_names as itf

__all__ = ["TopicData", "load_bag", "COUNTED_ONLY"]

#: Topics the report only counts (their messages are not decoded: :func:`load_bag`'s
#: ``times_only``): the MPC's predictions, the forecasts, the measurements and the clock.
COUNTED_ONLY = (itf.TOPIC_PREDICTION, itf.TOPIC_FORECAST, itf.TOPIC_MEASUREMENTS,
                itf.TOPIC_CLOCK)

_NS = 1e-9


@dataclass
class TopicData:
    """One topic of a bag as arrays.

    Attributes
    ----------
    topic, type
        Topic name and ``pkg/msg/Type``.
    log_time
        Receive time on the recording clock [s], shape (n,).
    stamp
        Header stamp [s] (NaN where the type has no header), shape (n,).
    names
        Joint names / diagnostic keys of the first message.
    fields
        Per-type arrays, rows = messages, NaN-padded: JointState ``position``, ``velocity``,
        ``effort`` (n, joints); JointTrajectory ``first_positions``, ``first_effort``,
        ``second_positions`` (n, joints), ``n_points``, ``second_time_from_start``,
        ``last_time_from_start`` [s] (n,); WrenchStamped ``force``, ``torque`` (n, 3);
        DiagnosticArray ``level`` (n,) and one (n,) array per numeric key of the first
        status; ``data`` for std_msgs scalars; ``clock`` [s] for rosgraph_msgs/Clock.
    text
        Non-numeric diagnostic values per key (lists of strings).
    """

    topic: str
    type: str
    log_time: np.ndarray
    stamp: np.ndarray
    names: list[str] = field(default_factory=list)
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    text: dict[str, list[str]] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Best time axis [s]: the header stamp where every message has one, else log time."""
        if self.stamp.size and np.all(np.isfinite(self.stamp)) and np.any(self.stamp != 0):
            return self.stamp
        return self.log_time

    def __len__(self) -> int:
        return int(self.log_time.size)


def _matrix(rows: list[Iterable[float]]) -> np.ndarray:
    rows = [np.asarray(r, dtype=float).ravel() for r in rows]
    width = max((r.size for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def _stamp(msg: Any) -> float:
    header = getattr(msg, "header", None)
    if header is None:
        return math.nan
    return header.stamp.sec + header.stamp.nanosec * _NS


def _seconds(duration: Any) -> float:
    return duration.sec + duration.nanosec * _NS


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        if str(text).strip().lower() in ("true", "false"):
            return 1.0 if str(text).strip().lower() == "true" else 0.0
        return math.nan


def _extract(msgs: list[Any], data: TopicData) -> None:
    """Fields of a topic of another type than those :data:`_ROWS` reads: ``data`` for a
    std_msgs scalar."""
    if msgs and hasattr(msgs[0], "data") and isinstance(msgs[0].data, (int, float, bool)):
        data.fields["data"] = np.array([float(m.data) for m in msgs])


def _seconds_of(sec: Any, nanosec: Any) -> Any:
    """Seconds of stored (sec, nanosec) pairs [s], computed as for a message object (the
    same float operations, so the same bits)."""
    return sec + nanosec * _NS


def _stack(blocks: list[np.ndarray]) -> np.ndarray:
    """The blocks one after the other along the first axis, NaN-padded to the largest size
    along the others (as :func:`_matrix` pads rows)."""
    if len(blocks) == 1:
        return np.asarray(blocks[0], dtype=float)
    shape = np.max([b.shape for b in blocks], axis=0)
    out = np.full((sum(b.shape[0] for b in blocks), *shape[1:]), np.nan)
    row = 0
    for block in blocks:
        out[(slice(row, row + block.shape[0]), *(slice(0, n) for n in block.shape[1:]))] = block
        row += block.shape[0]
    return out


class _Fixed:
    """A message layout of fixed length: the bytes that must equal the reference message's
    (all but the stamp, the doubles and the point times) for a message to have it."""

    __slots__ = ("size", "index", "ref", "spec")

    def __init__(self, raw: bytes, variable: list[tuple[int, int]], spec: Any) -> None:
        fixed = np.ones(len(raw), dtype=bool)
        for start, end in variable:
            fixed[start:end] = False
        self.size = len(raw)
        self.index = np.flatnonzero(fixed)
        self.ref = np.frombuffer(raw, dtype=np.uint8)[self.index]
        self.spec = spec

    def matches(self, batch: np.ndarray) -> bool:
        """Whether every message (row of bytes) of ``batch`` has this layout."""
        return bool(np.array_equal(batch[:, self.index],
                                   np.broadcast_to(self.ref, (batch.shape[0],
                                                              self.index.size))))


def _doubles(batch: np.ndarray, at: int, n: int) -> np.ndarray:
    """The ``n`` float64 at byte ``at`` of every row of ``batch`` [(rows, n)]."""
    return np.ascontiguousarray(batch[:, at:at + 8 * n]).view("<f8").astype(float)


def _time_of(batch: np.ndarray, at: int) -> np.ndarray:
    """The ``builtin_interfaces`` time at byte ``at`` of every row of ``batch`` [s]."""
    block = np.ascontiguousarray(batch[:, at:at + 8])
    return _seconds_of(block[:, :4].view("<i4")[:, 0].astype(np.int64),
                       block[:, 4:].view("<u4")[:, 0].astype(np.int64))


class _Rows:
    """The messages of one topic, turned into blocks of rows as they are read (no message
    objects kept): the base of the per-type readers in :data:`_ROWS`.

    A block is a dict of arrays with one row per message, ``stamp`` [s] among them.
    :meth:`fast` reads the block of one message from its CDR bytes (None: a layout it does
    not know), :meth:`from_message` from a message the generic decoder made.  A reader of
    fixed-length layouts also learns the layout of a message (:meth:`learn`) and reads many
    messages of it at once (:meth:`batch`: numpy views on their bytes).  :meth:`fill` turns
    the blocks into the fields of the topic's :class:`TopicData`.
    """

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.names: list[str] | None = None

    def fast(self, raw: bytes) -> dict[str, Any] | None:
        """The block of a message's CDR bytes; None for a layout this reader does not know."""
        return None

    def from_message(self, msg: Any) -> dict[str, Any]:
        """The block of a message object of the generic decoder."""
        raise NotImplementedError

    def learn(self, raw: bytes) -> _Fixed | None:
        """The fixed-length layout of these CDR bytes (None: not one :meth:`batch` reads)."""
        return None

    def batch(self, layout: _Fixed, batch: np.ndarray) -> dict[str, Any]:
        """The block of messages of ``layout``, one per row of bytes of ``batch``."""
        raise NotImplementedError

    def fill(self, blocks: list[dict[str, Any]], data: TopicData) -> None:
        """Set ``data``'s stamps, names, fields and text from the blocks of its messages."""
        data.stamp = np.concatenate([np.asarray(b["stamp"], dtype=float).reshape(-1)
                                     for b in blocks])
        data.names = list(self.names or [])
        for key in blocks[0]:
            if key != "stamp":
                data.fields[key] = _stack([np.atleast_1d(np.asarray(b[key], dtype=float))
                                           for b in blocks])


def _row(values: Any) -> np.ndarray:
    """One row of a block [(1, n)]."""
    return np.asarray(values, dtype=float).reshape(1, -1)


class _JointStateRows(_Rows):
    """``sensor_msgs/JointState``: names, ``position``, ``velocity``, ``effort``."""

    def __init__(self, topic: str) -> None:
        super().__init__(topic)
        self._reader = cdr_any.JointStateReader()

    def _names(self, names: list[str]) -> None:
        if self.names is None:
            self.names = list(names)

    def fast(self, raw: bytes) -> dict[str, Any] | None:
        view = self._reader(raw)
        if view is None:
            return None
        self._names(view.name)
        return {"stamp": _seconds_of(view.stamp_sec, view.stamp_nanosec),
                "position": _row(view.position), "velocity": _row(view.velocity),
                "effort": _row(view.effort)}

    def from_message(self, msg: Any) -> dict[str, Any]:
        self._names(msg.name)
        return {"stamp": _stamp(msg), "position": _row(msg.position),
                "velocity": _row(msg.velocity), "effort": _row(msg.effort)}

    def learn(self, raw: bytes) -> _Fixed | None:
        if self._reader(raw) is None:
            return None
        arrays = self._reader.arrays
        variable = [(4, 12)] + [(at, at + 8 * n) for at, n in arrays]
        return _Fixed(raw, variable, arrays)

    def batch(self, layout: _Fixed, batch: np.ndarray) -> dict[str, Any]:
        block = {"stamp": _time_of(batch, 4)}
        for key, (at, n) in zip(("position", "velocity", "effort"), layout.spec,
                                strict=True):
            block[key] = _doubles(batch, at, n)
        return block


class _TrajectoryRows(_Rows):
    """``trajectory_msgs/JointTrajectory``: the first point's positions and effort, the
    second point's positions and time, the number of points and the last point's time;
    every point of :data:`TOPIC_ESTIMATED_EXCITATION`."""

    def __init__(self, topic: str) -> None:
        super().__init__(topic)
        self._every_point = topic.endswith("/" + itf.TOPIC_ESTIMATED_EXCITATION)

    def _block(self, names: list[str], n: int, stamp: Any, first: Any, first_effort: Any,
               second: Any, second_time: Any, last_time: Any) -> dict[str, Any]:
        if self.names is None:
            self.names = list(names)
        return {"stamp": stamp, "first_positions": first, "first_effort": first_effort,
                "n_points": np.full(np.shape(stamp) or (1,), float(n)),
                # The second point: what a plan asks for at the next instant (the first
                # is the input already applied at its stamp).
                "second_positions": second, "second_time_from_start": second_time,
                "last_time_from_start": last_time}

    def fast(self, raw: bytes) -> dict[str, Any] | None:
        view = cdr_any.read_trajectory_points(raw)
        if view is None:
            return None
        n = view.n_points
        positions, effort = view.values["positions"], view.values["effort"]
        empty = np.zeros((1, 0))
        times = _seconds_of(view.sec.astype(np.int64), view.nanosec.astype(np.int64))
        block = self._block(view.joint_names, n,
                            _seconds_of(view.stamp_sec, view.stamp_nanosec),
                            _row(positions[0]) if n else empty,
                            _row(effort[0]) if n else empty,
                            _row(positions[1]) if n > 1 else empty,
                            times[1] if n > 1 else math.nan, times[-1] if n else math.nan)
        if self._every_point:
            joints = len(self.names)
            block["points_time_from_start"] = times.reshape(1, -1)
            block["points_positions"] = np.asarray(positions[:, :joints],
                                                   dtype=float)[None]
        return block

    def from_message(self, msg: Any) -> dict[str, Any]:
        points = msg.points
        n = len(points)
        block = self._block(msg.joint_names, n, _stamp(msg),
                            _row(points[0].positions if n else []),
                            _row(points[0].effort if n else []),
                            _row(points[1].positions if n > 1 else []),
                            _seconds(points[1].time_from_start) if n > 1 else math.nan,
                            _seconds(points[-1].time_from_start) if n else math.nan)
        if self._every_point:
            joints = len(self.names)
            values = np.full((1, n, joints), np.nan)
            for j, p in enumerate(points):
                p = np.asarray(p.positions, dtype=float)[:joints]
                values[0, j, :p.size] = p
            block["points_time_from_start"] = np.array(
                [[_seconds(p.time_from_start) for p in points]])
            block["points_positions"] = values
        return block

    def learn(self, raw: bytes) -> _Fixed | None:
        view = cdr_any.read_trajectory_points(raw)
        if view is None or view.n_points < 2:
            return None
        base = np.frombuffer(raw, dtype=np.uint8)
        n = view.n_points

        def offset(array: np.ndarray) -> int:
            return array.__array_interface__["data"][0] - base.__array_interface__["data"][0]

        stride = view.sec.strides[0]
        time_at = offset(view.sec)
        variable = [(4, 12)] + [(time_at + j * stride, time_at + j * stride + 8)
                                for j in range(n)]
        fields = {}
        for name, values in view.values.items():
            if values.shape[1]:
                at = offset(values)
                fields[name] = (at, values.shape[1])
                variable += [(at + j * stride, at + j * stride + 8 * values.shape[1])
                             for j in range(n)]
        return _Fixed(raw, variable, (view.joint_names, n, stride, time_at, fields))

    def batch(self, layout: _Fixed, batch: np.ndarray) -> dict[str, Any]:
        names, n, stride, time_at, fields = layout.spec
        rows = batch.shape[0]
        empty = np.zeros((rows, 0))

        def point(name: str, j: int) -> np.ndarray:
            if name not in fields:
                return empty
            at, width = fields[name]
            return _doubles(batch, at + j * stride, width)

        block = self._block(names, n, _time_of(batch, 4), point("positions", 0),
                            point("effort", 0), point("positions", 1),
                            _time_of(batch, time_at + stride),
                            _time_of(batch, time_at + (n - 1) * stride))
        if self._every_point:
            joints = len(self.names)
            block["points_time_from_start"] = np.stack(
                [_time_of(batch, time_at + j * stride) for j in range(n)], axis=1)
            block["points_positions"] = np.stack(
                [point("positions", j)[:, :joints] for j in range(n)], axis=1)
        return block

    def fill(self, blocks: list[dict[str, Any]], data: TopicData) -> None:
        super().fill(blocks, data)
        if self._every_point:
            # every point: the excitation estimate at each sensor sample of the period
            width = max(b["points_time_from_start"].shape[1] for b in blocks)
            positions = data.fields["points_positions"]
            if positions.shape[1:] != (width, len(data.names)):
                padded = np.full((positions.shape[0], width, len(data.names)), np.nan)
                padded[:, :positions.shape[1], :positions.shape[2]] = \
                    positions[:, :width, :len(data.names)]
                data.fields["points_positions"] = padded


class _WrenchRows(_Rows):
    """``geometry_msgs/WrenchStamped``: ``force`` and ``torque``."""

    def fast(self, raw: bytes) -> dict[str, Any] | None:
        read = cdr_any.read_wrench_stamped(raw)
        if read is None:
            return None
        return {"stamp": _seconds_of(read[0], read[1]), "force": _row(read[2][:3]),
                "torque": _row(read[2][3:])}

    def from_message(self, msg: Any) -> dict[str, Any]:
        f, t = msg.wrench.force, msg.wrench.torque
        return {"stamp": _stamp(msg), "force": _row((f.x, f.y, f.z)),
                "torque": _row((t.x, t.y, t.z))}

    def learn(self, raw: bytes) -> _Fixed | None:
        if cdr_any.read_wrench_stamped(raw) is None:
            return None
        (n,) = struct.unpack_from("<I", raw, 12)
        at = 16 + n
        at += -(at - 4) % 8
        return _Fixed(raw, [(4, 12), (at, at + 48)], at)

    def batch(self, layout: _Fixed, batch: np.ndarray) -> dict[str, Any]:
        values = _doubles(batch, layout.spec, 6)
        return {"stamp": _time_of(batch, 4), "force": values[:, :3], "torque": values[:, 3:]}


class _DiagnosticRows(_Rows):
    """``diagnostic_msgs/DiagnosticArray``: the first status's ``level`` and one array per
    numeric key of it (the text of the others).  A block is one message:
    ``(stamp, level, key/value pairs)``."""

    def fast(self, raw: bytes) -> tuple | None:
        view = cdr_any.read_diagnostic_array(raw)
        if view is None:
            return None
        first = view.status[0] if view.status else None
        return (_seconds_of(view.stamp_sec, view.stamp_nanosec),
                float(first.level) if first is not None else math.nan,
                first.values if first is not None else ())

    def from_message(self, msg: Any) -> tuple:
        if not msg.status:
            return _stamp(msg), math.nan, ()
        level = msg.status[0].level
        level = float(int.from_bytes(level, "little")) if isinstance(level, bytes) \
            else float(level)
        return _stamp(msg), level, tuple((kv.key, kv.value) for kv in msg.status[0].values)

    def fill(self, blocks: list[tuple], data: TopicData) -> None:
        data.stamp = np.array([r[0] for r in blocks], dtype=float)
        columns: dict[str, list[Any]] = {}
        for i, (_, _, values) in enumerate(blocks):
            for key, value in values:
                column = columns.get(key)
                if column is None:
                    column = columns[key] = [None] * len(blocks)
                if column[i] is None:  # a repeated key: its first value
                    column[i] = value
        data.names = list(columns)
        data.fields["level"] = np.array([r[1] for r in blocks], dtype=float)
        numbers: dict[Any, float] = {None: math.nan}  # each distinct value converted once
        for key, values in columns.items():
            for v in set(values).difference(numbers):
                numbers[v] = _number(v)
            numeric = np.array([numbers[v] for v in values], dtype=float)
            if np.any(np.isfinite(numeric)):
                data.fields[key] = numeric
            else:
                data.text[key] = ["" if v is None else str(v) for v in values]


class _ClockRows(_Rows):
    """``rosgraph_msgs/Clock``: ``clock`` (no header: the stamp is NaN)."""

    def fast(self, raw: bytes) -> dict[str, Any] | None:
        if len(raw) < 12 or raw[:2] != b"\x00\x01":
            return None
        sec, nanosec = struct.unpack_from("<iI", raw, 4)
        return {"stamp": math.nan, "clock": np.array([_seconds_of(sec, nanosec)])}

    def from_message(self, msg: Any) -> dict[str, Any]:
        return {"stamp": _stamp(msg), "clock": np.array([_seconds(msg.clock)])}


#: Per-type readers of rows (a type not here keeps its decoded messages, :func:`_extract`).
_ROWS: dict[str, type[_Rows]] = {
    "sensor_msgs/msg/JointState": _JointStateRows,
    "trajectory_msgs/msg/JointTrajectory": _TrajectoryRows,
    "geometry_msgs/msg/WrenchStamped": _WrenchRows,
    "diagnostic_msgs/msg/DiagnosticArray": _DiagnosticRows,
    "rosgraph_msgs/msg/Clock": _ClockRows,
}
#: Types whose messages start with a ``std_msgs/Header`` (the stamp of a topic read for its
#: times only).
_HEADER_TYPES = frozenset(_ROWS) - {"rosgraph_msgs/msg/Clock"}
#: Messages of one layout read at once (a few MB at most) [messages].
_BATCH = 256


class _Decoders:
    """CDR decoders of a bag's schema records (mcap-ros2-support), one per schema text."""

    def __init__(self) -> None:
        self._by_text: dict[tuple[str, bytes], Any] = {}
        self._by_record: dict[int, tuple[Any, Any]] = {}  # id(record) -> (record, decoder)

    def get(self, schema: Any) -> Any:
        """Decoder of ``schema``; ``None`` if there is none or it cannot be parsed."""
        if schema is None:
            return None
        known = self._by_record.get(id(schema))
        if known is not None and known[0] is schema:
            return known[1]
        key = (schema.name, bytes(schema.data))
        if key not in self._by_text:
            from mcap_ros2.decoder import DecoderFactory

            try:
                # a factory per schema: its cache is keyed by schema id, which is per file
                self._by_text[key] = DecoderFactory().decoder_for("cdr", schema)
            except Exception:  # noqa: BLE001 - an unparsable schema: times only
                self._by_text[key] = None
        self._by_record[id(schema)] = (schema, self._by_text[key])
        return self._by_text[key]


class _TopicReader:
    """What :func:`load_bag` keeps of one topic while it reads the bag: log times, and
    blocks of rows (:data:`_ROWS`), decoded messages (other types) or header stamps (a
    topic read for its times only)."""

    def __init__(self, name: str, type_name: str, times_only: bool,
                 decoders: _Decoders) -> None:
        self.name, self.type = name, type_name
        self.times_only = times_only
        self.decoders = decoders
        self.log_times: list[int] = []
        self.stamps: list[float] = []
        self.dropped = 0
        self.decoded: list[Any] = []  # blocks, or message objects of a type without rows
        self.rows = None if times_only or type_name not in _ROWS else \
            _ROWS[type_name](name)
        self.layout: _Fixed | None = None
        self.pending: list[bytes] = []  # bytes of the layout, not read yet
        self.pending_times: list[int] = []
        self.decode: Any = None  # the generic decoder of the pending messages

    def add(self, log_time_ns: int, raw: bytes, schema: Any) -> None:
        """One message: its log time [ns], CDR bytes and schema record."""
        if self.times_only:
            self.log_times.append(log_time_ns)
            self.stamps.append(_header_stamp(raw) if self.type in _HEADER_TYPES
                               else math.nan)
            return
        decode = self.decoders.get(schema)
        if decode is None:
            self._flush()
            self.log_times.append(log_time_ns)
            return
        rows = self.rows if self.rows is not None and schema.name == self.type else None
        if rows is not None and self.layout is not None and len(raw) == self.layout.size:
            self.decode = decode
            self.pending.append(raw)
            self.pending_times.append(log_time_ns)
            if len(self.pending) >= _BATCH:
                self._flush()
            return
        self._flush()
        self._single(log_time_ns, raw, decode, rows)
        if rows is not None:
            self.layout = rows.learn(raw)

    def _single(self, log_time_ns: int, raw: bytes, decode: Any, rows: _Rows | None) -> None:
        item = rows.fast(raw) if rows is not None else None
        if item is None:
            try:
                msg = decode(raw)
                item = msg if self.rows is None else self.rows.from_message(msg)
            except Exception:  # noqa: BLE001 - a malformed message is dropped, not fatal
                self.dropped += 1
                return
        self.decoded.append(item)
        self.log_times.append(log_time_ns)

    def _flush(self) -> None:
        """Read the pending messages: at once if all have the layout, else one by one."""
        if not self.pending:
            return
        pending, times = self.pending, self.pending_times
        self.pending, self.pending_times = [], []
        batch = np.frombuffer(b"".join(pending), dtype=np.uint8).reshape(len(pending), -1)
        if self.layout.matches(batch):
            self.decoded.append(self.rows.batch(self.layout, batch))
            self.log_times.extend(times)
            return
        for log_time_ns, raw in zip(times, pending, strict=True):
            self._single(log_time_ns, raw, self.decode, self.rows)

    def result(self) -> TopicData:
        """The topic as a :class:`TopicData` (in log-time order)."""
        self._flush()
        log_time = np.asarray(self.log_times, dtype=np.int64)
        data = TopicData(topic=self.name, type=self.type, log_time=log_time * _NS,
                         stamp=np.full(log_time.size, np.nan))
        if self.times_only:
            data.stamp = np.asarray(self.stamps, dtype=float)
        elif self.decoded:
            if self.rows is None:
                data.stamp = np.array([_stamp(m) for m in self.decoded])
                _extract(self.decoded, data)
            else:
                self.rows.fill(self.decoded, data)
        if log_time.size > 1 and np.any(np.diff(log_time) < 0):  # several files, or chunks
            _reorder(data, np.argsort(log_time, kind="stable"))  # out of time order
        if self.dropped:
            data.text["_dropped"] = [""] * self.dropped
        return data


def _reorder(data: TopicData, order: np.ndarray) -> None:
    """Put the messages of ``data`` into ``order`` (the arrays that have one row each)."""
    n = data.log_time.size
    data.log_time = data.log_time[order]
    if data.stamp.size == n:
        data.stamp = data.stamp[order]
        for key, values in data.fields.items():
            if len(values) == n:
                data.fields[key] = values[order]
        for key, texts in data.text.items():
            if len(texts) == n:
                data.text[key] = [texts[i] for i in order]


def _header_stamp(raw: bytes) -> float:
    """``header.stamp`` [s] of CDR bytes that start with a header (NaN if they do not)."""
    if len(raw) < 12 or raw[0] != 0 or raw[1] not in (0, 1):
        return math.nan
    sec, nanosec = struct.unpack_from("<iI" if raw[1] else ">iI", raw, 4)
    return _seconds_of(sec, nanosec)


def load_bag(path: str | Path, topics: Iterable[str] | None = None,
             times_only: Iterable[str] = ()) -> dict[str, TopicData]:
    """Load a bag into one :class:`TopicData` per topic (only ``topics`` if given).

    The bag is read as a stream (:meth:`degwec_bag.BagReader.raw_messages`) and each message
    turned into a row of numbers at once: the types of :class:`TopicData` from their CDR
    bytes (:mod:`degwec_ros.cdr`; a layout those readers do not know, e.g. big endian, goes
    through the generic decoder of the bag's schema), other types through that decoder.
    Messages that fail to decode are skipped (counted in ``TopicData.text['_dropped']``
    length); a topic whose schema is missing or cannot be parsed gets times only.  The
    topics in ``times_only`` are not decoded at all: log times, and header stamps where the
    type has a header (:data:`COUNTED_ONLY` are those the report only counts).

    Raises
    ------
    BagError
        If the bag cannot be opened (malformed, truncated: see ``degwec bag repair``).
    """
    skip = set(times_only)
    with BagReader(path) as reader:
        wanted = None if topics is None else set(topics)
        decoders = _Decoders()
        readers = {t.name: _TopicReader(t.name, t.type, t.name in skip, decoders)
                   for t in reader.topics if wanted is None or t.name in wanted}
        for topic, log_time, raw, schema in reader.raw_messages(topics=list(readers)):
            readers[topic].add(log_time, raw, schema)
    return {name: item.result() for name, item in readers.items()}
