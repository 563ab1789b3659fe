"""The state and excitation estimator of the flap: what the MPC and the causal forecast are
given when the system runs from measurements (pure core; the node is in ``nodes/``).

One :class:`StateEstimator` takes the sensor samples of each MPC period (angle, perhaps
velocity, and the applied input, :class:`degwec_plant.sensors.Measurement`) and gives the
estimate at the period's end: the flap state ``[theta, delta, z1, z2, z3]``, the excitation
torque d, and their standard deviations.  Inside is the Kalman filter of
:mod:`.kalman` on the controller's model augmented with an excitation model
(:mod:`.excitation_models`), run over a period as one compiled kernel.

Excitation models (``model``):

``ho`` (default)
    A bank of ``resonators`` lightly damped resonators spread over the band of a design sea
    state (``design_Hs_m``, ``design_Tp_s``; the paper's by default), each with the share of
    the design torque spectrum that falls into its part of the band: the filter's prior of
    how the excitation moves.
``rw``
    The excitation as a random walk (``rw_sigma``).

Health: the normalised innovation squared (NIS) of the updates is averaged over the last
``divergence_window_s``; a mean above ``divergence_nis`` (it is 1 for a consistent filter)
is a divergence.  The filter then starts again from the latest measurement, and the
estimate is marked not valid until ``settle_s`` later (the MPC falls back meanwhile).

Public API
----------
EstimatorConfig, EstimatorError, ESTIMATORS, MODELS
Estimate
    One estimate: time, state, excitation, their standard deviations, validity.
StateEstimator
    ``start(measurement)``, ``period(k, measurements)``, ``estimate``, ``history``,
    counters; ``excitation_source()`` for the causal forecast.
EstimatedExcitation
    The excitation history as an excitation source (what the AR forecast fits on).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Sequence

import numpy as np

from degwec_estimator.excitation_models import (
    MODEL_NAMES,
    TORQUE_SCALE,
    ExcitationModel,
    harmonic_bank,
    random_walk,
)
from degwec_estimator.kalman import FlapKalmanFilter, from_triangle, period_kernel, triangle
from degwec_plant.compiled import BoundFunction, compiled
from degwec_plant.params import N_STATE, ModelParams
from degwec_plant.sea_schedule import sea_state_of, spectrum_parameters
from degwec_plant.seas import BretschneiderConfig, BretschneiderSea
from degwec_plant.sensors import Measurement, SensorConfig

__all__ = ["EstimatorConfig", "EstimatorError", "Estimate", "StateEstimator",
           "EstimatedExcitation", "ESTIMATORS", "MODELS", "design_model", "SAMPLE_TOLERANCE"]

#: The estimators a scenario can select: none (the full state, the paper's case) or the
#: Kalman filter.
ESTIMATORS = ("none", "kf")
#: The excitation models of the filter.
MODELS = MODEL_NAMES

#: Relative tolerance (of a sample interval) within which a time is a sample's time.
SAMPLE_TOLERANCE = 1e-6

_PAPER_SEA = sea_state_of(BretschneiderConfig().A_B, BretschneiderConfig().B_B)


class EstimatorError(ValueError):
    """An invalid estimator setting; the message names it, its value and what was expected."""


@dataclasses.dataclass(frozen=True)
class EstimatorConfig:
    """Settings of the estimator (the sensors' are :class:`~degwec_plant.sensors.SensorConfig`)."""

    model: str = "ho"
    """Excitation model: ``ho`` (bank of resonators) or ``rw`` (random walk)."""
    resonators: int = 16
    """``ho``: number of resonators."""
    damping: float = 0.02
    """``ho``: relative damping ζ of each resonator [-]."""
    omega_low_rad_s: float = 0.25
    """``ho``: lowest resonator frequency [rad/s]."""
    omega_high_rad_s: float = 2.2
    """``ho``: highest resonator frequency [rad/s]."""
    design_Hs_m: float = float(_PAPER_SEA[0])
    """``ho``: significant wave height of the design sea state [m] (the paper's)."""
    design_Tp_s: float = float(_PAPER_SEA[1])
    """``ho``: peak period of the design sea state [s] (the paper's)."""
    prior_scale: float = 0.5
    """``ho``: the excitation variance the filter assumes, as a fraction of the design sea's
    [-] (below 1 the filter trusts its model of the flap more than its prior of the sea:
    chosen by measurement, docs/experiments.md)."""
    rw_sigma: float = 1.0
    """``rw``: intensity of the random walk [TORQUE_SCALE N m / sqrt(s)]."""
    flap_noise: float = 1e-4
    """Intensity of an unmodelled torque on the flap [(TORQUE_SCALE N m)² s]."""
    divergence_window_s: float = 10.0
    """Window of the innovation test [s]."""
    divergence_nis: float = 25.0
    """Mean NIS per measured value over the window above which the filter has diverged."""
    settle_s: float = 5.0
    """After a restart the estimate is not valid for this long [s]."""

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise EstimatorError(f"estimator model {self.model!r}: expected one of "
                                 f"{', '.join(MODELS)}")
        if isinstance(self.resonators, bool) or not isinstance(self.resonators, int) \
                or not 1 <= self.resonators <= 64:
            raise EstimatorError(f"resonators = {self.resonators!r}: expected an integer "
                                 "in 1..64")
        for name in ("damping", "omega_low_rad_s", "omega_high_rad_s", "design_Hs_m",
                     "design_Tp_s", "prior_scale", "rw_sigma", "divergence_window_s",
                     "divergence_nis"):
            value = getattr(self, name)
            if not (_finite(value) and value > 0):
                raise EstimatorError(f"{name} = {value!r}: expected a finite number > 0")
        for name in ("flap_noise", "settle_s"):
            value = getattr(self, name)
            if not (_finite(value) and value >= 0):
                raise EstimatorError(f"{name} = {value!r}: expected a finite number >= 0")
        if self.omega_high_rad_s <= self.omega_low_rad_s:
            raise EstimatorError(f"omega_high_rad_s = {self.omega_high_rad_s!r}: expected a "
                                 f"frequency above omega_low_rad_s ({self.omega_low_rad_s!r})")

    def label(self) -> str:
        if self.model == "rw":
            return "Kalman filter, random-walk excitation"
        return f"Kalman filter, {self.resonators} resonators"


def design_model(config: EstimatorConfig, params: ModelParams) -> ExcitationModel:
    """The excitation model of a configuration (for ``ho``: the bank shaped by the design
    sea's torque spectrum, :func:`degwec_plant.seas.excitation_coefficient` times the
    Bretschneider spectrum)."""
    if config.model == "rw":
        return random_walk(config.rw_sigma)
    n = config.resonators
    lo, hi = config.omega_low_rad_s, config.omega_high_rad_s
    omegas = np.geomspace(lo, hi, n) if n > 1 else np.array([math.sqrt(lo * hi)])
    # each resonator stands for the band between the geometric midpoints around it
    mids = np.sqrt(omegas[1:] * omegas[:-1])
    edges = np.concatenate([[lo * lo / mids[0] if n > 1 else lo], mids,
                            [hi * hi / mids[-1] if n > 1 else hi]])
    A_B, B_B = spectrum_parameters(config.design_Hs_m, config.design_Tp_s)
    sea = BretschneiderSea(dataclasses.replace(BretschneiderConfig(), A_B=float(A_B),
                                               B_B=float(B_B)), params)
    grid = np.linspace(0.02, 2.0 * hi, 4000)
    psd = sea.torque_spectrum(grid) / TORQUE_SCALE ** 2
    variance = np.array([np.trapezoid(psd[(grid >= a) & (grid < b)],
                                      grid[(grid >= a) & (grid < b)])
                         for a, b in zip(edges[:-1], edges[1:], strict=True)])
    # the variance the filter assumes: a fraction of the design sea's (measured, see
    # EstimatorConfig.prior_scale); no resonator without any
    variance = config.prior_scale * np.maximum(variance, 1e-4 * variance.max())
    sigmas = np.sqrt(variance * 4.0 * config.damping * omegas ** 3)
    return harmonic_bank(omegas, config.damping, sigmas)


class Estimate(NamedTuple):
    """The estimate at one instant."""

    t: float
    """Time [s]."""
    x: np.ndarray
    """``[theta, delta, z1, z2, z3]``."""
    x_std: np.ndarray
    """Their standard deviations."""
    d: float
    """Excitation torque [N m]."""
    d_std: float
    """Its standard deviation [N m]."""
    valid: bool
    """False while the filter settles after a start or a restart."""


class StateEstimator:
    """The filter over MPC periods (see the module docstring).

    Parameters
    ----------
    params : ModelParams
        The controller's model.
    config : EstimatorConfig
    sensors : SensorConfig
        The sensors as their data sheet gives them: rate and noise (the filter's R).
    step_s : float
        MPC step [s]; a period holds ``sensors.samples_per_step(step_s)`` samples.
    compile_kernel : bool
        Compile the period kernel to C (default); False: CasADi's virtual machine.
    """

    def __init__(self, params: ModelParams, config: EstimatorConfig, sensors: SensorConfig,
                 step_s: float, *, compile_kernel: bool = True) -> None:
        self.params = params
        self.config = config
        self.sensors = sensors
        self.step_s = float(step_s)
        self.per_step = sensors.samples_per_step(step_s)
        self.h = self.step_s / self.per_step
        self.filter = FlapKalmanFilter(params, design_model(config, params), config.flap_noise)
        n = self.filter.n
        kernel = period_kernel(self.filter, self.per_step, self.h)
        self._kernel = compiled(kernel, "estimator") if compile_kernel else kernel
        m = self.per_step
        ntri = n * (n + 1) // 2
        self._in = [np.zeros(n), np.zeros(ntri), np.zeros((2, m), order="F"),
                    np.zeros((2, m), order="F"), np.zeros((2, m), order="F"),
                    np.zeros((2, m), order="F"), np.zeros((n, m), order="F")]
        self._in[6][:, :] = self.filter.noise_diagonal[:, None]
        self._out = [np.zeros((n, m), order="F"), np.zeros((ntri, m), order="F"),
                     *(np.zeros((1, m), order="F") for _ in range(4))]
        self._evaluate = BoundFunction(self._kernel, self._in, self._out)
        # where the diagonal and the excitation's covariance sit in the triangle (by columns)
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))
        rows, cols = rows[order], cols[order]
        self._diag = np.flatnonzero(rows == cols)
        self._tri_index = np.zeros((n, n), dtype=int)
        self._tri_index[rows, cols] = np.arange(rows.size)
        self._tri_index[cols, rows] = np.arange(rows.size)
        self._u_ramp = np.arange(m + 1, dtype=float)
        sigma_v = sensors.velocity_sigma_rad_s
        self._in[5][0, :] = max(sensors.angle_sigma_rad, 1e-12)
        self._in[5][1, :] = max(sigma_v, 1e-12) if sigma_v is not None else 1.0
        self._measures_velocity = sigma_v is not None
        window = max(1, int(round(config.divergence_window_s / self.h)))
        self._nis = np.zeros(window)
        self._dof = np.zeros(window)
        self._nis_at = 0
        self._settle_until = math.inf
        self.t = math.nan
        self.u = 0.0
        self._history = np.zeros((3, 4096))
        self._history_n = 0
        self.counters = {"samples": 0, "missing": 0, "restarts": 0, "updates": 0}
        self.last_restart: str = ""
        self.estimate: Estimate | None = None

    # --------------------------------------------------------------------------- start
    def start(self, t0: float, first: Measurement | None, u0: float = 0.0) -> Estimate:
        """Start at ``t0`` from the first measurement (None if it was lost: the filter
        starts from rest with the prior uncertainty)."""
        self.t = float(t0)
        self.u = float(u0) if first is None else first.u
        self._restart(first, reason="")
        e = self.estimate
        self._append_history(np.array([self.t]), np.array([e.d]), np.array([e.d_std ** 2]))
        return e

    def _restart(self, m: Measurement | None, reason: str) -> None:
        s = self.sensors
        x0 = np.zeros(N_STATE)
        theta_sigma = delta_sigma = None
        if m is not None and math.isfinite(m.theta):
            x0[0] = m.theta
            theta_sigma = max(s.angle_sigma_rad, 1e-9)
            if self._measures_velocity and math.isfinite(m.delta):
                x0[1] = m.delta
                delta_sigma = max(s.velocity_sigma_rad_s, 1e-9)
        self.filter.reset(x0, theta_sigma=theta_sigma, delta_sigma=delta_sigma)
        self._in[0][:] = self.filter.x
        self._in[1][:] = triangle(self.filter.P)
        self._nis[:] = 0.0
        self._dof[:] = 0.0
        self._settle_until = self.t + self.config.settle_s
        if reason:
            self.counters["restarts"] += 1
            self.last_restart = reason
        self._record_estimate()
        if reason and self._history_n:
            # the history's value at the restart is the restarted estimate's, so that the
            # excitation the forecast fits on is the one the estimate says (as the node
            # publishes it)
            self._history[1, self._history_n - 1] = self.estimate.d
            self._history[2, self._history_n - 1] = self.estimate.d_std ** 2

    # -------------------------------------------------------------------------- period
    def period(self, k: int, measurements: Sequence[Measurement], u_end: float) -> Estimate:
        """Process the samples of period k (from ``t`` to ``t + step_s``, the end included;
        any may be missing) and return the estimate at the period's end.  ``u_end``: the
        input at the end (the samples carry it too; it is what a lost last sample leaves
        unknown)."""
        m = self.per_step
        t_start = self.t
        slots: list[Measurement | None] = [None] * m
        for sample in measurements:
            j = int(round((sample.t - t_start) / self.h)) - 1
            if 0 <= j < m and abs(t_start + (j + 1) * self.h - sample.t) <= 1e-6 * self.h:
                slots[j] = sample
        u = np.empty(m + 1)
        u[0] = self.u
        u[m] = u_end
        if all(s is not None for s in slots):
            u[1:m] = [s.u for s in slots[:-1]]
        else:
            known = [0] + [j + 1 for j in range(m) if slots[j] is not None] + [m]
            values = [self.u] + [slots[j].u for j in range(m) if slots[j] is not None] \
                + [u_end]
            # the input is a ramp over the period: where a sample is lost, its line fills in
            u[:] = np.interp(self._u_ramp, known, values)
        y, w = self._in[3], self._in[4]
        for j, sample in enumerate(slots):
            if sample is None:
                y[:, j] = 0.0
                w[:, j] = 0.0
                self.counters["missing"] += 1
                continue
            self.counters["samples"] += 1
            y[0, j] = sample.theta
            w[0, j] = 1.0 if math.isfinite(sample.theta) else 0.0
            if self._measures_velocity and math.isfinite(sample.delta):
                y[1, j], w[1, j] = sample.delta, 1.0
            else:
                y[1, j], w[1, j] = 0.0, 0.0
            if w[0, j] == 0.0:
                y[0, j] = 0.0
        self._in[2][0, :] = u[:-1]
        self._in[2][1, :] = u[1:]
        self._evaluate()
        x_all, p_all, d, d_var, nis, dof = self._out
        # the state of the filter lives in the kernel's input buffers between periods
        self._in[0][:] = x_all[:, -1]
        self._in[1][:] = p_all[:, -1]
        self._append_history(t_start + self.h * np.arange(1, m + 1), d[0, :] * TORQUE_SCALE,
                             d_var[0, :] * TORQUE_SCALE ** 2)
        for j in range(m):
            self._nis[self._nis_at] = nis[0, j]
            self._dof[self._nis_at] = dof[0, j]
            self._nis_at = (self._nis_at + 1) % len(self._nis)
        self.counters["updates"] += int(np.count_nonzero(dof))
        self.t = t_start + self.step_s
        self.u = float(u_end)
        finite = bool(np.all(np.isfinite(self._in[0])))
        if not finite or self.mean_nis > self.config.divergence_nis:
            last = next((s for s in reversed(slots) if s is not None), None)
            reason = (f"mean NIS {self.mean_nis:.3g} over the last "
                      f"{self.config.divergence_window_s:g} s (limit "
                      f"{self.config.divergence_nis:g})" if finite
                      else "the state estimate is not finite")
            self._restart(last, reason=f"diverged at t = {self.t:g} s: {reason}")
            return self.estimate
        end = self.history[:, -1]
        self._record_estimate(float(end[1]), math.sqrt(max(float(end[2]), 0.0)))
        return self.estimate

    @property
    def mean_nis(self) -> float:
        """Mean NIS per measured value over the window (1 for a consistent filter)."""
        dof = float(self._dof.sum())
        return float(self._nis.sum()) / dof if dof > 0 else 0.0

    def _record_estimate(self, d: float | None = None, d_std: float | None = None) -> None:
        """The estimate at :attr:`t`; ``d``, ``d_std``: the kernel's excitation output at
        the period's end (so that the estimate and the history hold the same number)."""
        x = self._in[0][:N_STATE].copy()
        x_std = np.sqrt(np.maximum(self._in[1][self._diag[:N_STATE]], 0.0))
        valid = bool(self.t >= self._settle_until - 1e-9) and bool(np.all(np.isfinite(x)))
        if d is None:
            d, d_std = self.filter.excitation, self.filter.excitation_std
        self.estimate = Estimate(self.t, x, x_std, d, d_std, valid)

    @property
    def covariance(self) -> np.ndarray:
        """The filter's covariance now (``n`` x ``n``)."""
        return from_triangle(self._in[1].copy(), self.filter.n)

    @property
    def state(self) -> np.ndarray:
        """The filter's augmented state now."""
        return self._in[0].copy()

    # ------------------------------------------------------------------------- history
    def _append_history(self, t, d, var) -> None:
        n, m = self._history_n, len(t)
        if n + m > self._history.shape[1]:
            grown = np.zeros((3, 2 * (n + m)))
            grown[:, :n] = self._history[:, :n]
            self._history = grown
        self._history[0, n:n + m] = t
        self._history[1, n:n + m] = d
        self._history[2, n:n + m] = var
        self._history_n = n + m

    @property
    def history(self) -> np.ndarray:
        """``(3, N)``: time [s], excitation estimate [N m] and its variance [N² m²] of every
        sample processed (a view)."""
        return self._history[:, :self._history_n]

    def excitation_source(self) -> EstimatedExcitation:
        """The estimated excitation so far as an excitation source (grows as periods are
        processed)."""
        return EstimatedExcitation(self)


class EstimatedExcitation:
    """The estimator's excitation history as an excitation source: ``excitation(t)`` for
    times up to the last sample processed, linear between samples (what the causal AR
    forecast fits on).  A time within :data:`SAMPLE_TOLERANCE` of a sample interval of a
    sample's time gives exactly that sample's value (the AR grid's times, computed as
    ``t0 + k step - i dt``, may differ from the samples' in the last bits)."""

    def __init__(self, estimator: StateEstimator) -> None:
        self._estimator = estimator

    @property
    def t_start(self) -> float:
        history = self._estimator.history
        return float(history[0, 0]) if history.shape[1] else self._estimator.t

    @property
    def t_end(self) -> float:
        history = self._estimator.history
        return float(history[0, -1]) if history.shape[1] else self._estimator.t

    def excitation(self, t) -> np.ndarray:
        history = self._estimator.history
        times = np.asarray(t, dtype=float)
        if not history.shape[1]:
            return np.zeros_like(times)
        out = np.interp(times, history[0], history[1])
        # the nearest sample of each time, and its value where the time is that sample's
        right = np.minimum(np.searchsorted(history[0], times), history.shape[1] - 1)
        left = np.maximum(right - 1, 0)
        nearest = np.where(np.abs(history[0][right] - times)
                           <= np.abs(history[0][left] - times), right, left)
        hit = np.abs(history[0][nearest] - times) <= SAMPLE_TOLERANCE * self._estimator.h
        return np.where(hit, history[1][nearest], out)


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)
