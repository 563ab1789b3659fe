"""Forecasts of the excitation torque over the MPC's horizon.

A forecaster answers, at the present ``t0``, what the torque will be at ``t0 + k step_s``,
k = 0..N; the wave node and the offline loop ask nothing else of it
(:class:`ExcitationForecaster`).  :class:`Forecaster` is the perfect forecast (the source's
own values) or, with ``relative_error > 0``, the perfect forecast plus a seeded random walk
in lead time.  The window must lie within the source's time range
(:func:`check_forecast_window`).

Public API
----------
ExcitationForecaster
    Protocol: ``forecast(t0, step_s, n_intervals)``, ``true_excitation(t)``, ``source``.
Forecaster
    Perfect or noisy forecast of an excitation source over a horizon.
forecast_window_ok, check_forecast_window
    Whether (or assert that) a source covers a forecast window.
"""

from __future__ import annotations

import math
import numbers
from typing import Protocol, runtime_checkable

import numpy as np

from degwec_plant.excitation import (
    TIME_SLACK,
    ExcitationSource,
    OutOfRecordError,
    WaveError,
    check_int,
    check_real,
)

__all__ = ["ExcitationForecaster", "Forecaster", "check_forecast_window",
           "forecast_window_ok"]


@runtime_checkable
class ExcitationForecaster(Protocol):
    """What the wave node and the offline loop ask of a forecaster of the excitation.

    ``forecast(t0, step_s, n_intervals)`` returns the (N + 1,) torque [N m] forecast at
    ``t0 + k step_s``, k = 0..N; entry 0 is the true present value (the present is
    measured).  It raises :class:`~degwec_plant.excitation.OutOfRecordError` when the
    source does not cover the window (:func:`check_forecast_window`) and
    :class:`~degwec_plant.excitation.WaveError` for a bad argument.  A forecast depends only
    on the forecaster's settings and its arguments, so that two processes forecast alike.
    """

    @property
    def source(self) -> ExcitationSource:
        """The forecast excitation source."""
        ...

    def forecast(self, t0: float, step_s: float, n_intervals: int) -> np.ndarray:
        """Forecast ``d(t0 + k step_s)``, k = 0..N [N m]."""
        ...

    def true_excitation(self, t: float) -> float:
        """The true d(t) [N m], without forecast error."""
        ...


def _horizon_times(t0: float, step_s: float, n_intervals: int) -> np.ndarray:
    if isinstance(t0, bool) or not isinstance(t0, numbers.Real) or not math.isfinite(t0):
        raise WaveError(f"t0 = {t0!r}: expected a finite time [s]")
    check_real("step_s", step_s, low=0.0, strict=True)
    check_int("n_intervals", n_intervals, low=1)
    return float(t0) + float(step_s) * np.arange(int(n_intervals) + 1)


def forecast_window_ok(source: ExcitationSource, t0: float, step_s: float,
                       n_intervals: int) -> bool:
    """Whether ``source`` covers the forecast window ``[t0, t0 + n_intervals * step_s]``.

    Parameters
    ----------
    source : ExcitationSource
        The excitation source; ``t_start`` is taken as ``-inf`` when absent.
    t0 : float
        Forecast start (the present) [s].
    step_s : float
        Forecast step [s], > 0.
    n_intervals : int
        Number of intervals N >= 1 (N + 1 samples).
    """
    times = _horizon_times(t0, step_s, n_intervals)
    covers = getattr(source, "covers", None)
    if callable(covers):
        return bool(covers(times[0], times[-1]))
    t_start = float(getattr(source, "t_start", -math.inf))
    return bool(times[0] >= t_start and times[-1] <= float(source.t_end))


def check_forecast_window(source: ExcitationSource, t0: float, step_s: float,
                          n_intervals: int) -> None:
    """Raise :class:`OutOfRecordError` unless :func:`forecast_window_ok` holds.

    The message names the window, the source's time range and, for a record too short for
    the horizon, the latest start time that still fits.
    """
    if forecast_window_ok(source, t0, step_s, n_intervals):
        return
    t_start = float(getattr(source, "t_start", -math.inf))
    t_end = float(source.t_end)
    times = _horizon_times(t0, step_s, n_intervals)
    window_end = float(times[-1])
    horizon = window_end - float(t0)
    slack = TIME_SLACK * max(1.0, abs(t_start), abs(t_end))
    message = (f"forecast window [{float(t0):.9g}, {window_end:.9g}] s ({n_intervals} x "
               f"{float(step_s):.9g} s) is not covered by the source's time range "
               f"[{t_start:.9g}, {t_end:.9g}] s")
    if t_end - t_start < horizon - slack:
        message += (f": the record lasts {t_end - t_start:.9g} s, shorter than the "
                    f"{horizon:.9g} s horizon")
    elif window_end > t_end:
        message += (f": the latest start with this horizon is "
                    f"{max(t_start, t_end - horizon):.9g} s")
    raise OutOfRecordError(message)


class Forecaster:
    """Forecast of the excitation torque over a horizon, perfect or with a noise model.

    Noise model (``relative_error > 0``): the forecast error is a discrete random walk in lead
    time, ``e_0 = 0`` and ``e_k = sigma sqrt(1/N) sum_{j=1..k} xi_j`` with independent standard
    normal ``xi_j``, so its standard deviation is ``sigma sqrt(k / N)``: zero at k = 0 (the
    present is measured), growing with lead time, and ``sigma = relative_error * RMS(d)`` at
    the end of the horizon (k = N).  The ``xi_j`` come from a generator seeded with
    ``(seed, round(t0 * 1e6))``, so a forecast is a deterministic function of
    ``(seed, t0, step_s, n_intervals)``: two processes make identical forecasts.  Forecasts at
    different ``t0`` have independent errors.

    Parameters
    ----------
    source : ExcitationSource
        The true excitation (a :class:`~degwec_plant.seas.BretschneiderSea` or a
        :class:`~degwec_plant.wave_records.WaveRecord`).
    relative_error : float, optional
        Error standard deviation at the end of the horizon relative to RMS(d) [-], >= 0.
    seed : int, optional
        Non-negative seed of the forecast error.
    rms_Nm : float, optional
        RMS(d) [N m]; default: ``source.rms_Nm`` (required only when relative_error > 0).

    Notes
    -----
    Successive forecasts of a receding horizon share all but one of their sample times, so
    the true values of the last two forecast windows are kept and reused where a sample
    time is the same float.  A forecast then evaluates the source at one new time instead
    of N + 1: for the Bretschneider sea and N = 120 about 0.08 ms instead of 0.7 ms per
    step.  The values are those of the source itself (its ``excitation`` is a pure function
    of each time), so a forecast equals an uncached one exactly.
    """

    def __init__(self, source: ExcitationSource, relative_error: float = 0.0, seed: int = 0,
                 rms_Nm: float | None = None) -> None:
        if not callable(getattr(source, "excitation", None)) or not hasattr(source, "t_end"):
            raise WaveError(f"source = {source!r}: expected an ExcitationSource (excitation(t) "
                            "and t_end)")
        check_real("relative_error", relative_error, low=0.0, strict=False)
        check_int("seed", seed, low=0)
        if rms_Nm is None:
            rms_Nm = getattr(source, "rms_Nm", None)
            if rms_Nm is None and relative_error > 0:
                raise WaveError(f"source {source!r} has no rms_Nm: pass rms_Nm= for a noisy "
                                "forecast")
        if rms_Nm is not None:
            check_real("rms_Nm", rms_Nm, low=0.0, strict=False)
        self._source = source
        self._relative_error = float(relative_error)
        self._seed = int(seed)
        self._rms = float(rms_Nm) if rms_Nm is not None else 0.0
        self._windows: list[tuple[np.ndarray, np.ndarray]] = []

    @property
    def source(self) -> ExcitationSource:
        """The forecast excitation source."""
        return self._source

    @property
    def relative_error(self) -> float:
        """Error standard deviation at the horizon end relative to RMS(d) [-]."""
        return self._relative_error

    @property
    def seed(self) -> int:
        """Seed of the forecast error."""
        return self._seed

    @property
    def error_std_end_Nm(self) -> float:
        """Error standard deviation at the end of the horizon, sigma [N m]."""
        return self._relative_error * self._rms

    def error_std(self, n_intervals: int) -> np.ndarray:
        """Standard deviation of the forecast error at k = 0..N, ``sigma sqrt(k/N)`` [N m]."""
        check_int("n_intervals", n_intervals, low=1)
        k = np.arange(int(n_intervals) + 1)
        return self.error_std_end_Nm * np.sqrt(k / int(n_intervals))

    def forecast(self, t0: float, step_s: float, n_intervals: int) -> np.ndarray:
        """Forecast ``d(t0 + k step_s)``, k = 0..N [N m].

        Parameters
        ----------
        t0 : float
            The present [s].
        step_s : float
            Forecast step [s], > 0.
        n_intervals : int
            Number of intervals N >= 1.

        Returns
        -------
        numpy.ndarray
            (N + 1,) forecast torque [N m]; entry 0 is the true present value.

        Raises
        ------
        OutOfRecordError
            If the source does not cover the window.
        """
        check_forecast_window(self._source, t0, step_s, n_intervals)
        times = _horizon_times(t0, step_s, n_intervals)
        values = self._true_values(times)
        if self._relative_error == 0.0 or self._rms == 0.0:
            return values
        t0_key = round(float(t0) * 1e6) % (1 << 64)
        rng = np.random.default_rng(np.random.SeedSequence([self._seed, t0_key]))
        n = int(n_intervals)
        walk = np.concatenate([[0.0], np.cumsum(rng.standard_normal(n))])
        return values + self.error_std_end_Nm / math.sqrt(n) * walk

    def true_excitation(self, t: float) -> float:
        """The true d(t) [N m] (no forecast error), from the cache when ``t`` was a sample
        time of a recent forecast (e.g. the present of the last one)."""
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
            raise WaveError(f"t = {t!r}: expected a finite time [s]")
        return float(self._true_values(np.array([float(t)]), keep=False)[0])

    def _true_values(self, times: np.ndarray, keep: bool = True) -> np.ndarray:
        """d at ``times`` (increasing), reusing the values of the last two windows."""
        values = np.empty(times.size)
        todo = np.ones(times.size, dtype=bool)
        for known_t, known_d in self._windows:
            at = np.minimum(np.searchsorted(known_t, times), known_t.size - 1)
            hit = todo & (known_t[at] == times)
            values[hit] = known_d[at[hit]]
            todo &= ~hit
        if todo.any():
            values[todo] = np.asarray(self._source.excitation(times[todo]),
                                      dtype=float).reshape(-1)
        if keep:
            self._windows = [(times, values.copy()), *self._windows[:1]]
        return values

    def __repr__(self) -> str:
        return (f"Forecaster({self._source!r}, relative_error={self._relative_error!r}, "
                f"seed={self._seed})")
