"""The DEG-WEC flap model: dynamics (paper eq. (1)), cost integrands (eqs. (3), (4)), storage.

One definition serves the plant simulator and the MPC's prediction model.  Every function
works on numpy arrays *and* on CasADi symbols (SX/MX), so the MPC builds its NLP from exactly
the expressions the plant integrates.

Public API
----------
flap_rhs(p, x, u, d)
    Time derivative of the flap state ``x = [theta, delta, z1, z2, z3]``.
energy_rate(p, x, u, d)
    Integrand of J1 [MW]: ``(B_h delta^2 + z' S_r z - d delta) * 1e-6 + u / R0``.
damage_rate(p, u)
    Integrand of J2: ``alpha * max(u - u_th, 0)^p``.
extended_rhs(p, xi, u, d)
    Derivative of the extended state ``xi = [x, Upsilon_1, Upsilon_2]``.
rk4_foh_step(p, xi, u0, u1, d0, d1, dt)
    One classical RK4 step with first-order hold of u and d (stages 2 and 3 use the means).
storage(p, x, u)
    Storage function Psi of eq. (3) [MJ].
discrete_step_function(p, dt)
    The RK4-FOH step as a frozen CasADi ``Function`` (used by the MPC and the nominal plant).

Units: theta [rad], delta [rad/s], u [kV^2], d [N m], energies [MJ], damage [-].
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from degwec_plant.params import N_RADIATION, N_STATE, ModelParams

__all__ = [
    "N_EXTENDED",
    "flap_rhs",
    "energy_rate",
    "damage_rate",
    "extended_rhs",
    "rk4_foh_step",
    "rk4_stages",
    "fine_step_function",
    "storage",
    "pto_torque",
    "discrete_step_function",
]

#: Flap state plus the two cost integrators.
N_EXTENDED = N_STATE + 2

_SYMBOLIC = (ca.SX, ca.MX)


def _is_symbolic(*values: Any) -> bool:
    return any(isinstance(v, _SYMBOLIC) for v in values)


def _stack(entries: list, symbolic: bool):
    if symbolic:
        return ca.vertcat(*entries)
    return np.array([float(e) if np.ndim(e) == 0 else e for e in entries], dtype=float)


def _dot(row: np.ndarray, z) -> Any:
    return sum(float(row[j]) * z[j] for j in range(len(row)))


def _quadratic(matrix: np.ndarray, z) -> Any:
    """``z' M z`` written out, so that numpy and CasADi evaluate the same operations."""
    n = matrix.shape[0]
    total = 0.0
    for i in range(n):
        for j in range(n):
            total = total + float(matrix[i, j]) * z[i] * z[j]
    return total


def pto_torque(p: ModelParams, theta, u):
    """Torque of the DEG on the flap, ``-C0 theta v^2`` [N m] with u = v^2 in kV^2."""
    return -p.torque_gain * theta * u


def flap_rhs(p: ModelParams, x, u, d):
    """Right-hand side of eq. (1).

    Parameters
    ----------
    p : ModelParams
    x : array-like (5,)
        ``[theta, delta, z1, z2, z3]`` ([rad], [rad/s], radiation states).
    u : float or symbol
        DEG input v^2 [kV^2].
    d : float or symbol
        Wave excitation torque [N m].
    """
    symbolic = _is_symbolic(x, u, d)
    theta, delta = x[0], x[1]
    z = [x[2 + j] for j in range(N_RADIATION)]
    torque = -p.stiffness * theta - p.damping * delta - _dot(p.radiation_C, z) + d \
        + pto_torque(p, theta, u)
    ddelta = torque / p.inertia
    dz = [float(p.radiation_B[i]) * delta + _dot(p.radiation_A[i], z) for i in range(N_RADIATION)]
    return _stack([delta, ddelta, *dz], symbolic)


def energy_rate(p: ModelParams, x, u, d):
    """Integrand of J1 [MW]: dissipated and radiated power minus wave input, plus DEG loss."""
    delta = x[1]
    z = [x[2 + j] for j in range(N_RADIATION)]
    mechanical = p.damping * delta * delta + _quadratic(p.radiation_S, z) - d * delta
    return mechanical * p.energy_scale + u / p.leakage_R0


def damage_rate(p: ModelParams, u):
    """Integrand of J2: ``alpha * max(u - u_th, 0)^p`` (p = ``damage_exponent``)."""
    excess = ca.fmax(u - p.u_damage, 0.0) if _is_symbolic(u) else np.maximum(u - p.u_damage, 0.0)
    if p.damage_exponent == 2.0:
        powered = excess * excess
    elif p.damage_exponent == 1.0:
        powered = excess
    else:
        powered = excess ** p.damage_exponent
    return p.damage_scale * powered


def extended_rhs(p: ModelParams, xi, u, d):
    """Derivative of ``xi = [theta, delta, z1, z2, z3, Upsilon_1, Upsilon_2]``."""
    symbolic = _is_symbolic(xi, u, d)
    x = xi[:N_STATE] if symbolic else np.asarray(xi, dtype=float)[:N_STATE]
    dx = flap_rhs(p, x, u, d)
    entries = [dx[i] for i in range(N_STATE)]
    entries += [energy_rate(p, x, u, d), damage_rate(p, u)]
    return _stack(entries, symbolic)


def rk4_foh_step(p: ModelParams, xi, u0, u1, d0, d1, dt: float, rhs=extended_rhs):
    """Classical RK4 over ``dt`` with first-order hold on u and d.

    Stage 1 uses ``(u0, d0)``, stages 2 and 3 the means, stage 4 ``(u1, d1)``, as in the
    paper's ``F_RK4(xi[k], u[k], u[k+1], d[k], d[k+1])``.
    """
    return rk4_stages(p, xi, (u0, 0.5 * (u0 + u1), u1), (d0, 0.5 * (d0 + d1), d1), dt, rhs)


def rk4_stages(p: ModelParams, xi, u_stages, d_stages, dt: float, rhs=extended_rhs):
    """Classical RK4 over ``dt`` with the inputs given at the start, middle and end.

    ``u_stages = (u(t), u(t + dt/2), u(t + dt))`` and the same for d; the fine plant passes
    the true excitation at the stage times, the MPC model the FOH means.
    """
    u0, um, u1 = u_stages
    d0, dm, d1 = d_stages
    k1 = rhs(p, xi, u0, d0)
    k2 = rhs(p, xi + (dt / 2) * k1, um, dm)
    k3 = rhs(p, xi + (dt / 2) * k2, um, dm)
    k4 = rhs(p, xi + dt * k3, u1, d1)
    return xi + (dt / 6) * (k1 + 2 * k2 + 2 * k3 + k4)


def storage(p: ModelParams, x, u):
    """Storage function Psi of eq. (3) [MJ].

    ``0.5 I_h delta^2 + 0.5 K_h theta^2 + 0.5 z' Q_r z + 0.5 C0 (1 - theta^2) v^2``.
    """
    theta, delta = x[0], x[1]
    z = [x[2 + j] for j in range(N_RADIATION)]
    joules = 0.5 * p.inertia * delta * delta + 0.5 * p.stiffness * theta * theta \
        + 0.5 * _quadratic(p.radiation_Q, z) \
        + 0.5 * p.torque_gain * (1 - theta * theta) * u
    return joules * 1e-6


def discrete_step_function(p: ModelParams, dt: float, name: str = "F_rk4") -> ca.Function:
    """The RK4-FOH step on the extended state as a CasADi SX ``Function``.

    Signature ``F(xi[7], u0, u1, d0, d1) -> xi_next[7]``.  The MPC inlines this function into
    its NLP and the nominal plant evaluates it numerically, so both share every operation.
    """
    xi = ca.SX.sym("xi", N_EXTENDED)
    u0, u1, d0, d1 = (ca.SX.sym(n) for n in ("u0", "u1", "d0", "d1"))
    nxt = rk4_foh_step(p, xi, u0, u1, d0, d1, dt)
    return ca.Function(name, [xi, u0, u1, d0, d1], [nxt],
                       ["xi", "u0", "u1", "d0", "d1"], ["xi_next"])


def fine_step_function(p: ModelParams, dt: float, substeps: int,
                       name: str = "F_fine", samples: int = 0) -> ca.Function:
    """``substeps`` RK4 sub-steps over one period ``dt`` with FOH input and sampled excitation.

    Signature ``F(xi[7], u0, u1, d[2*substeps+1]) -> xi_next[7]`` where ``d`` holds the
    excitation at the sub-step nodes and midpoints ``t + j dt / (2 substeps)``.  The input is
    linear between ``u0`` (at ``t``) and ``u1`` (at ``t + dt``), as a first-order hold.

    ``samples > 0`` (a divisor of ``substeps``): a second output ``xi_samples[7, samples]``,
    the state at ``t + (i + 1) dt / samples`` (what the sensors see; the last column is
    ``xi_next``).  The sub-steps are the same, so ``xi_next`` is the same to the bit.
    """
    if substeps < 1:
        raise ValueError(f"substeps = {substeps!r}: expected an integer >= 1")
    if samples < 0 or (samples and substeps % samples):
        raise ValueError(f"samples = {samples!r}: expected a divisor of substeps "
                         f"({substeps}), or 0 for none")
    xi = ca.SX.sym("xi", N_EXTENDED)
    u0, u1 = ca.SX.sym("u0"), ca.SX.sym("u1")
    d = ca.SX.sym("d", 2 * substeps + 1)
    h = dt / substeps
    state = xi
    taken = []
    for j in range(substeps):
        ua = u0 + (u1 - u0) * (j / substeps)
        um = u0 + (u1 - u0) * ((j + 0.5) / substeps)
        ub = u0 + (u1 - u0) * ((j + 1) / substeps)
        state = rk4_stages(p, state, (ua, um, ub), (d[2 * j], d[2 * j + 1], d[2 * j + 2]), h)
        if samples and (j + 1) % (substeps // samples) == 0:
            taken.append(state)
    if samples:
        return ca.Function(name, [xi, u0, u1, d], [state, ca.horzcat(*taken)],
                           ["xi", "u0", "u1", "d"], ["xi_next", "xi_samples"])
    return ca.Function(name, [xi, u0, u1, d], [state],
                       ["xi", "u0", "u1", "d"], ["xi_next"])
