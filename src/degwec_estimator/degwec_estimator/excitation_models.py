"""Models of the wave excitation torque as a linear stochastic system, for the Kalman filter.

Each model is a continuous-time linear system driven by white noise,

    e' = F e + G w,    d = H e,    E[w w'] = Qc δ(t - s),

whose state ``e`` is appended to the flap state in :mod:`degwec_estimator.kalman`.  The
torque is in units of :data:`TORQUE_SCALE` inside the filter so that every state is of order
one.

Public API
----------
ExcitationModel
    ``F``, ``G``, ``H``, ``Qc`` and a name; the initial covariance of its states.
random_walk(sigma_rate)
    ``d' = w``: the excitation as a random walk.
harmonic_bank(omegas, damping, sigmas)
    A sum of damped resonators ``a_i'' + 2 ζ ω_i a_i' + ω_i² a_i = w_i``, ``d = Σ a_i``: a
    narrow-band excitation whose power sits near the ``ω_i``.
harmonic_bank_for(spectrum_peak, ...)
    A bank spread over a sea state's band, with the noise of each resonator set so that the
    bank's stationary variance matches a torque variance.
MODEL_NAMES
    ``rw`` and ``ho``.

Units: ω [rad/s], torque [TORQUE_SCALE N m], noise intensities per second.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["ExcitationModel", "random_walk", "harmonic_bank", "harmonic_bank_for",
           "MODEL_NAMES", "TORQUE_SCALE"]

#: The unit of the excitation torque inside the filter [N m] (the paper's sea has a standard
#: deviation of about 1.6e6 N m).
TORQUE_SCALE = 1e6

#: The excitation models the estimator offers: a random walk and a bank of resonators.
MODEL_NAMES = ("rw", "ho")


@dataclasses.dataclass(frozen=True, eq=False)
class ExcitationModel:
    """A linear excitation model ``e' = F e + G w``, ``d = H e`` (torque in
    :data:`TORQUE_SCALE` units)."""

    name: str
    F: np.ndarray
    """(n, n) state matrix [1/s]."""
    G: np.ndarray
    """(n, m) noise input matrix."""
    H: np.ndarray
    """(n,) output row: ``d = H e``."""
    Qc: np.ndarray
    """(m, m) intensity of the white noise ``w``."""
    P0: np.ndarray
    """(n, n) covariance of ``e`` at the start of a filter."""

    @property
    def n(self) -> int:
        return self.F.shape[0]


def random_walk(sigma_rate: float, sigma0: float = 2.0) -> ExcitationModel:
    """``d' = w`` with ``E[w²] = sigma_rate²`` [(TORQUE_SCALE N m)² / s]; ``sigma0``: the
    standard deviation of d at the start [TORQUE_SCALE N m]."""
    _positive("sigma_rate", sigma_rate)
    _positive("sigma0", sigma0)
    return ExcitationModel("rw", np.zeros((1, 1)), np.ones((1, 1)), np.ones(1),
                           np.array([[sigma_rate ** 2]]), np.array([[sigma0 ** 2]]))


def harmonic_bank(omegas, damping: float, sigmas) -> ExcitationModel:
    """Damped resonators at ``omegas`` [rad/s] with relative damping ``damping`` (ζ) driven
    by white noise of intensities ``sigmas²``; ``d`` is the sum of their positions.

    The state of resonator i is ``(a_i, a_i')``.  A resonator's stationary variance is
    ``sigma_i² / (4 ζ ω_i³)``; the initial covariance is that stationary one.
    """
    omegas = np.asarray(omegas, dtype=float).reshape(-1)
    sigmas = np.broadcast_to(np.asarray(sigmas, dtype=float), omegas.shape)
    if omegas.size == 0 or not np.all(np.isfinite(omegas) & (omegas > 0)):
        raise ValueError(f"omegas = {omegas.tolist()!r}: expected frequencies > 0 [rad/s]")
    _positive("damping", damping)
    if not np.all(np.isfinite(sigmas) & (sigmas > 0)):
        raise ValueError(f"sigmas = {sigmas.tolist()!r}: expected noise levels > 0")
    m = omegas.size
    F = np.zeros((2 * m, 2 * m))
    G = np.zeros((2 * m, m))
    H = np.zeros(2 * m)
    P0 = np.zeros((2 * m, 2 * m))
    for i, (w, s) in enumerate(zip(omegas, sigmas, strict=True)):
        F[2 * i, 2 * i + 1] = 1.0
        F[2 * i + 1, 2 * i] = -w * w
        F[2 * i + 1, 2 * i + 1] = -2.0 * damping * w
        G[2 * i + 1, i] = 1.0
        H[2 * i] = 1.0
        var_a = s * s / (4.0 * damping * w ** 3)
        P0[2 * i, 2 * i] = var_a
        P0[2 * i + 1, 2 * i + 1] = var_a * w * w
    return ExcitationModel("ho", F, G, H, np.diag(sigmas ** 2), P0)


def harmonic_bank_for(omega_low: float, omega_high: float, n: int, damping: float,
                      torque_std: float) -> ExcitationModel:
    """A bank of ``n`` resonators spaced evenly in ``log ω`` over ``[omega_low, omega_high]``
    [rad/s], each with the same stationary variance, the sum having the standard deviation
    ``torque_std`` [TORQUE_SCALE N m] (the sea's, or a guess of it)."""
    _positive("omega_low", omega_low)
    if not (math.isfinite(omega_high) and omega_high > omega_low):
        raise ValueError(f"omega_high = {omega_high!r}: expected a frequency > omega_low "
                         f"({omega_low!r}) [rad/s]")
    if int(n) != n or n < 1:
        raise ValueError(f"n = {n!r}: expected an integer >= 1")
    _positive("torque_std", torque_std)
    omegas = np.geomspace(omega_low, omega_high, int(n)) if n > 1 else \
        np.array([math.sqrt(omega_low * omega_high)])
    var_each = torque_std ** 2 / n
    sigmas = np.sqrt(var_each * 4.0 * damping * omegas ** 3)
    return harmonic_bank(omegas, damping, sigmas)


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
