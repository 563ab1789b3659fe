"""A Kalman filter on the flap model augmented with an excitation model (pure numpy).

The flap (paper eq. (1)) is linear in its state ``x = [theta, delta, z1, z2, z3]`` for a
given input u; appending the excitation model's state ``e`` (:mod:`.excitation_models`,
``d = H e``) gives the augmented linear time-varying system

    xi' = A(u(t)) xi + noise,    xi = [x, e],

in which only the entry d(delta')/d(theta) = -(K_h + C0 u) / I_h depends on u.  Between two
samples the input is a first-order hold (the plant's), so the filter propagates with the
same classical RK4 step the plant and the MPC use (stages at the start, the middle and the
end of the interval, the middle with the mean input): for a linear system that step is a
matrix, the exact transition of the discretised model, not a linearisation.

Public API
----------
FlapKalmanFilter
    ``predict(u0, u1, h)``, ``update(y, sigmas)``, the state and covariance, the
    normalised innovation squared of the last update, ``reset``.
transition(A_of_u, u0, u1, h)
    The RK4 transition matrix of ``xi' = A(u) xi`` with a first-order hold of u.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

from degwec_estimator.excitation_models import TORQUE_SCALE, ExcitationModel
from degwec_plant.params import N_RADIATION, N_STATE, ModelParams

__all__ = ["FlapKalmanFilter", "transition", "flap_state_scale", "period_kernel",
           "triangle", "from_triangle"]


def transition(A_of_u: Callable[[float], np.ndarray], u0: float, u1: float,
               h: float) -> np.ndarray:
    """The matrix of one classical RK4 step of ``xi' = A(u) xi`` over ``h`` [s] with u
    ramping from ``u0`` to ``u1`` (stages 2 and 3 at the mean input)."""
    a1 = A_of_u(u0)
    a2 = A_of_u(0.5 * (u0 + u1))
    a4 = A_of_u(u1)
    k2 = a2 + (0.5 * h) * (a2 @ a1)
    k3 = a2 + (0.5 * h) * (a2 @ k2)
    k4 = a4 + h * (a4 @ k3)
    increment = (h / 6.0) * (a1 + 2.0 * k2 + 2.0 * k3 + k4)
    if isinstance(increment, np.ndarray):
        increment[np.diag_indices_from(increment)] += 1.0
        return increment
    return increment + ca.DM.eye(increment.shape[0])


def flap_state_scale() -> np.ndarray:
    """Typical magnitudes of ``[theta, delta, z1, z2, z3]`` (rad, rad/s, radiation states)
    on the paper's sea: the filter's initial uncertainty of a state it has not measured."""
    return np.array([0.2, 0.2, 600.0, 600.0, 600.0])


class FlapKalmanFilter:
    """Time-varying Kalman filter of the flap and its excitation.

    Parameters
    ----------
    params : ModelParams
        The controller's model (the plant may differ from it).
    model : ExcitationModel
        How the excitation evolves.
    flap_noise : float
        Intensity of a white torque disturbance on the flap besides the excitation
        [(TORQUE_SCALE N m)² s]: what the model does not explain (0: none).
    """

    def __init__(self, params: ModelParams, model: ExcitationModel,
                 flap_noise: float = 0.0) -> None:
        if not (math.isfinite(flap_noise) and flap_noise >= 0):
            raise ValueError(f"flap_noise = {flap_noise!r}: expected a finite number >= 0")
        self.params = params
        self.model = model
        n = N_STATE + model.n
        self.n = n
        a = np.zeros((n, n))
        inv_i = 1.0 / params.inertia
        a[0, 1] = 1.0
        a[1, 0] = -params.stiffness * inv_i
        a[1, 1] = -params.damping * inv_i
        a[1, 2:N_STATE] = -np.asarray(params.radiation_C) * inv_i
        a[1, N_STATE:] = model.H * (TORQUE_SCALE * inv_i)
        a[2:N_STATE, 1] = params.radiation_B
        a[2:N_STATE, 2:N_STATE] = params.radiation_A
        a[N_STATE:, N_STATE:] = model.F
        self._a0 = a
        self._a10_per_u = -params.torque_gain * inv_i
        # the continuous noise of the augmented state: flap torque noise enters delta'
        qc = np.zeros((n, n))
        g = np.zeros((n, model.G.shape[1]))
        g[N_STATE:, :] = model.G
        qc += g @ model.Qc @ g.T
        qc[1, 1] += flap_noise * (TORQUE_SCALE * inv_i) ** 2
        if np.count_nonzero(qc - np.diag(np.diag(qc))):
            raise ValueError(f"the noise of excitation model {model.name!r} is not diagonal: "
                             "expected independent noise on each state")
        self._qc = qc
        self._eye = np.eye(n)
        self._cache: tuple[float, float, float, np.ndarray, np.ndarray] | None = None
        self.x = np.zeros(n)
        self.P = np.zeros((n, n))
        self.nis = 0.0
        """Normalised innovation squared of the last update (chi-square with as many
        degrees of freedom as values measured)."""
        self.dof = 0
        self.reset(np.zeros(N_STATE))

    # ----------------------------------------------------------------------- state
    def reset(self, x_flap: np.ndarray, theta_sigma: float | None = None,
              delta_sigma: float | None = None) -> None:
        """Start again from flap state ``x_flap`` with the prior covariance: the scale of
        :func:`flap_state_scale` for what was not measured, the given standard deviations
        for the angle and the velocity where measured; the excitation at its model's
        initial covariance and zero mean."""
        scale = flap_state_scale()
        if theta_sigma is not None:
            scale[0] = theta_sigma
        if delta_sigma is not None:
            scale[1] = delta_sigma
        self.x = np.zeros(self.n)
        self.x[:N_STATE] = x_flap
        self.P = np.zeros((self.n, self.n))
        self.P[:N_STATE, :N_STATE] = np.diag(scale ** 2)
        self.P[N_STATE:, N_STATE:] = self.model.P0
        self.nis = 0.0
        self.dof = 0

    @property
    def noise_diagonal(self) -> np.ndarray:
        """Diagonal of the continuous noise intensity of the augmented state."""
        return np.diag(self._qc).copy()

    @property
    def flap_state(self) -> np.ndarray:
        """Estimated ``[theta, delta, z1, z2, z3]``."""
        return self.x[:N_STATE].copy()

    @property
    def excitation(self) -> float:
        """Estimated excitation torque d [N m]."""
        return float(self.model.H @ self.x[N_STATE:]) * TORQUE_SCALE

    @property
    def excitation_std(self) -> float:
        """Standard deviation of the excitation estimate [N m]."""
        h = self.model.H
        pe = self.P[N_STATE:, N_STATE:]
        return math.sqrt(max(float(h @ pe @ h), 0.0)) * TORQUE_SCALE

    @property
    def flap_std(self) -> np.ndarray:
        """Standard deviations of the flap state estimate."""
        return np.sqrt(np.maximum(np.diag(self.P)[:N_STATE], 0.0))

    # --------------------------------------------------------------------- filter
    def A(self, u: float) -> np.ndarray:
        """The augmented state matrix at input ``u`` [kV²]."""
        a = self._a0.copy()
        a[1, 0] += self._a10_per_u * u
        return a

    def _transition(self, u0: float, u1: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        cache = self._cache
        if cache is not None and cache[:3] == (u0, u1, h):
            return cache[3], cache[4]
        phi = transition(self.A, u0, u1, h)
        # noise over the interval: the trapezoid of the propagated intensity
        qd = (0.5 * h) * (phi @ self._qc @ phi.T + self._qc)
        self._cache = (u0, u1, h, phi, qd)
        return phi, qd

    def predict(self, u0: float, u1: float, h: float) -> np.ndarray:
        """Propagate over ``h`` [s] with the input ramping from ``u0`` to ``u1`` [kV²];
        returns the transition matrix used."""
        phi, qd = self._transition(float(u0), float(u1), float(h))
        self.x = phi @ self.x
        self.P = phi @ self.P @ phi.T + qd
        return phi

    def update(self, y: np.ndarray, sigmas: np.ndarray) -> None:
        """Measurement update with ``y[i]`` = state ``i`` (0: theta [rad], 1: delta
        [rad/s]) plus white noise of standard deviation ``sigmas[i]``; a NaN in ``y`` is a
        value not measured.  Sets :attr:`nis` and :attr:`dof`."""
        nis = 0.0
        dof = 0
        x, P = self.x, self.P
        for i, (value, sigma) in enumerate(zip(y, sigmas, strict=True)):
            if not math.isfinite(value):
                continue
            s = P[i, i] + sigma * sigma
            innovation = value - x[i]
            k = P[:, i] / s
            x = x + k * innovation
            P = P - np.outer(k, P[i, :])
            nis += innovation * innovation / s
            dof += 1
        self.x = x
        self.P = 0.5 * (P + P.T)
        self.nis = nis
        self.dof = dof


def radiation_slice() -> slice:
    """Where the radiation states are in the flap state."""
    return slice(2, 2 + N_RADIATION)



def triangle(P) -> np.ndarray:
    """The upper triangle of a symmetric matrix by columns (what :func:`period_kernel`
    takes and gives)."""
    n = P.shape[0]
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    return np.asarray(P)[rows[order], cols[order]]


def from_triangle(values, n: int):
    """The symmetric ``n`` x ``n`` matrix of an upper triangle by columns (numpy or SX)."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    rows, cols = rows[order], cols[order]
    if isinstance(values, np.ndarray):
        out = np.zeros((n, n))
        out[rows, cols] = values
        out[cols, rows] = values
        return out
    out = ca.SX(n, n)
    for idx, (r, c) in enumerate(zip(rows, cols, strict=True)):
        out[r, c] = values[idx]
        out[c, r] = values[idx]
    return out


def period_kernel(kf: FlapKalmanFilter, samples: int, h: float) -> ca.Function:
    """The filter over one MPC period as one CasADi function: ``samples`` times a predict
    over ``h`` [s] and an update, the loop generated once (``mapaccum``).

    Signature ``F(x[n], P[n(n+1)/2], u[2, samples], y[2, samples], w[2, samples],
    sigma[2, samples], q[n, samples]) -> (x[n, samples], P[., samples], d[1, samples],
    d_var[1, samples], nis[1, samples], dof[1, samples])``: ``P`` is the upper triangle by
    columns (:func:`triangle`); column i of ``u`` the input at the start and the end of
    interval i, of ``y`` the measured angle and velocity at its end, of ``w`` 1 where a value
    was measured and 0 where not, of ``q`` the diagonal of the continuous noise intensity
    (:attr:`FlapKalmanFilter.noise_diagonal`: an input, so that the noise levels change
    without new code); ``x`` and ``P`` after each update (the last column is the end of the
    period); ``d`` and ``d_var`` the excitation estimate and its variance
    [(TORQUE_SCALE N m)²].  The operations are those of :meth:`FlapKalmanFilter.predict` and
    ``update``, with the structural zeros of the model folded away.
    """
    n = kf.n
    ntri = n * (n + 1) // 2
    xs = ca.SX.sym("x", n)
    ps = ca.SX.sym("P", ntri)
    us = ca.SX.sym("u", 2)
    y, w, sigma = ca.SX.sym("y", 2), ca.SX.sym("w", 2), ca.SX.sym("sigma", 2)
    q = ca.SX.sym("q", n)

    def a_of_u(u):
        a = ca.SX(ca.DM(kf._a0))
        a[1, 0] = kf._a0[1, 0] + kf._a10_per_u * u
        return a

    phi = transition(a_of_u, us[0], us[1], float(h))
    qc = ca.diag(q)
    qd = (0.5 * float(h)) * (phi @ qc @ phi.T + qc)
    x = phi @ xs
    P = phi @ from_triangle(ps, n) @ phi.T + qd
    nis = 0
    dof = 0
    for i in range(2):
        s = P[i, i] + sigma[i] * sigma[i]
        innovation = y[i] - x[i]
        k = P[:, i] / s
        x = x + w[i] * innovation * k
        P = P - w[i] * (k @ P[i, :])
        nis = nis + w[i] * innovation * innovation / s
        dof = dof + w[i]
    H = ca.DM(np.concatenate([np.zeros(N_STATE), kf.model.H]))
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    tri = ca.vertcat(*[P[int(r), int(c)] for r, c in zip(rows[order], cols[order],
                                                            strict=True)])
    step = ca.Function("kf_step", [xs, ps, us, y, w, sigma, q],
                       [x, tri, ca.dot(H, x), ca.bilin(P, H, H), nis, dof],
                       ["x", "P", "u", "y", "w", "sigma", "q"],
                       ["x_out", "P_out", "d", "d_var", "nis", "dof"])
    if samples == 0:
        return step
    return step.mapaccum("kf_period", int(samples), [0, 1], [0, 1])
