"""Online skill of an excitation forecast per lead-time band, once the truth is known.

A forecast made at step k covers the steps k .. k + N.  Its truth is complete one horizon
later, at step k + N, when the device has measured every value it predicted.  At each step
:class:`SkillTracker` takes the forecast made now and the value measured now, scores the
forecast made N steps ago against the N + 1 values measured since, and pools the scores of
the last ``window`` scored forecasts into one figure per lead-time band::

    skill_b = 1 - RMSE_b / RMS_b(truth),   RMSE_b^2 = mean over (forecasts, leads in b) of e^2

(1 = perfect, 0 = no better than forecasting zero, the mean of the sea; negative = worse).
RMS is about zero, not about the mean: the excitation of a sea has zero mean.  Cost per step
is O(N) (one forecast scored); memory is N + 1 forecasts and truths plus ``window`` rows of
band sums.

Public API
----------
SkillTracker
    Feed ``update(t_k, forecast, truth)`` each step; read ``skill()``, ``rmse()``,
    ``summary()``.
DEFAULT_BAND_EDGES_S
    Lead-time band edges of the wave node's report [s]: 0-5, 5-15, 15-30, 30-60 s.
band_edges_for(horizon_s)
    Those edges cut at a horizon (no empty band beyond it).
SkillError
    Invalid configuration or input; the message names the value and what was expected.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = ["DEFAULT_BAND_EDGES_S", "SkillError", "SkillTracker", "band_edges_for"]

#: Lead-time band edges [s]: bands 0-5, 5-15, 15-30 and 30-60 s (the last one closed).
DEFAULT_BAND_EDGES_S = (0.0, 5.0, 15.0, 30.0, 60.0)

# A time t_k is on the step grid when |t_k / step - round(t_k / step)| is below this.
_GRID_TOLERANCE = 1e-6

# Step index of an empty slot (no step can have it: steps may be negative).
_EMPTY = np.iinfo(np.int64).min


class SkillError(ValueError):
    """Invalid skill-tracker configuration or input; the message says what was expected."""


def band_edges_for(horizon_s: float,
                   edges_s: Any = DEFAULT_BAND_EDGES_S) -> tuple[float, ...]:
    """``edges_s`` below ``horizon_s``, closed by the horizon: every band holds leads.

    ``band_edges_for(60.0)`` is ``(0, 5, 15, 30, 60)``, ``band_edges_for(10.0)`` is
    ``(0, 5, 10)``, ``band_edges_for(100.0)`` is ``(0, 5, 15, 30, 60, 100)``.
    """
    if isinstance(horizon_s, bool) or not isinstance(horizon_s, numbers.Real) or \
            not math.isfinite(horizon_s) or horizon_s <= 0:
        raise SkillError(f"horizon_s = {horizon_s!r}: expected a finite number > 0 [s]")
    below = [float(e) for e in edges_s if e < horizon_s]
    return (*below, float(horizon_s))


class SkillTracker:
    """Skill per lead-time band of the forecasts made one horizon ago (module docstring).

    Parameters
    ----------
    step_s : float
        Forecast step [s] (the spacing of the steps t_k and of the forecast samples).
    n_intervals : int
        N, intervals of each forecast (N + 1 samples, element 0 at the present).
    band_edges_s : sequence of float, optional
        Increasing lead-time edges [s]; band b covers ``edges[b] <= lead < edges[b + 1]``, the
        last band includes its upper edge; leads outside every band are not scored.
    window : int, optional
        Number of most recently scored forecasts pooled in :meth:`skill` (default N + 1: the
        forecasts made over one horizon).
    """

    def __init__(self, step_s: float, n_intervals: int,
                 band_edges_s: Any = DEFAULT_BAND_EDGES_S, window: int | None = None) -> None:
        if isinstance(step_s, bool) or not isinstance(step_s, numbers.Real) or \
                not math.isfinite(step_s) or step_s <= 0:
            raise SkillError(f"step_s = {step_s!r}: expected a finite number > 0 [s]")
        if isinstance(n_intervals, bool) or not isinstance(n_intervals, numbers.Integral) or \
                n_intervals < 1:
            raise SkillError(f"n_intervals = {n_intervals!r}: expected an integer >= 1")
        edges = np.asarray(band_edges_s, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or not np.all(np.isfinite(edges)) or \
                edges[0] < 0 or np.any(np.diff(edges) <= 0):
            raise SkillError(f"band_edges_s = {band_edges_s!r}: expected at least 2 finite, "
                             "strictly increasing lead times >= 0 [s]")
        n = int(n_intervals)
        if window is None:
            window = n + 1
        if isinstance(window, bool) or not isinstance(window, numbers.Integral) or window < 1:
            raise SkillError(f"window = {window!r}: expected an integer >= 1 (forecasts)")
        self._step = float(step_s)
        self._n = n
        self._edges = tuple(float(e) for e in edges)
        leads = self._step * np.arange(n + 1)
        band = np.searchsorted(edges, leads, side="right") - 1
        band[np.isclose(leads, edges[-1], rtol=1e-12, atol=0.0)] = edges.size - 2
        band[(leads < edges[0]) | (band > edges.size - 2)] = edges.size - 1
        self._band_of_lead = band
        self._n_bands = edges.size - 1
        self._forecasts = np.zeros((n + 1, n + 1))
        self._forecast_step = np.full(n + 1, _EMPTY, dtype=np.int64)
        self._truths = np.zeros(n + 1)
        self._truth_step = np.full(n + 1, _EMPTY, dtype=np.int64)
        self._window = int(window)
        self._sse = np.zeros((self._window, self._n_bands))
        self._sst = np.zeros((self._window, self._n_bands))
        self._scored = 0
        self._last_step: int | None = None

    # ---- properties -----------------------------------------------------------------------
    @property
    def band_edges_s(self) -> tuple[float, ...]:
        """Lead-time band edges [s]."""
        return self._edges

    @property
    def labels(self) -> tuple[str, ...]:
        """One label per band, e.g. ``"0-5 s"``."""
        pairs = zip(self._edges[:-1], self._edges[1:], strict=True)
        return tuple(f"{lo:g}-{hi:g} s" for lo, hi in pairs)

    @property
    def n_scored(self) -> int:
        """Forecasts scored so far (all of them, not only those in the window)."""
        return self._scored

    @property
    def n_pooled(self) -> int:
        """Scored forecasts pooled in :meth:`skill` (at most ``window``)."""
        return min(self._scored, self._window)

    # ---- feeding --------------------------------------------------------------------------
    def update(self, t_k: float, forecast: Any, truth: float | None = None) -> bool:
        """Take the forecast made at ``t_k`` and the value measured at ``t_k``.

        Parameters
        ----------
        t_k : float
            The present [s], on the step grid (a multiple of ``step_s``), later than the
            previous call's; skipped steps are allowed (forecasts whose truth has a gap are
            never scored).
        forecast : array_like
            (N + 1,) forecast made at ``t_k`` [N m].
        truth : float, optional
            d(t_k) as measured [N m]; default ``forecast[0]`` (a forecast's element 0 is the
            measured present value).

        Returns
        -------
        bool
            Whether the forecast made at ``t_k - N step_s`` was scored now.
        """
        k = self._step_index(t_k)
        values = np.asarray(forecast, dtype=float)
        if values.shape != (self._n + 1,) or not np.all(np.isfinite(values)):
            raise SkillError(f"forecast at t_k = {t_k!r} s has shape {values.shape}: expected "
                             f"{self._n + 1} finite values")
        measured = float(values[0] if truth is None else truth)
        if not math.isfinite(measured):
            raise SkillError(f"truth at t_k = {t_k!r} s = {truth!r}: expected a finite value")
        slots = self._n + 1
        self._truths[k % slots] = measured
        self._truth_step[k % slots] = k
        scored = self._score(k - self._n)
        self._forecasts[k % slots] = values
        self._forecast_step[k % slots] = k
        self._last_step = k
        return scored

    def _step_index(self, t_k: Any) -> int:
        if isinstance(t_k, bool) or not isinstance(t_k, numbers.Real) or not math.isfinite(t_k):
            raise SkillError(f"t_k = {t_k!r}: expected a finite time [s]")
        ratio = float(t_k) / self._step
        k = round(ratio)
        if abs(ratio - k) > _GRID_TOLERANCE:
            raise SkillError(f"t_k = {t_k!r} s: expected a multiple of step_s = {self._step!r} s")
        if self._last_step is not None and k <= self._last_step:
            raise SkillError(f"t_k = {t_k!r} s: expected a time after the previous step "
                             f"({self._last_step * self._step!r} s)")
        return k

    def _score(self, k0: int) -> bool:
        slots = self._n + 1
        if self._forecast_step[k0 % slots] != k0:
            return False
        steps = np.arange(k0, k0 + slots)
        if np.any(self._truth_step[steps % slots] != steps):
            return False
        truth = self._truths[steps % slots]
        error = self._forecasts[k0 % slots] - truth
        n_bins = self._n_bands + 1
        row = self._scored % self._window
        self._sse[row] = np.bincount(self._band_of_lead, error * error, n_bins)[:-1]
        self._sst[row] = np.bincount(self._band_of_lead, truth * truth, n_bins)[:-1]
        self._scored += 1
        return True

    # ---- reading --------------------------------------------------------------------------
    def rmse(self) -> np.ndarray:
        """RMSE per band over the pooled forecasts [N m]; NaN before the first score."""
        return self._pooled()[0]

    def skill(self) -> np.ndarray:
        """``1 - RMSE / RMS(truth)`` per band over the pooled forecasts [-]; NaN before the
        first score or where the truth is all zero."""
        rmse, rms = self._pooled()
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(rms > 0, 1.0 - rmse / rms, np.nan)

    def summary(self) -> dict[str, float]:
        """Skill per band by label (``{"0-5 s": 0.93, ...}``), for a status message."""
        return dict(zip(self.labels, self.skill().tolist(), strict=True))

    def _pooled(self) -> tuple[np.ndarray, np.ndarray]:
        rows = self.n_pooled
        if rows == 0:
            nan = np.full(self._n_bands, np.nan)
            return nan, nan.copy()
        counts = np.bincount(self._band_of_lead, minlength=self._n_bands + 1)[:-1] * rows
        with np.errstate(divide="ignore", invalid="ignore"):
            mse = self._sse[:rows].sum(axis=0) / counts
            ms = self._sst[:rows].sum(axis=0) / counts
        return np.sqrt(mse), np.sqrt(ms)

    def __repr__(self) -> str:
        return (f"SkillTracker(step_s={self._step!r}, n_intervals={self._n}, "
                f"band_edges_s={self._edges!r}, window={self._window})")
