"""Sim time on the step grid: seconds and nanoseconds, and the step index of a stamp (pure).

Stamps are exact integer nanoseconds.  A sampling instant is identified by its integer step
index ``k``; every node and the offline loop compute its time as ``t_k = t0 + k * step_s``
with the same floating-point operations, and its stamp as
``nanoseconds_from_seconds(t_k)``.  A received stamp is mapped back to ``k`` by
:func:`step_index`, which accepts it if it lies within :data:`GRID_TOLERANCE` of a step of
an instant ``k >= 0``.

The paper's grid, :data:`DEFAULT_STEP_S` and :data:`DEFAULT_HORIZON_S`, is defined here once:
every node parameter, configuration dataclass and command-line default of a step or a
horizon takes it from these two constants.

Public API: :data:`NS_PER_S`, :data:`GRID_TOLERANCE`, :data:`DEFAULT_STEP_S`,
:data:`DEFAULT_HORIZON_S`, :class:`OffGridError`,
:func:`nanoseconds_from_seconds`, :func:`seconds_from_nanoseconds`,
:func:`nanoseconds_from_stamp`, :func:`step_index`, :func:`grid_seconds`.

No rclpy: stamps are read by attribute (``sec``, ``nanosec``), so ROS ``Time`` and
``Duration`` messages and anything shaped like them work.
"""

from __future__ import annotations

import operator

__all__ = ["NS_PER_S", "GRID_TOLERANCE", "DEFAULT_STEP_S", "DEFAULT_HORIZON_S", "OffGridError",
           "nanoseconds_from_seconds",
           "seconds_from_nanoseconds", "nanoseconds_from_stamp", "step_index", "grid_seconds"]

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
#: How far a stamp may lie from its instant ``t0 + k * step_s``, as a fraction of a step.
#: Stamps written by :func:`nanoseconds_from_seconds` are within half a nanosecond; the
#: tolerance only absorbs the rounding of other writers and never lets two instants meet.
GRID_TOLERANCE = 1e-3
#: The paper's MPC step = sampling period of the plant, the forecast and the supervisor [s].
DEFAULT_STEP_S = 0.5
#: The paper's prediction horizon of the MPC = horizon of the forecast [s].
DEFAULT_HORIZON_S = 60.0


class OffGridError(ValueError):
    """A stamp that is no instant ``t0 + k * step_s`` (``k >= 0``) of the step grid."""


def nanoseconds_from_seconds(t: float) -> int:
    """``t`` [s] as integer nanoseconds, rounded: the one conversion every stamp uses.

    >>> nanoseconds_from_seconds(12.5)
    12500000000
    """
    return int(round(t * 1e9))


def seconds_from_nanoseconds(ns: int) -> float:
    """``ns`` nanoseconds in seconds (the nearest float).

    >>> seconds_from_nanoseconds(12_500_000_000)
    12.5
    """
    return ns / 1e9


def nanoseconds_from_stamp(stamp) -> int:
    """Exact nanoseconds of a ``builtin_interfaces`` Time or Duration (``sec``, ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def grid_seconds(k: int, t0: float, step_s: float) -> float:
    """Time [s] of instant ``k``: ``t0 + k * step_s``, as the offline loop computes it."""
    return t0 + k * step_s


def step_index(stamp, t0: float, step_s: float) -> int:
    """Step index ``k`` of ``stamp`` on the grid ``t0 + k * step_s`` [s].

    ``stamp`` is integer nanoseconds or a Time message (see :func:`nanoseconds_from_stamp`).

    Raises
    ------
    OffGridError
        If the stamp is farther than :data:`GRID_TOLERANCE` of a step from every instant, or
        is an instant before ``t0`` (``k < 0``).
    """
    stamp_ns = nanoseconds_from_stamp(stamp) if hasattr(stamp, "sec") else operator.index(stamp)
    k_float = (seconds_from_nanoseconds(stamp_ns) - t0) / step_s
    k = round(k_float)
    if abs(k_float - k) > GRID_TOLERANCE:
        raise OffGridError(
            f"stamp {seconds_from_nanoseconds(stamp_ns)!r} s is not on the sampling grid "
            f"(the step grid t0 + k * step, t0 = {t0!r} s, step = {step_s!r} s, to within "
            f"{GRID_TOLERANCE:g} of a step)")
    if k < 0:
        raise OffGridError(f"stamp {seconds_from_nanoseconds(stamp_ns)!r} s is before the "
                           f"start of the sampling grid t0 = {t0!r} s")
    return k
