"""What an excitation source is: the protocol every sea satisfies, and the errors and
argument checks shared by the seas (:mod:`.seas`), the wave records (:mod:`.wave_records`)
and the forecasters (:mod:`.forecasters`).

Public API
----------
ExcitationSource
    Protocol: ``excitation(t)`` [N m] and ``t_end`` [s] (``t_start`` [s] where there is one).
WaveError, OutOfRecordError
    Errors; messages name the offending value and what was expected.
TIME_SLACK
    Relative slack of a time checked against the ends of a source [-].
check_real, check_int, as_times, readonly
    Argument checks and the read-only array copy the sources and forecasters share.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "TIME_SLACK",
    "ExcitationSource",
    "OutOfRecordError",
    "WaveError",
    "as_times",
    "check_int",
    "check_real",
    "readonly",
]

#: Relative slack when checking evaluation times against a record's ends, so that horizon
#: times computed as t0 + k * step do not fail on the last bit of rounding.
TIME_SLACK = 1e-9


class WaveError(ValueError):
    """Invalid wave configuration, record or request; the message says what was expected."""


class OutOfRecordError(WaveError):
    """Evaluation or forecast outside the time range covered by a wave record."""


@runtime_checkable
class ExcitationSource(Protocol):
    """Anything that yields the excitation torque d(t) up to a final time."""

    @property
    def t_end(self) -> float:
        """Last time at which ``excitation`` may be evaluated [s] (``math.inf`` if none)."""
        ...

    def excitation(self, t: Any) -> np.ndarray:
        """Excitation torque d(t) [N m] at times ``t`` [s], same shape as ``t``.

        A pure function of each time: the value at a time must not depend on the other
        times of the call (a :class:`~degwec_plant.forecasters.Forecaster` caches values
        by time).
        """
        ...


def check_real(name: str, value: Any, *, low: float, strict: bool) -> None:
    """Raise :class:`WaveError` unless ``value`` is a finite real number ``> low``
    (``strict``) or ``>= low``; the message names ``name`` and the value."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise WaveError(f"{name} = {value!r}: expected a real number")
    relation = ">" if strict else ">="
    if not math.isfinite(value) or (value <= low if strict else value < low):
        raise WaveError(f"{name} = {value!r}: expected a finite number {relation} {low:g}")


def check_int(name: str, value: Any, *, low: int) -> None:
    """Raise :class:`WaveError` unless ``value`` is an integer ``>= low`` (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise WaveError(f"{name} = {value!r}: expected an integer >= {low}")
    if value < low:
        raise WaveError(f"{name} = {value!r}: expected an integer >= {low}")


def as_times(t: Any) -> np.ndarray:
    """``t`` as a float array of times [s]; :class:`WaveError` naming a non-finite one."""
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = float(arr[~np.isfinite(arr)].ravel()[0])
        raise WaveError(f"time {bad!r} s: expected finite times")
    return arr


def readonly(arr: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``arr``."""
    arr = np.array(arr, dtype=float, copy=True)
    arr.setflags(write=False)
    return arr

