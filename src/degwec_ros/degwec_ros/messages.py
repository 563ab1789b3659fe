"""Conversions between the project's arrays and standard ROS 2 messages (ROS glue).

Every node converts through these functions, so the layouts documented in
:mod:`degwec_ros.topics` are written and checked in one place.  Parsers raise
:class:`MessageError` with a message that says what is wrong; nodes drop such messages with
a throttled warning.

Time: stamps are exact nanoseconds; a sampling instant is identified by its integer step
index ``k = round((t - t0) / step)`` so that every node computes ``t_k = t0 + k * step`` with
the same floating-point operations as the offline loop.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from degwec_ros.cdr import (
    CdrError,
    Status,
    decode_diagnostic_array,
    decode_header_stamp,
    decode_joint_state,
    decode_trajectory,
    encode_diagnostic_array,
    encode_joint_state,
    encode_trajectory,
    read_named_values,
    read_trajectory,
)
from degwec_ros.topics import COST_JOINT_NAMES, STATE_JOINT_NAMES, WEIGHT_JOINT_NAMES

__all__ = [
    "MessageError",
    "stamp_from_seconds",
    "seconds_from_stamp",
    "nanoseconds_from_stamp",
    "step_index",
    "nanoseconds_from_seconds",
    "named_values_msg",
    "named_values_bytes",
    "parse_named_values",
    "parse_named_values_bytes",
    "header_stamp_ns",
    "parse_state",
    "parse_state_bytes",
    "parse_costs",
    "parse_costs_bytes",
    "parse_weights",
    "parse_weights_bytes",
    "trajectory_msg",
    "parse_trajectory",
    "trajectory_bytes",
    "parse_trajectory_bytes",
    "status_msg",
    "status_bytes",
    "status_values",
    "status_values_bytes",
    "duration_from_seconds",
]


class MessageError(ValueError):
    """A message that does not have the documented layout or holds invalid values."""


def nanoseconds_from_seconds(t: float) -> int:
    """``t`` seconds as integer nanoseconds (rounded): the one conversion every stamp uses."""
    return int(round(t * 1e9))


def stamp_from_seconds(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` seconds (rounded to the nanosecond)."""
    ns = nanoseconds_from_seconds(t)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_from_seconds(t: float) -> Duration:
    """``builtin_interfaces/Duration`` of ``t >= 0`` seconds."""
    ns = nanoseconds_from_seconds(t)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def nanoseconds_from_stamp(stamp) -> int:
    """Exact nanoseconds of a Time/Duration message."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_from_stamp(stamp) -> float:
    """Seconds of a Time/Duration message (for display; use :func:`step_index` for logic)."""
    return nanoseconds_from_stamp(stamp) * 1e-9


def step_index(stamp, t0: float, step_s: float, tolerance: float = 1e-3) -> int:
    """Integer sampling index of ``stamp`` (a Time message or integer nanoseconds).

    Raises MessageError if it is off the grid.
    """
    t = stamp * 1e-9 if isinstance(stamp, int) else seconds_from_stamp(stamp)
    k_float = (t - t0) / step_s
    k = int(round(k_float))
    if abs(k_float - k) > tolerance or k < 0:
        raise MessageError(
            f"stamp {t!r} s is not on the sampling grid t0 + k * step (t0 = {t0!r} s, "
            f"step = {step_s!r} s)")
    return k


def named_values_msg(stamp: Time, names: Sequence[str], values: Sequence[float],
                     frame_id: str = "") -> JointState:
    """A JointState carrying named values in ``position`` (state, costs, weights)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def named_values_bytes(stamp_ns: int, names: Sequence[str], values: Sequence[float],
                       frame_id: str = "") -> bytes:
    """The serialized form of :func:`named_values_msg` (for ``Publisher.publish(bytes)``)."""
    return encode_joint_state(stamp_ns, names, [float(v) for v in values], frame_id=frame_id)


def parse_named_values(msg: JointState, names: Sequence[str]) -> np.ndarray:
    """Values of a named-values JointState; checks names, length and finiteness."""
    return _checked_named_values(msg.name, np.asarray(msg.position, dtype=float), names)


def _checked_named_values(got_names, values: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """``values`` if the names are ``names``, one value each, all finite; else MessageError."""
    if list(got_names) != list(names):
        raise MessageError(f"joint names {list(got_names)!r}: expected {list(names)!r}")
    if values.shape != (len(names),):
        raise MessageError(f"{values.size} values: expected {len(names)}")
    if not all_finite(values):
        raise MessageError(f"non-finite values {values.tolist()!r}")
    return values


def _middleware_decode(data: bytes, msg_type, cdr_error: CdrError):
    """``data`` deserialized by the middleware (for encapsulations :mod:`degwec_ros.cdr`
    does not read); MessageError naming ``cdr_error`` if the bytes are no ``msg_type``."""
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(data, msg_type)
    except Exception:  # noqa: BLE001 - any failure means: not such a message
        raise MessageError(f"not a serialized {msg_type.__name__}: {cdr_error}") from None


def header_stamp_ns(data: bytes, msg_type) -> int:
    """``header.stamp`` [ns] of the serialized ``msg_type`` message ``data`` (a raw
    subscription's bytes) without decoding the rest; MessageError if it cannot be read."""
    try:
        return decode_header_stamp(data)
    except CdrError as exc:
        return nanoseconds_from_stamp(_middleware_decode(data, msg_type, exc).header.stamp)


def all_finite(values: np.ndarray) -> bool:
    """True if no element is inf or NaN (a finite sum proves it without a boolean array)."""
    return math.isfinite(float(values.sum())) or bool(np.isfinite(values).all())


def parse_named_values_bytes(data: bytes, names: Sequence[str]) -> tuple[int, np.ndarray]:
    """``(stamp_ns, values)`` of a serialized named-values JointState (a raw subscription's
    bytes), checked like :func:`parse_named_values`.

    The bytes the project's publishers write are read at their known offsets
    (:func:`degwec_ros.cdr.read_named_values`); any other JointState is decoded in full,
    and bytes in an encapsulation :mod:`degwec_ros.cdr` does not read go to the
    middleware's deserializer.  Bytes that are no JointState raise MessageError.
    """
    fast = read_named_values(data, names)
    if fast is not None:  # names and count are as expected: only finiteness is left
        stamp_ns, values = fast
        return stamp_ns, _checked_named_values(names, values, names)
    try:
        state = decode_joint_state(data)
    except CdrError as exc:
        msg = _middleware_decode(data, JointState, exc)
        return nanoseconds_from_stamp(msg.header.stamp), parse_named_values(msg, names)
    return state.stamp_ns, _checked_named_values(state.names, state.position, names)


def parse_state(msg: JointState) -> np.ndarray:
    """``[theta, delta, z1, z2, z3, u]`` of a ``plant/state`` message."""
    return parse_named_values(msg, STATE_JOINT_NAMES)


def parse_costs(msg: JointState) -> np.ndarray:
    """``[J1, J1_with_storage, J2, u_applied, u_applied_sum]`` of a ``plant/costs`` message."""
    return parse_named_values(msg, COST_JOINT_NAMES)


def parse_weights(msg: JointState) -> tuple[float, float]:
    """``(w1, w2)`` of a ``weight_ctrl/weights`` message; both in [0, 1]."""
    return _checked_weights(parse_named_values(msg, WEIGHT_JOINT_NAMES))


def _checked_weights(w: np.ndarray) -> tuple[float, float]:
    if np.any(w < 0) or np.any(w > 1):
        raise MessageError(f"weights {w.tolist()!r}: expected values in [0, 1]")
    return float(w[0]), float(w[1])


def parse_state_bytes(data: bytes) -> tuple[int, np.ndarray]:
    """``(stamp_ns, [theta, delta, z1, z2, z3, u])`` of serialized ``plant/state``."""
    return parse_named_values_bytes(data, STATE_JOINT_NAMES)


def parse_costs_bytes(data: bytes) -> tuple[int, np.ndarray]:
    """``(stamp_ns, [J1, J1_with_storage, J2, u_applied, u_applied_sum])`` of serialized
    ``plant/costs``."""
    return parse_named_values_bytes(data, COST_JOINT_NAMES)


def parse_weights_bytes(data: bytes) -> tuple[int, tuple[float, float]]:
    """``(stamp_ns, (w1, w2))`` of serialized ``weight_ctrl/weights``; both in [0, 1]."""
    stamp_ns, w = parse_named_values_bytes(data, WEIGHT_JOINT_NAMES)
    return stamp_ns, _checked_weights(w)


def trajectory_msg(stamp: Time, joint_names: Sequence[str], step_s: float,
                   samples: np.ndarray, field: str = "positions") -> JointTrajectory:
    """A JointTrajectory with one point per row of ``samples`` at ``k * step_s``.

    ``samples`` has shape (n_points, n_joints); values go into ``field`` of every point
    (``positions`` for inputs and predictions, ``effort`` for torques).
    """
    samples = np.asarray(samples, dtype=float)
    if samples.ndim == 1:
        samples = samples[:, None]
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.joint_names = list(joint_names)
    points = []
    for k, row in enumerate(samples):
        point = JointTrajectoryPoint()
        setattr(point, field, row.tolist())
        point.time_from_start = duration_from_seconds(k * step_s)
        points.append(point)
    msg.points = points
    return msg


def parse_trajectory(msg: JointTrajectory, joint_names: Sequence[str], step_s: float,
                     min_points: int, field: str = "positions") -> np.ndarray:
    """Samples (n_points, n_joints) of a trajectory; checks joints, timing and finiteness."""
    times_ns = np.array([nanoseconds_from_stamp(p.time_from_start) for p in msg.points],
                        dtype=np.int64)
    rows = [getattr(p, field) for p in msg.points]
    return _checked_samples(msg.joint_names, times_ns, rows, joint_names, step_s, min_points,
                            field)


def _checked_samples(names: Sequence[str], times_ns: np.ndarray, rows, joint_names,
                     step_s: float, min_points: int, field: str) -> np.ndarray:
    """The checks shared by both trajectory parsers; ``rows`` are the values of ``field``
    per point (a 2-D array or a sequence of sequences)."""
    if list(names) != list(joint_names):
        raise MessageError(f"joints {list(names)!r}: expected {list(joint_names)!r}")
    n_points = len(times_ns)
    if n_points < min_points:
        raise MessageError(f"{n_points} points: expected at least {min_points}")
    expected = np.arange(n_points, dtype=np.int64) * nanoseconds_from_seconds(step_s)
    off = np.flatnonzero(np.abs(times_ns - expected) > 1000)
    if off.size:
        k = int(off[0])
        raise MessageError(f"point {k} at {float(times_ns[k]) * 1e-9!r} s: expected "
                           f"{k * step_s!r} s")
    width = len(joint_names)
    if isinstance(rows, np.ndarray) and rows.ndim == 2 and rows.shape[1] == width:
        samples = rows
    else:
        lengths = [len(v) for v in rows]
        bad = next((k for k, n in enumerate(lengths) if n != width), None)
        if bad is not None:
            raise MessageError(f"point {bad} has {lengths[bad]} {field}: expected {width}")
        samples = np.asarray(rows, dtype=float).reshape(n_points, width)
    if not np.all(np.isfinite(samples)):
        raise MessageError("non-finite samples")
    return samples


def trajectory_bytes(stamp_ns: int, joint_names: Sequence[str], step_s: float,
                     samples: np.ndarray, field: str = "positions") -> bytes:
    """The serialized form of :func:`trajectory_msg` (for ``Publisher.publish(bytes)``).

    Same message, built without one Python object per point (see :mod:`degwec_ros.cdr`).
    """
    return encode_trajectory(int(stamp_ns), joint_names, nanoseconds_from_seconds(step_s),
                             samples, field)


def parse_trajectory_bytes(data: bytes, joint_names: Sequence[str], step_s: float,
                           min_points: int, field: str = "positions") -> tuple[int, np.ndarray]:
    """``(stamp_ns, samples)`` of a serialized trajectory, checked like :func:`parse_trajectory`.

    Bytes in a CDR encapsulation :mod:`degwec_ros.cdr` does not read are handed to the
    middleware's deserializer instead; bytes that are no JointTrajectory raise MessageError.
    """
    fast = read_trajectory(data, joint_names, field, nanoseconds_from_seconds(step_s))
    if fast is not None:  # the project's own encoding: names, counts and times are as expected
        stamp_ns, samples = fast
        if samples.shape[0] < min_points:
            raise MessageError(f"{samples.shape[0]} points: expected at least {min_points}")
        if not all_finite(samples):
            raise MessageError("non-finite samples")
        return stamp_ns, samples
    try:
        traj = decode_trajectory(data)
    except CdrError as exc:
        msg = _middleware_decode(data, JointTrajectory, exc)
        return (nanoseconds_from_stamp(msg.header.stamp),
                parse_trajectory(msg, joint_names, step_s, min_points, field))
    return traj.stamp_ns, _checked_samples(traj.joint_names, traj.times_ns,
                                           traj.samples[field], joint_names, step_s,
                                           min_points, field)


def status_msg(stamp: Time, name: str, hardware_id: str, level: int, message: str,
               values: dict[str, object]) -> DiagnosticArray:
    """A DiagnosticArray with one status and its key/values (numbers as text)."""
    status = DiagnosticStatus()
    status.level = bytes([level]) if isinstance(level, int) else level
    status.name = name
    status.hardware_id = hardware_id
    status.message = message
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status]
    return array


def status_bytes(stamp_ns: int, name: str, hardware_id: str, level: int, message: str,
                 values: dict[str, object]) -> bytes:
    """The serialized form of :func:`status_msg` (for ``Publisher.publish(bytes)``)."""
    level = level[0] if isinstance(level, bytes) else int(level)
    return encode_diagnostic_array(stamp_ns, [Status(
        level, name, message, hardware_id,
        tuple((str(k), _text(v)) for k, v in values.items()))])


def _text(value: object) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def status_values(msg: DiagnosticArray) -> dict[str, str]:
    """Key/values of the first status of a DiagnosticArray."""
    if not msg.status:
        return {}
    return {kv.key: kv.value for kv in msg.status[0].values}


def status_values_bytes(data: bytes) -> tuple[int, dict[str, str]]:
    """``(stamp_ns, key/values of the first status)`` of a serialized DiagnosticArray (a raw
    subscription's bytes); MessageError if the bytes are no DiagnosticArray."""
    try:
        stamp_ns, _frame_id, statuses = decode_diagnostic_array(data)
    except CdrError as exc:
        msg = _middleware_decode(data, DiagnosticArray, exc)
        return nanoseconds_from_stamp(msg.header.stamp), status_values(msg)
    return stamp_ns, dict(statuses[0].values) if statuses else {}


OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE
