"""The synthesised sea: the paper's Bretschneider model of the wave excitation torque.

The paper (section "Generation of the wave excitation profiles") models the excitation torque as
a superposition of ``n_f`` harmonics whose wave amplitudes follow a Bretschneider spectrum and
whose phases drift slowly so that the signal never becomes periodic::

    S_B(w) = A_B w^-5 exp(-B_B w^-4)                      [m^2 s / rad]
    w_i    = w_0 + i dw,  i = 0 .. n_f - 1                 [rad/s]
    A_i    = sqrt(2 S_B(w_i) dw_A)                         [m]
    d(t)   = scale * sum_i Gamma_F(w_i) A_i sin(w_i t + phi_i(t))   [N m]

Every quantity here is a pure function of its inputs: a :class:`BretschneiderSea` built from the
same configuration, parameters and seed gives the same torques in every process (bit-identical
with the same numpy build), at any time array, so that the plant and the forecaster can evaluate
the same sea independently.  A recorded sea is a :class:`~degwec_plant.wave_records.WaveRecord`;
both are an :class:`~degwec_plant.excitation.ExcitationSource`.

Public API
----------
BretschneiderConfig
    Frozen, validated spectral and phase-drift settings (paper defaults).
BretschneiderSea
    Seeded synthetic sea: ``excitation(t)``, spectra, harmonic tables.
ScheduledBretschneiderSea
    The same seeded sea whose spectrum follows a :class:`~degwec_plant.sea_schedule.SeaSchedule`
    (Hs and Tp changing over time): ``excitation(t)``, ``sea_state(t)``.
bretschneider_spectrum, excitation_coefficient
    The spectrum S_B(w) and the interpolated coefficient Gamma_F(w).
GAMMA_MODELS
    The names of the Gamma_F(w) models.

Choices that the paper leaves open (all configurable)
-----------------------------------------------------
The defaults reproduce the data generator behind the published wave records (the public
example's ``FBMStochasticWave``; see docs/model.md), which the paper summarises as "50
harmonics with a base frequency of 0.1 Hz, A_B = 0.0032, B_B = 0.1054":

* The base frequency is the dominant-period parameter ``1 / T_wave`` = 0.1 Hz of that
  generator: its A_B = 262.9 H^2 / T^4 and B_B = 1054 / T^4 with H = 0.35 m, T = 10 s give the
  paper's values, and its 50 harmonics are spaced evenly from ``w_0 = 0.05`` rad/s to
  ``3 * 2 pi / T`` = 1.885 rad/s (``dw`` = 0.03745 rad/s, the 0.006 Hz line spacing visible
  in the records' spectra).
* ``A_i = sqrt(2 S_B(w_i) dw_A)`` with the amplitude increment ``dw_A`` =
  ``amplitude_delta_omega_rad_s`` = pi / 20 rad/s of that generator (not the line spacing);
  set it to 0 to use ``dw_A = dw``, the textbook discretisation (a sea with about half the
  torque).  With the defaults the torque's standard deviation is 1.56e6 N m, as in the
  records (1.57e6 N m).
* Gamma_F(w): ``gamma_model = "linear_fit"`` (default, as that generator) uses the least-squares
  straight line through the parameter table, also beyond its end at 1 rad/s;
  ``"table"`` interpolates linearly in the table and holds the end values outside it.
* The dominant frequency w_f is the w_i with the largest A_i (0.54 rad/s for the defaults).
* The phase drift is ``phi_i(t) = phi_i0 + sum_j a sin(nu_ij t + psi_ij)`` with ``J`` slow terms
  per harmonic: ``phi_i0`` and ``psi_ij`` uniform in [0, 2 pi), the periods ``2 pi / nu_ij``
  uniform in ``[phase_drift_period_min_s, phase_drift_period_max_s]``, and a common amplitude
  ``a = phase_drift_rad`` (the published generator uses fractional Brownian motion instead; a
  deterministic drift keeps every process able to evaluate the same sea at any time).
  Phase modulation moves no power between harmonics on average, so the variance of d stays
  ``sum_i (scale Gamma_F(w_i) A_i)^2 / 2``; it only broadens each spectral line (RMS
  instantaneous frequency deviation ``a sqrt(J/2) nu_rms``, about 0.016 rad/s with the
  defaults, less than half the line spacing).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from degwec_plant.excitation import WaveError, as_times, check_int, readonly
from degwec_plant.params import ModelParams, default_params
from degwec_plant.sea_config import GAMMA_MODELS, BretschneiderConfig
from degwec_plant.sea_schedule import SeaSchedule, peak_period_range, sea_state_of

__all__ = [
    "GAMMA_MODELS",
    "BretschneiderConfig",
    "BretschneiderSea",
    "ScheduledBretschneiderSea",
    "bretschneider_spectrum",
    "excitation_coefficient",
]

# Number of (time sample x harmonic x drift term) products evaluated at once; bounds memory.
_EVAL_BLOCK_ELEMENTS = 1 << 20


def bretschneider_spectrum(omega_rad_s: Any, A_B: float, B_B: float) -> np.ndarray:
    """Bretschneider wave-elevation spectrum ``S_B(w) = A_B w^-5 exp(-B_B w^-4)``.

    Parameters
    ----------
    omega_rad_s : array_like
        Angular frequencies w [rad/s].  Values ``<= 0`` give 0 (the limit for w -> 0+).
    A_B : float
        Spectral scale A_B [m^2 rad^4 / s^4].
    B_B : float
        Spectral shape B_B [rad^4 / s^4].

    Returns
    -------
    numpy.ndarray
        One-sided spectral density S_B(w) [m^2 s / rad], same shape as ``omega_rad_s``.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    out = np.zeros_like(w)
    pos = w > 0
    wp = w[pos]
    out[pos] = A_B * wp ** -5 * np.exp(-B_B * wp ** -4)
    return out




def excitation_coefficient(params: ModelParams, omega_rad_s: Any,
                           model: str = "table") -> np.ndarray:
    """Excitation coefficient Gamma_F(w) from the table of ``params``.

    ``model="table"``: linear interpolation in ``params.gamma_omega`` / ``params.gamma_values``;
    outside the table the first or last value is held constant (no extrapolation).
    ``model="linear_fit"``: the least-squares straight line through the table, everywhere
    (what the published wave generator uses; the table is nearly linear).

    Parameters
    ----------
    params : ModelParams
        Model parameters holding the table.
    omega_rad_s : array_like
        Angular frequencies w [rad/s].
    model : {"table", "linear_fit"}

    Returns
    -------
    numpy.ndarray
        Gamma_F(w) [N m / m], same shape as ``omega_rad_s``.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    if model == "linear_fit":
        slope, intercept = np.polyfit(params.gamma_omega, params.gamma_values, 1)
        return slope * w + intercept
    if model != "table":
        raise WaveError(f"gamma model = {model!r}: expected one of {list(GAMMA_MODELS)}")
    return np.interp(w, params.gamma_omega, params.gamma_values)


class BretschneiderSea:
    """Seeded synthetic sea: the excitation torque of the paper's Bretschneider model.

    The random draws (in this order: initial phases ``phi_i0``, drift phases ``psi_ij``, drift
    periods) come from ``numpy.random.default_rng(seed)``; the torque is then a deterministic
    function of time.

    Parameters
    ----------
    config : BretschneiderConfig, optional
        Spectrum and drift settings (default: paper defaults).
    params : ModelParams, optional
        Model parameters holding the Gamma_F table (default: the packaged parameters).
    seed : int, optional
        Non-negative seed; equal seeds give equal seas, different seeds different ones.
    """

    t_start: float = -math.inf
    """No start time: the sea can be evaluated at any time [s]."""
    t_end: float = math.inf
    """No end time [s]."""

    def __init__(self, config: BretschneiderConfig | None = None,
                 params: ModelParams | None = None, seed: int = 0) -> None:
        if config is None:
            config = BretschneiderConfig()
        if not isinstance(config, BretschneiderConfig):
            raise WaveError(f"config = {config!r}: expected a BretschneiderConfig")
        check_int("seed", seed, low=0)
        self._config = config
        self._params = default_params() if params is None else params
        self._seed = int(seed)

        cfg = config
        omegas = cfg.omegas_rad_s
        amplitudes = np.sqrt(2.0 * bretschneider_spectrum(omegas, cfg.A_B, cfg.B_B)
                             * cfg.amplitude_increment_rad_s)
        gammas = excitation_coefficient(self._params, omegas, cfg.gamma_model)
        rng = np.random.default_rng(self._seed)
        n, j = cfg.n_frequencies, cfg.phase_drift_terms
        phi0 = rng.uniform(0.0, 2.0 * math.pi, size=n)
        psi = rng.uniform(0.0, 2.0 * math.pi, size=(n, j))
        periods = rng.uniform(cfg.phase_drift_period_min_s, cfg.phase_drift_period_max_s,
                              size=(n, j))

        self._omegas = readonly(omegas)
        self._amplitudes = readonly(amplitudes)
        self._gammas = readonly(gammas)
        self._torque_amplitudes = readonly(cfg.scale * gammas * amplitudes)
        self._phi0 = readonly(phi0)
        self._drift_phase = readonly(psi)
        self._drift_rate = readonly(2.0 * math.pi / periods)

    # ---- harmonic tables -----------------------------------------------------------------
    @property
    def config(self) -> BretschneiderConfig:
        """The configuration this sea was built from."""
        return self._config

    @property
    def params(self) -> ModelParams:
        """The model parameters providing Gamma_F."""
        return self._params

    @property
    def seed(self) -> int:
        """The seed of the random phases."""
        return self._seed

    @property
    def omegas(self) -> np.ndarray:
        """Harmonic frequencies w_i (n_f,) [rad/s], read-only."""
        return self._omegas

    @property
    def amplitudes(self) -> np.ndarray:
        """Wave amplitudes ``A_i = sqrt(2 S_B(w_i) dw_A)`` (n_f,) [m], read-only."""
        return self._amplitudes

    @property
    def excitation_coefficients(self) -> np.ndarray:
        """Gamma_F(w_i) (n_f,) [N m / m], read-only."""
        return self._gammas

    @property
    def torque_amplitudes(self) -> np.ndarray:
        """Torque amplitudes ``scale Gamma_F(w_i) A_i`` (n_f,) [N m], read-only."""
        return self._torque_amplitudes

    @property
    def initial_phases(self) -> np.ndarray:
        """Constant part phi_i0 of the phases (n_f,) [rad], read-only."""
        return self._phi0

    @property
    def drift_phases(self) -> np.ndarray:
        """Phases psi_ij of the phase-drift terms (n_f, J) [rad], read-only."""
        return self._drift_phase

    @property
    def drift_periods_s(self) -> np.ndarray:
        """Periods ``2 pi / nu_ij`` of the phase-drift terms (n_f, J) [s]."""
        return 2.0 * math.pi / self._drift_rate

    @property
    def dominant_frequency_rad_s(self) -> float:
        """Dominant frequency w_f: the w_i with the largest A_i [rad/s]."""
        return float(self._omegas[int(np.argmax(self._amplitudes))])

    @property
    def dominant_frequency_hz(self) -> float:
        """Dominant frequency w_f / (2 pi) [Hz]."""
        return self.dominant_frequency_rad_s / (2.0 * math.pi)

    @property
    def variance_Nm2(self) -> float:
        """Long-run variance of d: ``sum_i (scale Gamma_F(w_i) A_i)^2 / 2`` [N^2 m^2]."""
        return float(0.5 * np.sum(self._torque_amplitudes ** 2))

    @property
    def rms_Nm(self) -> float:
        """Long-run RMS (= standard deviation, d has zero mean) of d [N m]."""
        return math.sqrt(self.variance_Nm2)

    def sea_state(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(Hs, Tp)`` [m, s] of the spectrum at times ``t`` [s]: constant for this sea
        (:func:`degwec_plant.sea_schedule.sea_state_of` of the configuration's A_B, B_B)."""
        arr = as_times(t)
        hs, tp = sea_state_of(self._config.A_B, self._config.B_B)
        return np.full(arr.shape, hs), np.full(arr.shape, tp)

    # ---- spectra --------------------------------------------------------------------------
    def spectrum(self, omega_rad_s: Any) -> np.ndarray:
        """Wave-elevation spectrum S_B(w) [m^2 s / rad] at angular frequencies w [rad/s]."""
        return bretschneider_spectrum(omega_rad_s, self._config.A_B, self._config.B_B)

    def torque_spectrum(self, omega_rad_s: Any) -> np.ndarray:
        """One-sided PSD of d, ``scale^2 Gamma_F(w)^2 S_B(w) dw_A / dw`` [N^2 m^2 s / rad].

        Integrated over a band of w it gives the torque variance that the harmonics inside the
        band carry (to the accuracy of the midpoint rule with step dw).  The factor
        ``dw_A / dw`` is 1 for the textbook discretisation.
        """
        cfg = self._config
        gamma = excitation_coefficient(self._params, omega_rad_s, cfg.gamma_model)
        ratio = cfg.amplitude_increment_rad_s / cfg.delta_omega_rad_s
        return cfg.scale ** 2 * gamma ** 2 * self.spectrum(omega_rad_s) * ratio

    # ---- time domain ----------------------------------------------------------------------
    def phases(self, t: Any) -> np.ndarray:
        """Phases ``phi_i(t)`` [rad] at times ``t`` [s]; shape ``np.shape(t) + (n_f,)``."""
        arr = as_times(t)
        flat = arr.reshape(-1)
        out = np.empty((flat.size, self._omegas.size))
        for lo, hi in self._blocks(flat.size):
            out[lo:hi] = self._phases_flat(flat[lo:hi])
        return out.reshape(arr.shape + (self._omegas.size,))

    def excitation(self, t: Any) -> np.ndarray:
        """Excitation torque d(t) [N m] at times ``t`` [s] (any shape, vectorised).

        Parameters
        ----------
        t : array_like
            Times [s]; any finite value is allowed (the sea has no start or end).

        Returns
        -------
        numpy.ndarray
            d(t) [N m], same shape as ``t`` (0-d for a scalar).
        """
        arr = as_times(t)
        flat = arr.reshape(-1)
        out = np.empty(flat.size)
        for lo, hi in self._blocks(flat.size):
            tb = flat[lo:hi]
            arg = tb[:, None] * self._omegas[None, :] + self._phases_flat(tb)
            # A row-wise sum, not a matrix-vector product: BLAS rounds a row differently
            # depending on how many rows it gets, and d(t) must not depend on which other
            # times it is evaluated with (the forecast cache relies on it).
            out[lo:hi] = (np.sin(arg) * self._torques_flat(tb)).sum(axis=1)
        return out.reshape(arr.shape)

    def _torques_flat(self, tb: np.ndarray) -> np.ndarray:
        """Torque amplitudes at the times ``tb``: constant here, ``(n_f,)``; a sea whose
        state changes returns ``(len(tb), n_f)``, each row from its own time only."""
        return self._torque_amplitudes

    def _phases_flat(self, tb: np.ndarray) -> np.ndarray:
        drift = np.sin(tb[:, None, None] * self._drift_rate[None] + self._drift_phase[None])
        return self._phi0[None, :] + self._config.phase_drift_rad * drift.sum(axis=-1)

    #: (time x harmonic) arrays that one evaluation block holds besides the drift terms.
    _ARRAYS_PER_SAMPLE = 1

    def _blocks(self, n: int):
        per_sample = self._omegas.size * (self._ARRAYS_PER_SAMPLE
                                          + self._config.phase_drift_terms)
        block = max(1, _EVAL_BLOCK_ELEMENTS // per_sample)
        for lo in range(0, n, block):
            yield lo, min(n, lo + block)

    def __repr__(self) -> str:
        return f"BretschneiderSea(config={self._config!r}, seed={self._seed})"



class ScheduledBretschneiderSea(BretschneiderSea):
    """The seeded Bretschneider sea with a spectrum that follows a schedule of sea states.

    Frequencies, initial phases and phase drift are those of :class:`BretschneiderSea` with the
    same configuration and seed; the amplitudes follow the schedule's state (Hs(t), Tp(t)):
    ``A_i(t) = sqrt(2 S_B(w_i; A_B(t), B_B(t)) dw_A)`` with ``(A_B, B_B)`` of
    :func:`degwec_plant.sea_schedule.spectrum_parameters`, so::

        d(t) = scale * sum_i Gamma_F(w_i) A_i(t) sin(w_i t + phi_i(t))

    The schedule is continuous in time, so d is too (no step where the state changes).  The
    configuration's ``A_B`` and ``B_B`` are not used.  The long-run statistics of the base
    class (``amplitudes``, ``torque_amplitudes``, ``variance_Nm2``, ``rms_Nm``, ``spectrum``,
    the dominant frequency) are averages over the schedule's span (first to last point): the
    amplitudes the RMS over time, the spectrum the mean over time.

    Parameters
    ----------
    schedule : SeaSchedule
        The sea states; its peak periods must lie in the range the configuration's harmonics
        represent (:func:`degwec_plant.sea_schedule.peak_period_range`).
    config, params, seed
        As for :class:`BretschneiderSea`.
    """

    # Samples per schedule segment of the averages over the schedule's span.
    _MEAN_SAMPLES = 64

    def __init__(self, schedule, config: BretschneiderConfig | None = None,
                 params: ModelParams | None = None, seed: int = 0) -> None:
        if not isinstance(schedule, SeaSchedule):
            raise WaveError(f"schedule = {schedule!r}: expected a SeaSchedule")
        super().__init__(config, params, seed)
        tp_range = peak_period_range(self._config)
        if tuple(schedule.tp_range_s) != tp_range:
            schedule = SeaSchedule(schedule.points, schedule.description, schedule.source,
                                   tp_range_s=tp_range)
        self._schedule = schedule
        cfg = self._config
        omegas = self._omegas
        self._w_pow5 = readonly(omegas ** -5)
        self._w_pow4 = readonly(omegas ** -4)
        self._amp_factor = readonly(cfg.scale * self._gammas)
        # Averages over the schedule's span (the properties of the base class read them).
        t = self._mean_times()
        amps = self._amplitudes_flat(t)
        weights = self._mean_weights(t)
        self._amplitudes = readonly(np.sqrt(weights @ amps ** 2))
        self._torque_amplitudes = readonly(cfg.scale * self._gammas * self._amplitudes)
        self._mean_state = (t, weights)

    @property
    def schedule(self):
        """The :class:`~degwec_plant.sea_schedule.SeaSchedule` of this sea."""
        return self._schedule

    def sea_state(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(Hs, Tp)`` [m, s] of the sea at times ``t`` [s] (the schedule's state)."""
        return self._schedule.state(t)

    def amplitudes_at(self, t: Any) -> np.ndarray:
        """Wave amplitudes ``A_i(t)`` [m]; shape ``np.shape(t) + (n_f,)``."""
        arr = as_times(t)
        return self._amplitudes_flat(arr.reshape(-1)).reshape(arr.shape + (self._omegas.size,))

    def spectrum(self, omega_rad_s: Any) -> np.ndarray:
        """Time-mean wave-elevation spectrum over the schedule's span [m^2 s / rad]."""
        t, weights = self._mean_state
        A_B, B_B = self._schedule.spectrum_parameters(t)
        w = np.asarray(omega_rad_s, dtype=float)
        out = np.zeros(w.shape)
        for a, b, weight in zip(A_B, B_B, weights, strict=True):
            out += weight * bretschneider_spectrum(w, float(a), float(b))
        return out

    def _torques_flat(self, tb: np.ndarray) -> np.ndarray:
        # the schedule's amplitudes at each time: d(t) of :meth:`excitation` (inherited) is
        # still computed from its own time only
        return self._amp_factor * self._amplitudes_flat(tb)

    def _amplitudes_flat(self, tb: np.ndarray) -> np.ndarray:
        # spectrum_parameters of the schedule's state, inline (times already checked)
        sched = self._schedule
        hs = np.interp(tb, sched.times_s, sched.hs_m)
        B_B = 1.25 * (2.0 * math.pi / np.interp(tb, sched.times_s, sched.tp_s)) ** 4
        A_B = hs ** 2 * B_B / 4.0
        S = A_B[:, None] * self._w_pow5[None, :] * np.exp(-B_B[:, None] * self._w_pow4[None, :])
        return np.sqrt(2.0 * S * self._config.amplitude_increment_rad_s)

    def _mean_times(self) -> np.ndarray:
        times = self._schedule.times_s
        if times.size == 1:
            return times.copy()
        pieces = [np.linspace(a, b, self._MEAN_SAMPLES + 1)[:-1]
                  for a, b in zip(times[:-1], times[1:], strict=True)]
        return np.concatenate(pieces + [times[-1:]])

    def _mean_weights(self, t: np.ndarray) -> np.ndarray:
        """Trapezoid weights of the samples ``t`` (summing to 1)."""
        if t.size == 1:
            return np.ones(1)
        dt = np.diff(t)
        weights = np.zeros(t.size)
        weights[:-1] += dt / 2
        weights[1:] += dt / 2
        return weights / weights.sum()

    # The amplitudes add two (time x harmonic) arrays: the spectrum and the amplitudes.
    _ARRAYS_PER_SAMPLE = 3

    def __repr__(self) -> str:
        return (f"ScheduledBretschneiderSea(schedule={self._schedule.source or 'points'!r}, "
                f"config={self._config!r}, seed={self._seed})")
