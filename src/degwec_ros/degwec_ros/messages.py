"""Conversions between the project's arrays and standard ROS 2 messages (ROS glue).

Every node converts through these functions, so the layouts documented in
:mod:`degwec_ros.topics` are written and checked in one place.  Parsers raise
:class:`MessageError` with a message that says what is wrong; nodes drop such messages with
a throttled warning.

The ``*_bytes`` functions build and read the serialized messages of the nodes' publishers
and raw subscriptions: the bytes the project writes go through the fast paths of
:mod:`degwec_ros.cdr`; any other serialized message is read by the middleware's
deserializer and checked by the same rules.  Time and step indices: :mod:`degwec_ros.timegrid`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from degwec_ros.cdr import (
    Status,
    encode_diagnostic_array,
    encode_named_values,
    encode_timed_trajectory,
    encode_trajectory,
    encode_values_with_std,
    read_header_stamp,
    read_named_values,
    read_timed_trajectory,
    read_trajectory,
    read_values_with_std,
)
from degwec_ros.timegrid import (
    GRID_TOLERANCE,
    NS_PER_S,
    nanoseconds_from_seconds,
    nanoseconds_from_stamp,
    seconds_from_nanoseconds,
)
from degwec_ros.topics import (
    COST_JOINT_NAMES,
    ESTIMATE_JOINT_NAMES,
    STATE_JOINT_NAMES,
    WEIGHT_JOINT_NAMES,
)

__all__ = [
    "MessageError",
    "stamp_from_seconds",
    "named_values_msg",
    "named_values_bytes",
    "parse_named_values",
    "parse_named_values_bytes",
    "header_stamp_ns",
    "parse_state_bytes",
    "parse_costs_bytes",
    "parse_weights_bytes",
    "trajectory_msg",
    "parse_trajectory",
    "trajectory_bytes",
    "parse_trajectory_bytes",
    "timed_trajectory_bytes",
    "parse_timed_trajectory_bytes",
    "estimate_bytes",
    "parse_estimate_bytes",
    "status_msg",
    "status_bytes",
    "status_values",
    "status_values_bytes",
    "OK",
    "WARN",
    "ERROR",
    "STALE",
]


class MessageError(ValueError):
    """A message that does not have the documented layout or holds invalid values."""


def stamp_from_seconds(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` seconds (rounded to the nanosecond)."""
    sec, nanosec = divmod(nanoseconds_from_seconds(t), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def _duration_from_seconds(t: float) -> Duration:
    """``builtin_interfaces/Duration`` of ``t >= 0`` seconds."""
    sec, nanosec = divmod(nanoseconds_from_seconds(t), NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def named_values_msg(stamp: Time, names: Sequence[str], values: Sequence[float],
                     frame_id: str = "") -> JointState:
    """A JointState carrying named values in ``position`` (state, costs, weights)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def named_values_bytes(stamp_ns: int, names: Sequence[str], values: Sequence[float]) -> bytes:
    """The serialized form of :func:`named_values_msg` with an empty frame id (for
    ``Publisher.publish(bytes)``)."""
    return encode_named_values(stamp_ns, names, values)


def parse_named_values(msg: JointState, names: Sequence[str]) -> np.ndarray:
    """Values of a named-values JointState; checks names, length and finiteness."""
    return _checked_named_values(msg.name, np.asarray(msg.position, dtype=float), names)


def _checked_named_values(got_names, values: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """``values`` if the names are ``names``, one value each, all finite; else MessageError."""
    if list(got_names) != list(names):
        raise MessageError(f"joint names {list(got_names)!r}: expected {list(names)!r}")
    if values.shape != (len(names),):
        raise MessageError(f"{values.size} values: expected {len(names)}")
    if not _all_finite(values):
        raise MessageError(f"non-finite values {values.tolist()!r}")
    return values


def _deserialized(data: bytes, msg_type):
    """``data`` deserialized by the middleware; MessageError if they are no ``msg_type``."""
    try:
        return deserialize_message(data, msg_type)
    except Exception:  # noqa: BLE001 - any failure means: not such a message
        raise MessageError(f"{len(data)} bytes: not a serialized {msg_type.__name__} (the "
                           "middleware cannot deserialize them)") from None


def header_stamp_ns(data: bytes, msg_type) -> int:
    """``header.stamp`` [ns] of the serialized ``msg_type`` message ``data`` (a raw
    subscription's bytes) without decoding the rest; MessageError if it cannot be read."""
    stamp_ns = read_header_stamp(data)
    if stamp_ns is None:
        return nanoseconds_from_stamp(_deserialized(data, msg_type).header.stamp)
    return stamp_ns


def _all_finite(values: np.ndarray) -> bool:
    """True if no element is inf or NaN (a finite sum proves it without a boolean array)."""
    return math.isfinite(float(values.sum())) or bool(np.isfinite(values).all())


def parse_named_values_bytes(data: bytes, names: Sequence[str]) -> tuple[int, np.ndarray]:
    """``(stamp_ns, values)`` of a serialized named-values JointState (a raw subscription's
    bytes), checked like :func:`parse_named_values`.

    The bytes the project's publishers write are read at their known offsets
    (:func:`degwec_ros.cdr.read_named_values`); any other message goes to the middleware's
    deserializer.  Bytes that are no JointState raise MessageError.
    """
    fast = read_named_values(data, names)
    if fast is not None:  # names and count are as expected: only finiteness is left
        stamp_ns, values = fast
        return stamp_ns, _checked_named_values(names, values, names)
    msg = _deserialized(data, JointState)
    return nanoseconds_from_stamp(msg.header.stamp), parse_named_values(msg, names)


def _checked_weights(w: np.ndarray) -> tuple[float, float]:
    if np.any(w < 0) or np.any(w > 1):
        raise MessageError(f"weights {w.tolist()!r}: expected values in [0, 1]")
    return float(w[0]), float(w[1])


def parse_state_bytes(data: bytes) -> tuple[int, np.ndarray]:
    """``(stamp_ns, [theta, delta, z1, z2, z3, u])`` of serialized ``plant/state``."""
    return parse_named_values_bytes(data, STATE_JOINT_NAMES)


#: The ``plant/costs`` layout before the sea state was added (recordings made then).
_COST_NAMES_WITHOUT_SEA = COST_JOINT_NAMES[:-1]


def parse_costs_bytes(data: bytes) -> tuple[int, np.ndarray]:
    """``(stamp_ns, [J1, J1_with_storage, J2, u_applied, u_applied_sum, sea_Hs])`` of serialized
    ``plant/costs``.  Costs in the earlier layout without ``sea_Hs_m`` (a replayed older
    recording) are read with the wave height 0 (not known)."""
    try:
        return parse_named_values_bytes(data, COST_JOINT_NAMES)
    except MessageError as exc:
        if not str(exc).startswith("joint names"):
            raise
        try:
            stamp_ns, values = parse_named_values_bytes(data, _COST_NAMES_WITHOUT_SEA)
        except MessageError as older:
            # names of neither layout: the error names the present one
            raise (exc if str(older).startswith("joint names") else older) from None
        return stamp_ns, np.append(values, 0.0)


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
        point.time_from_start = _duration_from_seconds(k * step_s)
        points.append(point)
    msg.points = points
    return msg


def parse_trajectory(msg: JointTrajectory, joint_names: Sequence[str], step_s: float,
                     min_points: int, field: str = "positions") -> np.ndarray:
    """Samples (n_points, n_joints) of a trajectory; checks joints, timing and finiteness.

    Point j must be at ``j * step_s`` (to within the grid tolerance of
    :mod:`degwec_ros.timegrid`) and carry one value per joint in ``field``.
    """
    if list(msg.joint_names) != list(joint_names):
        raise MessageError(f"joints {list(msg.joint_names)!r}: expected {list(joint_names)!r}")
    n_points = len(msg.points)
    if n_points < min_points:
        raise MessageError(f"{n_points} points: expected at least {min_points}")
    step_ns = nanoseconds_from_seconds(step_s)
    times_ns = np.array([nanoseconds_from_stamp(p.time_from_start) for p in msg.points],
                        dtype=np.int64)
    off = np.flatnonzero(np.abs(times_ns - np.arange(n_points, dtype=np.int64) * step_ns)
                         > GRID_TOLERANCE * step_ns)
    if off.size:
        k = int(off[0])
        raise MessageError(f"point {k} at {seconds_from_nanoseconds(int(times_ns[k]))!r} s: "
                           f"expected {k * step_s!r} s")
    width = len(joint_names)
    rows = [getattr(p, field) for p in msg.points]
    bad = next((k for k, row in enumerate(rows) if len(row) != width), None)
    if bad is not None:
        raise MessageError(f"point {bad} has {len(rows[bad])} {field}: expected {width}")
    samples = np.asarray(rows, dtype=float).reshape(n_points, width)
    if not _all_finite(samples):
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

    The bytes :func:`trajectory_bytes` writes are read at their known offsets
    (:func:`degwec_ros.cdr.read_trajectory`); any other message goes to the middleware's
    deserializer.  Bytes that are no JointTrajectory raise MessageError.
    """
    fast = read_trajectory(data, joint_names, field, nanoseconds_from_seconds(step_s))
    if fast is not None:  # the project's own encoding: names, counts and times are as expected
        stamp_ns, samples = fast
        if samples.shape[0] < min_points:
            raise MessageError(f"{samples.shape[0]} points: expected at least {min_points}")
        if not _all_finite(samples):
            raise MessageError("non-finite samples")
        return stamp_ns, samples
    msg = _deserialized(data, JointTrajectory)
    return (nanoseconds_from_stamp(msg.header.stamp),
            parse_trajectory(msg, joint_names, step_s, min_points, field))


def timed_trajectory_bytes(stamp_ns: int, joint_names: Sequence[str], times_ns,
                           samples: np.ndarray) -> bytes:
    """A serialized JointTrajectory with one point per row of ``samples`` (positions) at
    ``time_from_start = times_ns[j]`` [ns] (``plant/measurements``,
    ``estimator/excitation``)."""
    return encode_timed_trajectory(int(stamp_ns), joint_names, times_ns, samples)


def parse_timed_trajectory_bytes(data: bytes, joint_names: Sequence[str],
                                 nan_allowed: Sequence[int] = ()
                                 ) -> tuple[int, np.ndarray, np.ndarray]:
    """``(stamp_ns, times_ns, samples)`` of a serialized trajectory written by
    :func:`timed_trajectory_bytes` (or any JointTrajectory with these joints and one
    position per joint in every point).

    Checks: the joints, one value per joint, point times increasing and >= 0, every value
    finite except NaN in the columns ``nan_allowed`` (e.g. a velocity that is not measured).
    MessageError otherwise.
    """
    fast = read_timed_trajectory(data, joint_names, "positions")
    if fast is not None:
        stamp_ns, times_ns, samples = fast
    else:
        msg = _deserialized(data, JointTrajectory)
        if list(msg.joint_names) != list(joint_names):
            raise MessageError(f"joints {list(msg.joint_names)!r}: expected "
                               f"{list(joint_names)!r}")
        width = len(joint_names)
        bad = next((j for j, p in enumerate(msg.points) if len(p.positions) != width), None)
        if bad is not None:
            raise MessageError(f"point {bad} has {len(msg.points[bad].positions)} positions: "
                               f"expected {width}")
        stamp_ns = nanoseconds_from_stamp(msg.header.stamp)
        times_ns = np.array([nanoseconds_from_stamp(p.time_from_start) for p in msg.points],
                            dtype=np.int64)
        samples = np.asarray([p.positions for p in msg.points],
                             dtype=float).reshape(len(msg.points), width)
    if times_ns.size and (times_ns[0] < 0 or np.any(np.diff(times_ns) <= 0)):
        raise MessageError(f"point times {times_ns.tolist()!r} ns: expected increasing "
                           "times >= 0")
    checked = samples
    if len(nan_allowed):
        checked = samples.copy()
        column = checked[:, list(nan_allowed)]
        column[np.isnan(column)] = 0.0
        checked[:, list(nan_allowed)] = column
    if not _all_finite(checked):
        raise MessageError("non-finite samples")
    return stamp_ns, times_ns, samples


def estimate_bytes(stamp_ns: int, values: Sequence[float], stds: Sequence[float]) -> bytes:
    """Serialized ``estimator/state``: the estimate in ``position``, its standard deviations
    in ``effort`` (layout: :data:`degwec_ros.topics.ESTIMATE_JOINT_NAMES`)."""
    return encode_values_with_std(int(stamp_ns), ESTIMATE_JOINT_NAMES, values, stds)


def parse_estimate_bytes(data: bytes) -> tuple[int, np.ndarray, np.ndarray]:
    """``(stamp_ns, values, stds)`` of serialized ``estimator/state``; checks names, one
    value and one deviation per name, finite values and ``valid`` in {0, 1}."""
    fast = read_values_with_std(data, ESTIMATE_JOINT_NAMES)
    if fast is not None:
        stamp_ns, values, stds = fast
    else:
        msg = _deserialized(data, JointState)
        values = parse_named_values(msg, ESTIMATE_JOINT_NAMES)
        stds = np.asarray(msg.effort, dtype=float)
        if stds.shape != values.shape:
            raise MessageError(f"{stds.size} standard deviations: expected {values.size}")
        stamp_ns = nanoseconds_from_stamp(msg.header.stamp)
    if not _all_finite(values):
        raise MessageError(f"non-finite values {values.tolist()!r}")
    if values[-1] not in (0.0, 1.0):
        raise MessageError(f"valid = {values[-1]!r}: expected 1.0 or 0.0")
    return stamp_ns, values, stds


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
    msg = _deserialized(data, DiagnosticArray)
    return nanoseconds_from_stamp(msg.header.stamp), status_values(msg)


OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE
