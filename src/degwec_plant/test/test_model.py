"""Known answers of the flap model: energy balance, independent ODE solver, bit-exact nominal."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from degwec_plant.model import (
    damage_rate,
    discrete_step_function,
    energy_rate,
    extended_rhs,
    flap_rhs,
    rk4_foh_step,
    storage,
)
from degwec_plant.params import default_params
from degwec_plant.plant_sim import PlantSimulator

P = default_params()
X0 = P.initial_state


def test_numeric_and_symbolic_definitions_agree():
    xi = np.concatenate([X0, [0.3, 0.01]])
    sym = ca.SX.sym("xi", 7)
    su, sd = ca.SX.sym("u"), ca.SX.sym("d")
    f = ca.Function("f", [sym, su, sd], [extended_rhs(P, sym, su, sd)])
    for u, d in [(0.0, 0.0), (700.0, 2.5e6), (484.0, -1e6)]:
        np.testing.assert_allclose(np.asarray(f(xi, u, d)).ravel(), extended_rhs(P, xi, u, d),
                                   rtol=1e-12, atol=1e-15)


def test_rhs_matches_the_published_state_space_form():
    # Row 2 of eq. (1): delta' = (-K_h theta - B_h delta - C_r z + d - C0 theta u) / I_h.
    u, d = 600.0, 1.2e6
    dx = flap_rhs(P, X0, u, d)
    expected = (-P.stiffness * X0[0] - P.damping * X0[1] - P.radiation_C @ X0[2:]
                + d - P.capacitance_C0 * 1e6 * X0[0] * u) / P.inertia
    assert dx[0] == X0[1]
    assert dx[1] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(dx[2:], P.radiation_B * X0[1] + P.radiation_A @ X0[2:])


def test_cost_integrands():
    assert damage_rate(P, 400.0) == 0.0
    assert damage_rate(P, 584.0) == pytest.approx(1e-6 * 100.0 ** 2)
    p1 = P.replace(damage_exponent=1.0)
    assert damage_rate(p1, 584.0) == pytest.approx(1e-6 * 100.0)
    x = X0
    mech = P.damping * x[1] ** 2 + x[2:] @ P.radiation_S @ x[2:] - 1e6 * x[1]
    assert energy_rate(P, x, 300.0, 1e6) == pytest.approx(mech * 1e-6 + 300.0 / P.leakage_R0)


def test_free_decay_loses_storage_exactly_as_the_dissipation_integral_says():
    # u = 0, d = 0: Psi(T) - Psi(0) = -integral(B_h delta^2 + z' S z) = -Upsilon_1(T).
    plant = PlantSimulator(P, 0.5, lambda t: np.zeros_like(t), mode="fine", substeps=20)
    psi0 = storage(P, X0, 0.0)
    for _ in range(200):
        plant.advance(0.0)
    psi_t = storage(P, plant.x, 0.0)
    assert psi_t < 0.2 * psi0  # it really decays
    # The published matrices satisfy the passivity identities to about 1e-8 (printed
    # precision), which bounds how exactly the balance can close.
    assert psi_t - psi0 == pytest.approx(-plant.J1, rel=1e-6)
    assert plant.J1_with_storage == pytest.approx(0.0, abs=1e-6 * psi0)


def _excitation(t):
    t = np.asarray(t, dtype=float)
    return 1.5e6 * np.sin(0.8 * t) + 0.7e6 * np.sin(1.3 * t + 0.4)


def test_fine_integrator_agrees_with_an_independent_ode_solver():
    step = 0.5
    inputs = np.array([0.0, 300.0, 900.0, 1089.0, 200.0, 0.0, 650.0, 484.0, 0.0, 1000.0, 0.0])
    plant = PlantSimulator(P, step, _excitation, mode="fine", substeps=20)
    for u in inputs[1:]:
        plant.advance(u)

    def u_of(t):
        return np.interp(t, step * np.arange(len(inputs)), inputs)

    def rhs(t, y):
        return extended_rhs(P, y, float(u_of(t)), float(_excitation(t)))

    t_end = step * (len(inputs) - 1)
    ref = solve_ivp(rhs, (0.0, t_end), np.concatenate([X0, [0.0, 0.0]]), method="DOP853",
                    rtol=1e-11, atol=1e-12, max_step=step / 8,
                    t_eval=[t_end]).y[:, -1]
    np.testing.assert_allclose(plant.xi[:5], ref[:5], rtol=1e-6, atol=1e-7)
    assert plant.J1 == pytest.approx(ref[5], rel=1e-5)
    assert plant.J2 == pytest.approx(ref[6], rel=1e-4)


def test_nominal_plant_reproduces_the_discrete_model_bit_for_bit():
    step = 0.5
    plant = PlantSimulator(P, step, _excitation, mode="nominal")
    f = discrete_step_function(P, step)
    xi = np.concatenate([X0, [0.0, 0.0]])
    u_prev = 0.0
    for k, u in enumerate([100.0, 700.0, 1089.0, 0.0, 520.0]):
        t = k * step
        xi = np.asarray(f(xi, u_prev, u, _excitation(t), _excitation(t + step))).ravel()
        u_prev = u
        plant.advance(u)
        assert np.array_equal(plant.xi, xi)


def test_numpy_rk4_matches_the_casadi_step():
    f = discrete_step_function(P, 0.5)
    xi = np.concatenate([X0, [0.0, 0.0]])
    a = rk4_foh_step(P, xi, 100.0, 800.0, 1e6, -2e6, 0.5)
    b = np.asarray(f(xi, 100.0, 800.0, 1e6, -2e6)).ravel()
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


def test_plant_clamps_the_input_to_its_hard_bounds():
    plant = PlantSimulator(P, 0.5, _excitation, mode="nominal")
    assert plant.clamp(5000.0) == P.u_max
    assert plant.clamp(-3.0) == 0.0
    assert plant.clamp(float("nan")) == 0.0
    plant.advance(1e9)
    assert plant.u == P.u_max


@pytest.mark.parametrize("mode", ["fine", "nominal"])
def test_prepared_excitation_gives_the_same_steps(mode):
    calls = []

    def counted(t):
        calls.append(np.size(t))
        return _excitation(t)

    plain = PlantSimulator(P, 0.5, _excitation, mode=mode)
    prepared = PlantSimulator(P, 0.5, counted, mode=mode)
    for k, u in enumerate([100.0, 400.0, 0.0, 900.0]):
        if k % 2 == 0:
            prepared.prepare()
            prepared.prepare()  # once per period
        np.testing.assert_array_equal(prepared.advance(u), plain.advance(u))
    assert len(calls) == 4


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "coarse"}, "plant mode = 'coarse'"),
    ({"substeps": 0}, "substeps = 0"),
    ({"x0": [1.0, 2.0]}, "x0 = [1.0, 2.0]"),
])
def test_plant_refuses_bad_configuration(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        PlantSimulator(P, 0.5, _excitation, **kwargs)
