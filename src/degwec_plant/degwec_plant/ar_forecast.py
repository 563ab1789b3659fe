"""Causal forecast of the excitation torque from its own past: a sliding-window AR model.

A real device knows the excitation torque only up to the present t_k.  This module predicts
it over the MPC horizon from past samples alone, in the manner of Fusco and Ringwood's
short-term wave forecasting for WEC control: an autoregressive model

    d(s_n) = sum_{i=1..p} a_i d(s_{n-i}),      s_n = s_0 + n dt_fit

fitted by least squares to the samples of a sliding window of past data on a decimated grid
(sampling interval ``dt_fit``), refitted on a fixed schedule, and iterated to predict.  The
model describes the sea at any phase of the grid, so the value at ``t_k + j step`` is the
i-step prediction (``i = ceil(j step / dt_fit)``) from the samples at the anchor
``s = t_k + j step - i dt_fit`` in ``(t_k - dt_fit, t_k]`` and at ``s - dt_fit, ...``: an exact
AR prediction at every point of the MPC grid, with no interpolation between AR-grid points
(a cubic interpolation at dt_fit = 1 s would lose 5 % of the signal: a quarter of this sea's
variance lies above 1 rad/s).

Rules that make a forecast a pure function of ``(source, config, t_start, t_k, step,
n_intervals)``, whatever was asked before (a restarted process, or a forecast requested
twice, gives the same bits):

* **What is read.**  The source is evaluated only at times ``<= t_k``: for the prediction at
  ``s, s - dt_fit, ..., s - (p - 1) dt_fit`` for each anchor s in ``(t_k - dt_fit, t_k]``
  (one anchor, s = t_k, when the MPC step is a multiple of dt_fit; two for 0.5 s steps and
  dt_fit = 1 s), for the fit at the grid of the refit time below.  Values are cached by
  time; the source's ``excitation`` is a pure function of each time (the
  :class:`~degwec_plant.excitation.ExcitationSource` contract), so the cache changes the cost,
  never a value.
* **Refit schedule.**  The model used at t_k is the one fitted at the refit time
  ``t_r = n R``, the largest integer multiple of the refit interval R with ``t_r <= t_k``
  (a fixed grid of absolute times, not "every so many calls").  Its data are the samples at
  ``t_r, t_r - dt_fit, ...`` back to ``max(t_start, t_r - window)``.
* **Fit.**  The ridge-regularised normal equations
  ``(X^T X + lambda I) a = X^T y``, ``lambda = ridge trace(X^T X) / p``, of the window's
  regression rows (normalised by the window's RMS), solved by Cholesky.  Chosen over
  ``numpy.linalg.lstsq`` (SVD): the ridge term, which the forecast needs anyway (below),
  bounds the condition number by about ``p / ridge``, so forming ``X^T X`` costs no accuracy
  that matters, keeps the factorisation defined on a rank-deficient window (a few pure
  harmonics) and makes the fit 10-20 times cheaper.  ``X^T X`` (from cumulative sums of the
  lag products) and the factorisation are computed with element-wise numpy, without BLAS or
  LAPACK: on a loaded machine OpenBLAS's thread pool turned the 0.1 ms products of a refit
  into stalls of 10-60 ms (measured), and the result now depends on neither the BLAS build
  nor its thread count.
* **Prediction.**  At each refit the map from the p samples of an anchor to its i-step
  predictions is built once (row i is ``e_0^T C^i``, C the model's companion matrix, each
  row from the previous one in O(p)); a forecast is then
  one row-wise product-and-sum of that map with the measured samples (no BLAS either: its
  rounding may depend on the memory layout).  Element 0 is the measured ``d(t_k)`` itself.
  The ridge term matters here: plain least squares on this smooth, nearly rank-deficient
  signal gives coefficients of 1e4 or more, and the iterated map then cancels digits
  (entries of 1e11: forecasts of 1e7 x RMS at 10 s); with the default ridge its entries
  stay below about 1e4.
* **Defaults** (order 48 on a 0.5 s grid, 300 s window, refit every 30 s, ridge 1e-10): from
  a study of skill per lead band over orders 8-96, windows 120-600 s, fit intervals
  0.5-1.5 s, ridges 1e-10-1e-6 and refit intervals 2-60 s on the Bretschneider sea (seeds
  1-3) and the published-record excerpt (``bench/study_ar_forecast.py``).  A coarser grid
  loses skill at every lead (a quarter of this sea's variance lies above 1 rad/s); the
  refit interval changes the skill by less than 0.01, so the cheaper 30 s.
* **Warm-up fallback.**  The model is fitted on the history there is: from
  ``max(t_start, t_r - window)`` to ``t_r``.  While that span is shorter than
  ``3 order dt_fit`` (too few regression rows for a fit), the forecast is the measured
  present value followed by zeros (the mean of a zero-mean sea: skill 0, never worse).

Public API
----------
ArConfig
    Frozen, validated settings: order, fit window, fit sampling interval, refit interval,
    ridge.
ArForecaster
    The forecaster on an excitation source: ``forecast(t_k, step_s, n_intervals)``.
ArModel
    One fitted model (coefficients, refit time, samples used).
ArForecastError
    Invalid configuration or request; the message names the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from degwec_plant.excitation import ExcitationSource, WaveError

__all__ = ["ArConfig", "ArForecastError", "ArForecaster", "ArModel", "MIN_FIT_ROWS_PER_ORDER"]

#: The model is used once the fit span holds at least this many x order AR-grid intervals.
MIN_FIT_ROWS_PER_ORDER = 3

# Relative tolerance when rounding a time onto a grid (t / interval close to an integer).
_GRID_TOLERANCE = 1e-9

# Forecast plans kept (one per refit time, step and horizon).
_PLANS_KEPT = 4


class ArForecastError(WaveError):
    """Invalid AR forecast configuration or request; the message says what was expected."""


def _check_real(name: str, value: Any, *, low: float, strict: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArForecastError(f"{name} = {value!r}: expected a real number")
    relation = ">" if strict else ">="
    if not math.isfinite(value) or (value <= low if strict else value < low):
        raise ArForecastError(f"{name} = {value!r}: expected a finite number {relation} "
                              f"{low:g}")


def _check_int(name: str, value: Any, *, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ArForecastError(f"{name} = {value!r}: expected an integer >= {low}")


def _check_time(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not math.isfinite(value):
        raise ArForecastError(f"{name} = {value!r}: expected a finite time [s]")
    return float(value)


@dataclasses.dataclass(frozen=True)
class ArConfig:
    """Settings of the AR forecaster (defaults: the study in the module docstring)."""

    order: int = 48
    """p, number of AR coefficients [-]."""
    window_s: float = 300.0
    """Length of the fit window of past data [s]."""
    fit_interval_s: float = 0.5
    """dt_fit, sampling interval of the AR grid [s]."""
    refit_interval_s: float = 30.0
    """R, the model is refitted at every integer multiple of R [s]."""
    ridge: float = 1e-10
    """Ridge term relative to the mean diagonal of ``X^T X`` [-], > 0."""

    def __post_init__(self) -> None:
        _check_int("order", self.order, low=1)
        _check_real("fit_interval_s", self.fit_interval_s, low=0.0, strict=True)
        _check_real("window_s", self.window_s, low=0.0, strict=True)
        _check_real("refit_interval_s", self.refit_interval_s, low=0.0, strict=True)
        _check_real("ridge", self.ridge, low=0.0, strict=True)
        if self.window_s < self.min_fit_span_s:
            raise ArForecastError(
                f"window_s = {self.window_s!r}: expected >= {self.min_fit_span_s:g} s = "
                f"{MIN_FIT_ROWS_PER_ORDER} x order x fit_interval_s (enough regression rows)")

    @property
    def min_fit_span_s(self) -> float:
        """Shortest span of history that is fitted; shorter gives the warm-up fallback [s]."""
        return MIN_FIT_ROWS_PER_ORDER * self.order * self.fit_interval_s

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> ArConfig:
        """Build a configuration from a mapping (e.g. parsed YAML); unknown keys are refused."""
        if not isinstance(data, Mapping):
            raise ArForecastError(f"AR forecast configuration = {data!r}: expected a mapping")
        names = [field.name for field in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ArForecastError(f"unknown AR forecast key(s) {unknown}: expected {names}")
        return cls(**dict(data))


@dataclasses.dataclass(frozen=True)
class ArModel:
    """One fitted AR model: ``d(s_n) = sum_i coefficients[i - 1] d(s_{n-i})``."""

    t_fit_s: float
    """Refit time t_r: the newest sample of the fit [s]."""
    coefficients: np.ndarray
    """a_1 .. a_p (lag 1 first); all zero in the warm-up fallback [-]."""
    n_samples: int
    """Samples of the fit window (0 in the warm-up fallback)."""

    @property
    def fallback(self) -> bool:
        """Whether this is the warm-up fallback (too little history to fit)."""
        return self.n_samples == 0


def _floor_on_grid(t: float, interval: float) -> int:
    """Largest integer n with ``n * interval <= t`` (robust to rounding of ``t / interval``)."""
    n = math.floor(t / interval)
    if (n + 1) * interval <= t:
        n += 1
    while n * interval > t:
        n -= 1
    return n


def _normal_equations(y: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """``X^T X`` and ``X^T t`` of the AR(p) regression rows of ``y``, without BLAS.

    Row n (n = p .. M-1) of X is ``y[n-1], ..., y[n-p]``, its target ``t_n = y[n]``.  Entry
    (i, i + d) of ``X^T X`` is a sum of the lag-d products ``y[k] y[k-d]`` over a range of k,
    taken as a difference of their cumulative sums: O(p M) element-wise work.
    """
    m = y.size
    products = np.zeros((p + 1, m))
    for d in range(p + 1):
        products[d, d:] = y[d:] * y[:m - d]
    csum = np.zeros((p + 1, m + 1))
    np.cumsum(products, axis=1, out=csum[:, 1:])
    i, j = np.triu_indices(p)
    # sum over k = p-1-i .. m-2-i of products[j - i, k]
    upper = csum[j - i, m - 1 - i] - csum[j - i, p - 1 - i]
    gram = np.empty((p, p))
    gram[i, j] = upper
    gram[j, i] = upper
    lags = np.arange(1, p + 1)
    rhs = csum[lags, m] - csum[lags, p]  # sum over k = p .. m-1 of y[k] y[k - 1 - i]
    return gram, rhs


def _cholesky_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``a x = b`` for a symmetric positive definite ``a`` by Cholesky, without LAPACK.

    Raises ArForecastError if ``a`` is not positive definite.
    """
    n = a.shape[0]
    rest = np.array(a, dtype=float)
    low = np.zeros_like(rest)
    for j in range(n):
        pivot = rest[j, j]
        if not pivot > 0.0:
            raise ArForecastError(f"pivot {j} = {pivot!r}: expected a positive definite matrix")
        column = rest[j:, j] / math.sqrt(pivot)
        low[j:, j] = column
        below = column[1:]
        rest[j + 1:, j + 1:] -= below[:, None] * below[None, :]
    x = np.array(b, dtype=float)
    for k in range(n):  # low z = b
        x[k] /= low[k, k]
        x[k + 1:] -= low[k + 1:, k] * x[k]
    for k in range(n - 1, -1, -1):  # low^T x = z
        x[k] /= low[k, k]
        x[:k] -= low[k, :k] * x[k]
    return x


@dataclasses.dataclass(frozen=True)
class _Plan:
    """The forecast as a function of the samples, for one model, step and horizon."""

    weights: np.ndarray
    """(N + 1, p): row j maps the p samples of lead j's anchor (newest first) to d(t_k + j
    step)."""
    anchor_of: np.ndarray
    """(N + 1,) index of lead j's anchor in ``sample_offsets``."""
    sample_offsets: np.ndarray
    """(anchors, p) sample times relative to t_k [s], all <= 0; row 0 is the anchor t_k."""


class ArForecaster:
    """Causal AR forecast of an excitation source over a horizon (rules: module docstring).

    Parameters
    ----------
    source : ExcitationSource
        The measured excitation (a sea, a record); read only at times <= the forecast time.
    config : ArConfig, optional
        Model settings (default: :class:`ArConfig` defaults).
    t_start_s : float, optional
        First time the device has seen [s]: no sample before it is read.  Default: the
        source's ``t_start`` when finite (a record), else 0 (the start of a run on a sea).
    """

    def __init__(self, source: ExcitationSource, config: ArConfig | None = None,
                 t_start_s: float | None = None) -> None:
        if not callable(getattr(source, "excitation", None)) or not hasattr(source, "t_end"):
            raise ArForecastError(f"source = {source!r}: expected an ExcitationSource "
                                  "(excitation(t) and t_end)")
        if config is None:
            config = ArConfig()
        if not isinstance(config, ArConfig):
            raise ArForecastError(f"config = {config!r}: expected an ArConfig")
        source_start = float(getattr(source, "t_start", -math.inf))
        if t_start_s is None:
            t_start_s = source_start if math.isfinite(source_start) else 0.0
        t_start_s = _check_time("t_start_s", t_start_s)
        if t_start_s < source_start:
            raise ArForecastError(f"t_start_s = {t_start_s!r}: expected >= the source's "
                                  f"t_start ({source_start!r} s)")
        self._source = source
        self._config = config
        self._t_start = t_start_s
        self._seen_t = np.empty(0)  # times read so far (increasing) [s]
        self._seen_d = np.empty(0)  # the source at those times [N m]
        self._model: ArModel | None = None
        self._plans: dict[tuple[float, float, int], _Plan] = {}
        self._layouts: dict[tuple[float, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def source(self) -> ExcitationSource:
        """The excitation source."""
        return self._source

    @property
    def config(self) -> ArConfig:
        """The model settings."""
        return self._config

    @property
    def t_start_s(self) -> float:
        """First time the device has seen [s]."""
        return self._t_start

    # ---- public ---------------------------------------------------------------------------
    def refit_time(self, t_k: float) -> float:
        """The refit time t_r of the model used at ``t_k``: the last multiple of R <= t_k [s]."""
        t_k = _check_time("t_k", t_k)
        interval = self._config.refit_interval_s
        return _floor_on_grid(t_k, interval) * interval

    def model(self, t_k: float) -> ArModel:
        """The AR model used for a forecast at ``t_k`` (fitted at :meth:`refit_time`)."""
        t_k = self._check_present(t_k)
        return self._model_at(self.refit_time(t_k))

    def forecast(self, t_k: float, step_s: float, n_intervals: int) -> np.ndarray:
        """Forecast ``d(t_k + j step_s)``, j = 0..N [N m], from samples at times <= t_k.

        Parameters
        ----------
        t_k : float
            The present [s], ``>= t_start_s`` and within the source.
        step_s : float
            Forecast step [s], > 0.
        n_intervals : int
            Number of intervals N >= 1.

        Returns
        -------
        numpy.ndarray
            (N + 1,) forecast torque [N m]; entry 0 is the measured ``d(t_k)``.
        """
        t_k = self._check_present(t_k)
        _check_real("step_s", step_s, low=0.0, strict=True)
        _check_int("n_intervals", n_intervals, low=1)
        step_s, n = float(step_s), int(n_intervals)
        t_r = self.refit_time(t_k)
        model = self._model_at(t_r)
        if model.fallback:
            out = np.zeros(n + 1)
            out[0] = self._read(np.array([t_k]))[0]
            return out
        plan = self._plan(model, step_s, n)
        samples = self._read((t_k + plan.sample_offsets).reshape(-1))
        samples = samples.reshape(plan.sample_offsets.shape)
        out = (plan.weights * samples[plan.anchor_of]).sum(axis=1)
        out[0] = samples[0, 0]
        return out

    def true_excitation(self, t: float) -> float:
        """The measured d(t) [N m] (what the wave node reports as the present excitation)."""
        t = _check_time("t", t)
        return float(self._read(np.array([t]))[0])

    # ---- internals ------------------------------------------------------------------------
    def _check_present(self, t_k: Any) -> float:
        t_k = _check_time("t_k", t_k)
        if t_k < self._t_start:
            raise ArForecastError(f"t_k = {t_k!r} s: expected >= t_start_s "
                                  f"({self._t_start!r} s), the first time the device has seen")
        return t_k

    def _read(self, times: np.ndarray) -> np.ndarray:
        """The source at ``times`` (all <= the present), evaluating only the unseen ones."""
        seen_t, seen_d = self._seen_t, self._seen_d
        if seen_t.size:
            at = np.minimum(np.searchsorted(seen_t, times), seen_t.size - 1)
            hit = seen_t[at] == times
            if hit.all():
                return seen_d[at]
        else:
            at, hit = np.zeros(times.size, dtype=int), np.zeros(times.size, dtype=bool)
        out = np.empty(times.size)
        out[hit] = seen_d[at[hit]]
        new_t = times[~hit]
        new_d = np.asarray(self._source.excitation(new_t), dtype=float).reshape(-1)
        out[~hit] = new_d
        order = np.argsort(new_t)
        new_t, new_d = new_t[order], new_d[order]
        if seen_t.size == 0 or new_t[0] > seen_t[-1]:
            self._seen_t = np.concatenate([seen_t, new_t])
            self._seen_d = np.concatenate([seen_d, new_d])
        else:
            merged = np.argsort(np.concatenate([seen_t, new_t]), kind="stable")
            self._seen_t = np.concatenate([seen_t, new_t])[merged]
            self._seen_d = np.concatenate([seen_d, new_d])[merged]
        return out

    def _model_at(self, t_r: float) -> ArModel:
        if self._model is not None and self._model.t_fit_s == t_r:
            return self._model
        cfg = self._config
        dt, p = cfg.fit_interval_s, cfg.order
        span = min(cfg.window_s, t_r - self._t_start)
        if span < cfg.min_fit_span_s:
            model = ArModel(t_fit_s=t_r, coefficients=np.zeros(p), n_samples=0)
        else:
            n_samples = _floor_on_grid(span, dt) + 1
            times = t_r - dt * np.arange(n_samples)[::-1]
            while times[0] < self._t_start:
                times = times[1:]
            model = ArModel(t_fit_s=t_r, coefficients=self._fit(self._read(times), t_r),
                            n_samples=int(times.size))
            self._forget_before(t_r - cfg.window_s - dt)
        self._model = model
        return model

    def _fit(self, y: np.ndarray, t_r: float) -> np.ndarray:
        """Least-squares AR coefficients (lag 1 first) of the samples ``y`` (oldest first)."""
        p = self._config.order
        scale = float(np.sqrt(np.mean(y * y)))
        if scale == 0.0:
            return np.zeros(p)
        gram, rhs = _normal_equations(y / scale, p)
        gram[np.diag_indices(p)] += self._config.ridge * float(np.trace(gram)) / p
        try:
            return _cholesky_solve(gram, rhs)
        except ArForecastError:
            raise ArForecastError(
                f"AR fit at t = {t_r!r} s: the normal equations are not positive definite "
                "(non-finite source values?): expected finite excitation samples") from None

    def _plan(self, model: ArModel, step_s: float, n: int) -> _Plan:
        """How the forecast at lead j follows from the samples (see :class:`_Plan`)."""
        key = (model.t_fit_s, step_s, n)
        cached = self._plans.get(key)
        if cached is not None:
            return cached
        leads, anchor_of, sample_offsets = self._layout(step_s, n)
        p = self._config.order
        # rows[i] expresses the i-step prediction d(s + i dt) in the samples d(s), d(s - dt),
        # ..., d(s - (p - 1) dt) of an anchor s: rows[i] = e_0^T C^i with C the companion
        # matrix of the model, so rows[i + 1][m] = rows[i][0] a[m] + rows[i][m + 1].
        n_ahead = int(leads.max())
        rows = np.zeros((n_ahead + 1, p))
        rows[0, 0] = 1.0
        a = model.coefficients
        for i in range(n_ahead):
            rows[i + 1, :-1] = rows[i, 1:]
            rows[i + 1] += rows[i, 0] * a
        weights = rows[leads]
        weights.setflags(write=False)
        plan = _Plan(weights=weights, anchor_of=anchor_of, sample_offsets=sample_offsets)
        if len(self._plans) >= _PLANS_KEPT:
            self._plans.pop(next(iter(self._plans)))
        self._plans[key] = plan
        return plan

    def _layout(self, step_s: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per lead j: its AR lead i and anchor; per anchor: its sample times - t_k [s].

        Lead j (tau = j step after t_k) is the i-step prediction from the anchor
        ``t_k + tau - i dt`` in ``(t_k - dt, t_k]``, ``i = ceil(tau / dt)``: every lead is an
        exact AR prediction from samples <= t_k, with no interpolation between grid points.
        """
        key = (step_s, n)
        cached = self._layouts.get(key)
        if cached is not None:
            return cached
        dt, p = self._config.fit_interval_s, self._config.order
        leads = np.empty(n + 1, dtype=int)
        anchor_of = np.empty(n + 1, dtype=int)
        anchors: dict[int, int] = {}
        offsets: list[float] = []
        for j in range(n + 1):
            tau = j * step_s
            i = max(0, math.ceil(tau / dt - _GRID_TOLERANCE))
            offset = min(0.0, tau - i * dt)
            slot = anchors.setdefault(round(offset / dt / _GRID_TOLERANCE), len(offsets))
            if slot == len(offsets):
                offsets.append(offset)
            leads[j], anchor_of[j] = i, slot
        sample_offsets = np.array(offsets)[:, None] - dt * np.arange(p)[None, :]
        for array in (leads, anchor_of, sample_offsets):
            array.setflags(write=False)
        if len(self._layouts) >= _PLANS_KEPT:
            self._layouts.pop(next(iter(self._layouts)))
        self._layouts[key] = (leads, anchor_of, sample_offsets)
        return leads, anchor_of, sample_offsets

    def _forget_before(self, t: float) -> None:
        keep = np.searchsorted(self._seen_t, t)
        self._seen_t, self._seen_d = self._seen_t[keep:], self._seen_d[keep:]

    def __repr__(self) -> str:
        return f"ArForecaster({self._source!r}, {self._config!r}, t_start_s={self._t_start!r})"
