"""A recorded run as numpy arrays: the bag's topics, the summary and the run description.

:func:`load_bag` streams the bag and turns each message into numbers as it arrives, each topic
into a :class:`TopicData` with per-type numeric fields (layouts in :mod:`degwec_ros.topics`):
the per-step types from their CDR bytes (:mod:`degwec_ros.cdr`, runs of one layout at once
through numpy views), anything else with the ``ros2msg`` schema stored in the bag
(mcap-ros2-support's decoder: no rclpy deserializer, no installed message package needed).
:func:`topic_series` picks the time series a report shows, :func:`summarize` condenses a run
into a JSON-able dict and :func:`describe_run` says what run it was (sea, weights, J_d and
t_bd, duration; from the bag's status topics, else from the ``summary.json`` of
``degwec run --out`` next to the bag).  Both the report (:mod:`degwec_experiments.report`)
and its figures (:mod:`degwec_experiments.report_figures`) build on this module.

A run with the estimator node adds its two topics (:data:`TOPIC_ESTIMATE`,
:data:`TOPIC_ESTIMATED_EXCITATION`): the series then hold the estimates next to the truth, and
the summary an ``estimation`` block (their errors against ``plant/state`` and
``wave/excitation``).  Bags without them read as before.

Public API: :class:`TopicData`, :func:`load_bag`, :func:`topic_series`, :func:`changes`,
:func:`summarize`, :func:`estimation_errors`, :func:`matched_error`, :func:`describe_run`,
:data:`DAMAGE_THRESHOLD_KV2`, :data:`TOPIC_ESTIMATE`, :data:`TOPIC_ESTIMATED_EXCITATION`,
:data:`ESTIMATE_NAMES`, :data:`COUNTED_ONLY`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from degwec_bag import BagReader
from degwec_estimator.scoring import SCORE_AFTER_S
from degwec_ros import cdr
from degwec_ros import topics as itf

__all__ = ["TopicData", "load_bag", "topic_series", "changes", "summarize",
           "estimation_errors", "matched_error", "describe_run", "DAMAGE_THRESHOLD_KV2",
           "TOPIC_ESTIMATE", "TOPIC_ESTIMATED_EXCITATION", "ESTIMATE_NAMES", "COUNTED_ONLY"]

#: The estimator node's estimate at every MPC instant and the estimated excitation of each
#: period, with the joint names of the estimate: the node graph's (:mod:`degwec_ros.topics`).
TOPIC_ESTIMATE = itf.TOPIC_ESTIMATE
TOPIC_ESTIMATED_EXCITATION = itf.TOPIC_ESTIMATED_EXCITATION
ESTIMATE_NAMES = itf.ESTIMATE_JOINT_NAMES

#: Topics the report only counts (their messages are not decoded: :func:`load_bag`'s
#: ``times_only``): the MPC's predictions, the forecasts, the measurements and the clock.
COUNTED_ONLY = (itf.TOPIC_PREDICTION, itf.TOPIC_FORECAST, itf.TOPIC_MEASUREMENTS,
                itf.TOPIC_CLOCK)

#: Input above which the DEG accumulates damage [kV^2] (22 kV squared).
DAMAGE_THRESHOLD_KV2 = 484.0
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
        self._reader = cdr.JointStateReader()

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
        self._every_point = topic.endswith("/" + TOPIC_ESTIMATED_EXCITATION)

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
        view = cdr.read_trajectory_points(raw)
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
        view = cdr.read_trajectory_points(raw)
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
        read = cdr.read_wrench_stamped(raw)
        if read is None:
            return None
        return {"stamp": _seconds_of(read[0], read[1]), "force": _row(read[2][:3]),
                "torque": _row(read[2][3:])}

    def from_message(self, msg: Any) -> dict[str, Any]:
        f, t = msg.wrench.force, msg.wrench.torque
        return {"stamp": _stamp(msg), "force": _row((f.x, f.y, f.z)),
                "torque": _row((t.x, t.y, t.z))}

    def learn(self, raw: bytes) -> _Fixed | None:
        if cdr.read_wrench_stamped(raw) is None:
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
        view = cdr.read_diagnostic_array(raw)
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


# -- run quantities --------------------------------------------------------------------
def topic_series(data: dict[str, TopicData], namespace: str) -> dict[str, tuple[np.ndarray,
                                                                          np.ndarray]]:
    """Named (time [s], value) series of the run, for whatever topics are present."""
    def get(name: str) -> TopicData | None:
        item = data.get(itf.topic(namespace, name))
        return item if item is not None and len(item) else None

    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    state = get(itf.TOPIC_STATE) or get(itf.TOPIC_JOINT_STATES)
    if state is not None and state.fields.get("position") is not None \
            and state.fields["position"].shape[1] >= 1:
        out["theta_rad"] = (state.t, state.fields["position"][:, 0])
    plant_state = get(itf.TOPIC_STATE)
    if plant_state is not None and plant_state.fields["position"].shape[1] >= 2:
        out["delta_rad_s"] = (plant_state.t, plant_state.fields["position"][:, 1])
    out.update(_estimate_series(get(TOPIC_ESTIMATE), get(TOPIC_ESTIMATED_EXCITATION)))
    plan = get(itf.TOPIC_PLAN)
    if plan is not None and plan.fields["first_positions"].shape[1] >= 1:
        out["u_plan_kV2"] = (plan.t, plan.fields["first_positions"][:, 0])
        # What each plan asks for at the next instant, at that instant: in a healthy
        # lockstep run it is what the plant applies there.
        second = plan.fields["second_positions"]
        if second.shape[1] >= 1 and np.any(np.isfinite(second[:, 0])):
            out["u_planned_kV2"] = (plan.t + plan.fields["second_time_from_start"],
                                    second[:, 0])
    costs = get(itf.TOPIC_COSTS)
    if costs is not None:
        pos = costs.fields["position"]
        for col, key in enumerate(("J1_MJ", "J1_with_storage_MJ", "J2", "u_applied_kV2")):
            if pos.shape[1] > col:
                out[key] = (costs.t, pos[:, col])
    excitation = get(itf.TOPIC_EXCITATION)
    if excitation is not None:
        torque = excitation.fields["torque"]
        spread = np.nanstd(torque, axis=0) if torque.size else np.zeros(3)
        axis = int(np.nanargmax(spread)) if np.any(np.isfinite(spread)) else 0
        out["excitation_Nm"] = (excitation.t, torque[:, axis])
    index = get(itf.TOPIC_WEIGHT_INDEX)
    if index is not None and "data" in index.fields:
        out["weight_index"] = (index.t, index.fields["data"])
    weights = get(itf.TOPIC_WEIGHTS)
    if weights is not None and weights.fields["position"].shape[1] >= 2:
        out["w2"] = (weights.t, weights.fields["position"][:, 1])
    wave = get(itf.TOPIC_WAVE_STATUS)
    if wave is not None:  # the generated sea's state at each status (NaN: a record)
        for key in ("Hs_m", "Tp_s"):
            if key in wave.fields and np.any(np.isfinite(wave.fields[key])):
                out[key] = (wave.t, wave.fields[key])
    status = get(itf.TOPIC_MPC_STATUS)
    if status is not None:
        for key in ("solve_ms", "iterations"):
            if key in status.fields:
                out[key] = (status.t, status.fields[key])
    return out


def _estimate_series(state: TopicData | None, excitation: TopicData | None
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The estimator's series: ``theta_hat_rad``, ``delta_hat_rad_s`` and their ``*_std``,
    ``estimate_valid`` (at the MPC instants, from :data:`TOPIC_ESTIMATE`), ``d_hat_Nm`` and
    ``d_hat_std_Nm`` (at every sensor sample from :data:`TOPIC_ESTIMATED_EXCITATION`, else at
    the MPC instants from the state)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if state is not None and state.fields.get("position") is not None:
        column = {name: i for i, name in enumerate(state.names)}
        position, effort = state.fields["position"], state.fields.get("effort")
        for name, key in (("theta", "theta_hat_rad"), ("delta", "delta_hat_rad_s"),
                          ("d", "d_hat_Nm"), ("valid", "estimate_valid")):
            i = column.get(name)
            if i is None or i >= position.shape[1]:
                continue
            out[key] = (state.t, position[:, i])
            if name != "valid" and effort is not None and i < effort.shape[1] \
                    and np.any(np.isfinite(effort[:, i])):
                out[key.replace("_hat_", "_hat_std_")] = (state.t, effort[:, i])
    if excitation is not None and "points_positions" in excitation.fields:
        times = excitation.t[:, None] + excitation.fields["points_time_from_start"]
        values = excitation.fields["points_positions"]
        t = times.ravel()
        keep = np.isfinite(t)
        order = np.argsort(t[keep], kind="stable")
        t = t[keep][order]
        for j, key in enumerate(("d_hat_Nm", "d_hat_std_Nm")[:values.shape[2]]):
            v = values[:, :, j].ravel()[keep][order]
            # a repeated instant (a period republished): its last estimate
            last = np.append(np.diff(t) > 1e-9, True)
            out[key] = (t[last], v[last])
    return out


def matched_error(truth: tuple[np.ndarray, np.ndarray], estimate: tuple[np.ndarray,
                  np.ndarray], t_from: float = -math.inf
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(times, estimate - truth, truth) at the true series' times from ``t_from`` on that
    the estimate covers (the estimate interpolated linearly between its samples: exact where
    it has a sample at the true time); None where there is no such time."""
    t_true, v_true = truth
    t_est, v_est = estimate
    finite = np.isfinite(t_est) & np.isfinite(v_est)
    t_est, v_est = t_est[finite], v_est[finite]
    if t_est.size < 2:
        return None
    keep = ((t_true >= t_from - 1e-9) & (t_true >= t_est[0] - 1e-9)
            & (t_true <= t_est[-1] + 1e-9) & np.isfinite(v_true))
    if not np.any(keep):
        return None
    return (t_true[keep], np.interp(t_true[keep], t_est, v_est) - v_true[keep],
            v_true[keep])


def estimation_errors(series: dict[str, tuple[np.ndarray, np.ndarray]],
                      score_after_s: float = SCORE_AFTER_S) -> dict[str, Any] | None:
    """The errors of a recorded run's estimates (None without an estimator): the
    ``excitation_nrmse`` (rms(d_hat - d) / rms(d) at the times of ``wave/excitation``),
    ``theta_rmse_rad`` and ``delta_rmse_rad_s`` (at the times of ``plant/state``), from
    ``score_after_s`` after the first estimate on, as the run's own summary scores them,
    and the number of MPC instants at which the estimate was not valid."""
    if not any(k in series for k in ("d_hat_Nm", "theta_hat_rad", "delta_hat_rad_s")):
        return None
    starts = [float(series[k][0][0]) for k in ("d_hat_Nm", "theta_hat_rad")
              if k in series and series[k][0].size]
    t_from = min(starts, default=0.0) + score_after_s
    out: dict[str, Any] = {"scored_from_s": t_from}

    def rms(values: np.ndarray) -> float:
        return float(np.sqrt(np.mean(values * values)))

    for true_key, est_key, name, normalise in (
            ("excitation_Nm", "d_hat_Nm", "excitation_nrmse", True),
            ("theta_rad", "theta_hat_rad", "theta_rmse_rad", False),
            ("delta_rad_s", "delta_hat_rad_s", "delta_rmse_rad_s", False)):
        matched = (matched_error(series[true_key], series[est_key], t_from)
                   if true_key in series and est_key in series else None)
        if matched is None:
            out[name] = None
            continue
        _, err, truth = matched
        scale = rms(truth) if normalise else 1.0
        out[name] = rms(err) / scale if scale > 0 else None
    if "estimate_valid" in series:
        valid = series["estimate_valid"][1]
        out["invalid_steps"] = int(np.count_nonzero(np.isfinite(valid) & (valid < 0.5)))
    return out


def _stats(values: np.ndarray) -> dict[str, float]:
    values = values[np.isfinite(values)]
    if not values.size:
        return {}
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "max": float(np.max(values)),
            "min": float(np.min(values))}


def summarize(data: dict[str, TopicData], namespace: str = itf.DEFAULT_NAMESPACE,
              bag: str | Path | None = None) -> dict[str, Any]:
    """JSON-able summary: topic counts and rates, final costs, input, flap, MPC, weights."""
    series = topic_series(data, namespace)
    times = [d.log_time for d in data.values() if len(d)]
    start = min((float(t[0]) for t in times), default=0.0)
    end = max((float(t[-1]) for t in times), default=0.0)
    summary: dict[str, Any] = {
        "bag": str(bag) if bag is not None else None,
        "duration_s": end - start,
        "message_count": int(sum(len(d) for d in data.values())),
        "topics": {name: {"type": d.type, "count": len(d),
                          "rate_hz": (len(d) - 1) / (d.log_time[-1] - d.log_time[0])
                          if len(d) > 1 and d.log_time[-1] > d.log_time[0] else None}
                   for name, d in sorted(data.items())},
    }
    final = {k: float(series[k][1][-1]) for k in ("J1_MJ", "J1_with_storage_MJ", "J2")
             if k in series and series[k][1].size}
    if final:
        summary["final_costs"] = final
    u_key = "u_applied_kV2" if "u_applied_kV2" in series else (
        "u_plan_kV2" if "u_plan_kV2" in series else None)
    if u_key is not None:
        u = series[u_key][1]
        finite = u[np.isfinite(u)]
        summary["input"] = {
            "source": u_key, **_stats(u),
            "fraction_above_damage_threshold": float(np.mean(finite > DAMAGE_THRESHOLD_KV2))
            if finite.size else None}
    if "theta_rad" in series:
        summary["flap"] = {"theta_max_abs_rad": float(np.nanmax(np.abs(series["theta_rad"][1])))}
    if "solve_ms" in series or "iterations" in series:
        mpc: dict[str, Any] = {}
        if "solve_ms" in series:
            mpc["solve_ms"] = _stats(series["solve_ms"][1])
        if "iterations" in series:
            mpc["iterations"] = _stats(series["iterations"][1])
        status = data.get(itf.topic(namespace, itf.TOPIC_MPC_STATUS))
        if status is not None and "status" in status.text:
            counts: dict[str, int] = {}
            for value in status.text["status"]:
                if value:  # a status without a solve (start-up, final) has none
                    counts[value] = counts.get(value, 0) + 1
            mpc["status_counts"] = counts
        summary["mpc"] = mpc
    estimation = estimation_errors(series)
    if estimation is not None:
        summary["estimation"] = estimation
    if "weight_index" in series:
        idx = series["weight_index"][1]
        summary["weight_index"] = {"initial": int(idx[0]), "final": int(idx[-1]),
                                   "changes": int(np.count_nonzero(np.diff(idx)))}
    return summary


# -- what the run was ------------------------------------------------------------------
def _run_summary(bag: Path | None) -> dict[str, Any] | None:
    """The ``summary.json`` that ``degwec run --out DIR`` writes next to ``DIR/bag``, if it
    belongs to ``bag`` (its ``bag`` entry names the same directory); else None."""
    if bag is None:
        return None
    path = bag.parent / "summary.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get("scenario"), dict):
        return None
    if Path(str(stored.get("bag") or "")).name != bag.name:
        return None
    return stored


def _last(item: TopicData | None, key: str) -> float | None:
    """Last finite value of a numeric status key, or None."""
    if item is None or key not in item.fields:
        return None
    values = item.fields[key][np.isfinite(item.fields[key])]
    return float(values[-1]) if values.size else None


def changes(values: np.ndarray) -> bool:
    """Whether the finite values of a series take more than one value (a weight, a sea state
    that moved during the run)."""
    values = values[np.isfinite(values)]
    return bool(values.size > 1 and np.any(values != values[0]))


def describe_run(data: dict[str, TopicData], namespace: str = itf.DEFAULT_NAMESPACE,
                 bag: str | Path | None = None) -> dict[str, Any]:
    """What run a recording holds: sea, forecast, weights, duration, step and horizon.

    Read from the bag's own topics (``wave/status`` names the sea and the forecast model,
    ``weight_ctrl/status`` the supervisor's mode, J_d and t_bd, ``mpc/status`` the weights,
    ``plant/costs`` the
    time axis, ``mpc/plan`` the horizon); what they lack is taken from the ``summary.json``
    that ``degwec run --out DIR`` writes next to ``DIR/bag``.  Keys that neither tells are
    left out.  ``weights`` is ``fixed`` (with ``w2``), ``index`` (a fixed weight index, with
    ``index`` and ``w2``), ``adaptive`` (with ``initial_index``, ``damage_target``,
    ``target_time_s``) or ``varying`` (the weights change, controller unknown).
    """
    def get(name: str) -> TopicData | None:
        item = data.get(itf.topic(namespace, name))
        return item if item is not None and len(item) else None

    info: dict[str, Any] = {}
    sources: list[str] = []
    wave = get(itf.TOPIC_WAVE_STATUS)
    seas = [v for v in (wave.text.get("sea", []) if wave is not None else []) if v]
    if seas:
        info["sea"] = seas[-1]
    models = [v for v in (wave.text.get("forecast", []) if wave is not None else []) if v]
    if models:
        info["forecast"] = models[-1]
    series = topic_series(data, namespace)
    clock = series.get("J2") or series.get("theta_rad")
    if clock is not None and clock[0].size > 1:
        t = clock[0]
        steps = np.diff(t)
        steps = steps[steps > 0]
        if steps.size:
            info["step_s"] = float(np.round(np.median(steps), 9))
        info["t_start_s"] = float(t[0])
        info["duration_s"] = float(t[-1] - t[0])
    plan = get(itf.TOPIC_PLAN)
    if plan is not None:
        horizon = plan.fields["last_time_from_start"]
        horizon = horizon[np.isfinite(horizon)]
        if horizon.size:
            info["horizon_s"] = float(np.median(horizon))
    ctrl = get(itf.TOPIC_WEIGHT_STATUS)
    mpc = get(itf.TOPIC_MPC_STATUS)
    w2 = series.get("w2")
    w2_values = w2[1] if w2 is not None else (
        mpc.fields["w2"] if mpc is not None and "w2" in mpc.fields else np.zeros(0))
    w2_values = w2_values[np.isfinite(w2_values)]
    index = series.get("weight_index")
    if ctrl is not None and _last(ctrl, "adaptive") is not None:
        first_index = (float(index[1][0]) if index is not None
                       else ctrl.fields.get("index", np.full(1, np.nan))[0])
        if _last(ctrl, "adaptive") == 1.0:
            info["weights"] = "adaptive"
            if np.isfinite(first_index):
                info["initial_index"] = int(first_index)
            for key in ("damage_target", "target_time_s"):
                value = _last(ctrl, key)
                if value is not None:
                    info[key] = value
            rules = [v for v in ctrl.text.get("supervisor", []) if v]
            if rules:
                info["supervisor"] = rules[-1]
        elif np.isfinite(first_index) and first_index >= 1:
            info["weights"], info["index"] = "index", int(first_index)
        else:
            info["weights"] = "fixed"
    elif w2_values.size:
        info["weights"] = "varying" if changes(w2_values) else "fixed"
    if info.get("weights") in ("fixed", "index") and w2_values.size:
        info["w2"] = float(w2_values[-1])
    if info:
        sources.append("bag")
    stored = _run_summary(Path(bag) if bag is not None else None)
    if stored is not None:
        scenario = stored["scenario"]
        wave_spec = scenario.get("wave") or {}
        known = {"sea": _sea_label(wave_spec),
                 "sea_schedule": wave_spec.get("sea_schedule") or None,
                 "duration_s": scenario.get("duration_s"),
                 "step_s": scenario.get("step_s"), "horizon_s": scenario.get("horizon_s"),
                 "plant": scenario.get("plant"),
                 "wave_scale": wave_spec.get("scale"),
                 "forecast": wave_spec.get("forecast"),
                 "forecast_error": wave_spec.get("forecast_error")}
        if scenario.get("adaptive"):
            known.update(weights="adaptive", initial_index=scenario.get("index"),
                         damage_target=scenario.get("damage_target"),
                         target_time_s=scenario.get("target_time_s"),
                         eval_every_s=scenario.get("eval_every_s"))
        elif scenario.get("index"):
            known.update(weights="index", index=scenario.get("index"))
        else:
            known.update(weights="fixed", w2=scenario.get("w2"))
        added = {k: v for k, v in known.items() if v is not None and k not in info}
        if added:
            info.update(added)
            sources.append("summary.json")
    if info:
        info["sources"] = sources
    return info


def _sea_label(wave: dict[str, Any]) -> str | None:
    """``WaveSpec.label`` of a stored wave specification."""
    if wave.get("record"):
        return f"{wave['record']}:{wave.get('column', '')}"
    if "seed" in wave:
        schedule = wave.get("sea_schedule") or ""
        return f"bretschneider seed {wave['seed']}" + (
            f", schedule {Path(schedule).name}" if schedule else "")
    return None
