"""Solver configurations of the MPC: same closed loop, smooth damage form, library cache, fallback.

No timed assertions: speed is shown by ``degwec bench``.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from degwec_mpc import codegen, transcription
from degwec_mpc.bench import BenchScenario, run_configuration
from degwec_mpc.codegen import CODEGEN_COUNTERS
from degwec_mpc.config import CONFIGURATIONS, MpcConfig
from degwec_mpc.controller import BUSY_STATUS, TIME_LIMIT_STATUS, MpcController
from degwec_plant.params import default_params
from degwec_plant.seas import BretschneiderSea

HORIZON_S = 10.0
DURATION_S = 20.0


class GatedSolver:
    """A solver Function that does not start until the test opens the gate (a 'hang')."""

    def __init__(self, solver, gate):
        self.solver, self.gate, self.calls = solver, gate, 0

    def __call__(self, **kwargs):
        self.calls += 1
        self.gate.wait()
        return self.solver(**kwargs)

    def stats(self):
        return self.solver.stats()


@pytest.fixture(scope="module")
def params():
    return default_params()


@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory):
    """Every compiled library of this module goes to a private cache directory."""
    mp = pytest.MonkeyPatch()
    mp.setenv("DEGWEC_CACHE_DIR", str(tmp_path_factory.mktemp("degwec_cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def scenario():
    sea = BretschneiderSea(seed=4)

    def rough_sea(t):  # twice the default sea, so that 20 s already cause some damage
        return 2.0 * sea.excitation(t)

    return BenchScenario(excitation=rough_sea, label="seed 4 x 2", duration_s=DURATION_S,
                         horizon_s=HORIZON_S, weights=(0.8, 0.2))


@pytest.fixture(scope="module")
def reference(scenario, params):
    result = run_configuration("default", scenario, params)
    assert result.failures == 0
    return result


def _check_same_costs(result, reference):
    assert result.failures == 0, result
    assert result.J1 == pytest.approx(reference.J1, rel=1e-3, abs=1e-4)
    assert result.J2 == pytest.approx(reference.J2, rel=1e-2, abs=1e-8)


def test_reference_loop_harvests_and_damages(reference):
    # The comparison is only meaningful if the loop harvests and the damage term is active.
    assert reference.J1 < 0.0
    assert reference.J2 > 1e-6


@pytest.mark.parametrize("name", ["baseline"] + [n for n in CONFIGURATIONS if n != "default"])
# (``graph="sx"`` with ``codegen="cache"`` is selectable too but takes minutes to compile; the
# SX graph itself is covered by ``sx-vm``.)
def test_every_configuration_gives_the_default_costs(name, scenario, params, reference):
    result = run_configuration(name, scenario, params)
    assert not result.error, result.error
    _check_same_costs(result, reference)


def _excited_case(n: int):
    t = 0.5 * np.arange(n + 1)
    forecast = 4.5e6 * np.sin(2 * np.pi * 0.12 * t)
    x0 = np.array([0.15, 0.05, 300.0, 90.0, 190.0])
    return x0, forecast


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_slack_damage_form_has_the_max_form_optimum(solver, params):
    # A low damage threshold, so that the optimal plan runs well above it.
    low = params.replace(u_damage=150.0)
    base = MpcConfig(horizon_s=HORIZON_S, solver=solver, codegen="none")
    sea = BretschneiderSea(seed=4)
    forecast = 2.0 * sea.excitation(0.5 * np.arange(base.n_intervals + 1))
    x0, weights = low.initial_state, (0.8, 0.2)
    sol_max = MpcController(low, base.replace(damage_form="max")).solve(
        x0, 0.0, forecast, weights)
    sol_slack = MpcController(low, base.replace(damage_form="slack")).solve(
        x0, 0.0, forecast, weights)
    assert sol_max.success and sol_slack.success
    assert np.max(sol_max.u) > low.u_damage + 100.0  # the damage term is active
    assert sol_max.xi[-1, 6] > 1e-3
    assert sol_slack.objective == pytest.approx(sol_max.objective, rel=1e-6)
    np.testing.assert_allclose(sol_slack.u, sol_max.u, atol=1e-3 * low.u_max)
    assert sol_slack.xi[-1, 6] == pytest.approx(sol_max.xi[-1, 6], rel=1e-4)


def test_compiled_library_is_reused(params, tmp_path, monkeypatch):
    monkeypatch.setenv("DEGWEC_CACHE_DIR", str(tmp_path))
    config = MpcConfig(horizon_s=5.0, codegen="cache")
    compiled = CODEGEN_COUNTERS["compiled"]
    loaded = CODEGEN_COUNTERS["loaded"]
    first = MpcController(params, config)
    assert first.codegen_active == "cache"
    assert CODEGEN_COUNTERS["compiled"] == compiled + 1
    library = tmp_path / f"mpc_{first.cache_key()}.so"
    assert first.library_path == str(library) and library.is_file()
    mtime = library.stat().st_mtime_ns
    second = MpcController(params, config)
    assert CODEGEN_COUNTERS["compiled"] == compiled + 1
    assert CODEGEN_COUNTERS["loaded"] == loaded + 1
    assert second.compile_time_s == 0.0
    assert library.stat().st_mtime_ns == mtime
    x0, forecast = _excited_case(config.n_intervals)
    a = first.solve(x0, 0.0, forecast, (0.6, 0.4))
    b = second.solve(x0, 0.0, forecast, (0.6, 0.4))
    assert a.success and b.success
    np.testing.assert_allclose(a.u, b.u)
    # A different problem gets its own library; nothing is written outside the cache dir.
    assert MpcController(params, config.replace(horizon_s=6.0)).cache_key() != first.cache_key()
    assert all(p.suffix == ".so" for p in tmp_path.iterdir() if p.is_file())


def test_cache_dir_follows_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("DEGWEC_CACHE_DIR", str(tmp_path / "c"))
    assert codegen.cache_dir() == tmp_path / "c"
    monkeypatch.delenv("DEGWEC_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert codegen.cache_dir() == tmp_path / "xdg" / "degwec"


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_iteration_limit_failure_returns_fallback_and_recovers(solver, params):
    config = MpcConfig(horizon_s=HORIZON_S, solver=solver, max_iter=1, retry_cold=False)
    mpc = MpcController(params, config)
    x0, forecast = _excited_case(mpc.n)
    sol = mpc.solve(x0, 100.0, forecast, (0.6, 0.4))
    assert not sol.success and sol.fallback == "zero"
    assert mpc.failures == 1 and mpc.solves == 1
    assert sol.u[0] == 100.0 and np.all(sol.u[1:] == 0.0)
    assert np.all(np.isfinite(sol.xi))
    healthy = MpcController(params, config.replace(max_iter=3000))
    assert healthy.solve(x0, 100.0, forecast, (0.6, 0.4)).success


def test_injected_failure_falls_back_to_shifted_plan_then_solves_cleanly(params):
    mpc = MpcController(params, MpcConfig(horizon_s=HORIZON_S))
    x0, forecast = _excited_case(mpc.n)
    first = mpc.solve(x0, 0.0, forecast, (0.6, 0.4))
    assert first.success
    mpc.inject_failures(2)  # the warm solve and its cold retry
    failed = mpc.solve(first.xi[1, :5], first.u[1], forecast, (0.6, 0.4))
    assert not failed.success and failed.fallback == "shifted" and failed.retried_cold
    assert mpc.failures == 1
    np.testing.assert_allclose(failed.u[1:-1], first.u[2:])
    nxt = mpc.solve(first.xi[1, :5], first.u[1], forecast, (0.6, 0.4))
    assert nxt.success and not nxt.retried_cold and nxt.fallback == ""
    assert mpc.failures == 1 and mpc.solves == 3


def test_a_warm_up_changes_no_later_result(params):
    """``warm_up`` (the MPC node's, before its first instant) leaves the controller as it
    was: the same plans bit for bit, the same counters, the first solve still cold, and a
    failure injected before it still to come."""
    config = MpcConfig(horizon_s=HORIZON_S)
    warmed, fresh = MpcController(params, config), MpcController(params, config)
    warmed.inject_failures(1)
    assert warmed.warm_up() > 0.0
    assert warmed.solves == warmed.failures == 0
    x0, forecast = _excited_case(warmed.n)
    weights = (0.6, 0.4)
    fresh.inject_failures(1)
    for mpc in (warmed, fresh):
        assert mpc.solve(x0, 0.0, forecast, weights).fallback == "zero"  # the injected one
    u0, x = 0.0, x0
    for k in range(8):
        a = warmed.solve(x, u0, np.roll(forecast, -k), weights)
        b = fresh.solve(x, u0, np.roll(forecast, -k), weights)
        assert a.success and b.success and a.iterations == b.iterations, k
        assert a.u.tobytes() == b.u.tobytes(), k
        u0, x = a.u[1], a.xi[1, :5]
    assert (warmed.solves, warmed.failures) == (fresh.solves, fresh.failures) == (9, 1)


def test_failures_in_a_row_follow_the_last_fresh_plan_until_its_horizon_ends(params):
    mpc = MpcController(params, MpcConfig(horizon_s=HORIZON_S, retry_cold=False))
    x0, forecast = _excited_case(mpc.n)
    first = mpc.solve(x0, 0.0, forecast, (0.6, 0.4))
    assert first.success
    n = mpc.n
    mpc.inject_failures(n + 1)
    for m in range(1, n + 2):
        sol = mpc.solve(first.xi[1, :5], 50.0, forecast, (0.6, 0.4))
        assert not sol.success and sol.u[0] == 50.0
        if m < n:  # the plan of m periods ago, read from t_k on, its last value held
            assert sol.fallback == "shifted", m
            expected = first.u[np.minimum(np.arange(1, n + 1) + m, n)]
            np.testing.assert_allclose(sol.u[1:], expected, atol=1e-9)
        else:  # no sample of it lies ahead any more
            assert sol.fallback == "zero" and np.all(sol.u[1:] == 0.0), m
    assert mpc.failures == n + 1
    assert mpc.solve(first.xi[1, :5], 50.0, forecast, (0.6, 0.4)).success


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_time_limit_gives_a_fallback_and_the_hung_solve_finishes_in_the_background(
        solver, params):
    config = MpcConfig(horizon_s=HORIZON_S, solver=solver, time_limit_s=0.05)
    mpc = MpcController(params, config)
    x0, forecast = _excited_case(mpc.n)
    reference = MpcController(params, config.replace(time_limit_s=0.0)).solve(
        x0, 0.0, forecast, (0.6, 0.4))
    first = mpc.solve(x0, 0.0, forecast, (0.6, 0.4))  # in time: the same solution
    assert first.success and np.array_equal(first.u, reference.u)
    gate = threading.Event()
    mpc._warm = GatedSolver(mpc._warm, gate)
    mpc._cold = GatedSolver(mpc._cold, gate)
    hung = mpc.solve(first.xi[1, :5], first.u[1], forecast, (0.6, 0.4))
    assert not hung.success and hung.status == TIME_LIMIT_STATUS
    assert hung.fallback == "shifted" and not hung.retried_cold
    np.testing.assert_allclose(hung.u[1:-1], first.u[2:])
    assert mpc.solver_busy and mpc.time_limit_hits == 1
    busy = mpc.solve(first.xi[1, :5], first.u[1], forecast, (0.6, 0.4))
    # Two periods after the last fresh plan: that plan shifted by two (degwec_mpc.fallback).
    assert busy.status == BUSY_STATUS and busy.fallback == "shifted"
    np.testing.assert_allclose(busy.u[1:-2], first.u[3:], atol=1e-9)
    np.testing.assert_allclose(busy.u[-2:], first.u[-1], atol=1e-9)
    assert mpc._warm.calls + mpc._cold.calls == 1  # never called while busy
    gate.set()
    deadline = time.monotonic() + 60.0
    while mpc.solver_busy and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not mpc.solver_busy
    again = mpc.solve(x0, 0.0, forecast, (0.6, 0.4))  # starts cold: as the first one
    assert again.success and np.array_equal(again.u, reference.u)
    assert mpc.failures == 2 and mpc.solves == 4


def test_time_limit_is_validated():
    with pytest.raises(ValueError, match="time_limit_s = -1"):
        MpcConfig(time_limit_s=-1.0)
    with pytest.raises(ValueError, match="time_limit_s = inf"):
        MpcConfig(time_limit_s=math.inf)


def test_cold_retry_rescues_a_failed_warm_solve(params):
    mpc = MpcController(params, MpcConfig(horizon_s=HORIZON_S))
    x0, forecast = _excited_case(mpc.n)
    assert mpc.solve(x0, 0.0, forecast, (0.6, 0.4)).success
    mpc.inject_failures(1)
    sol = mpc.solve(x0, 0.0, forecast, (0.6, 0.4))
    assert sol.success and sol.retried_cold
    assert mpc.failures == 0


def test_structured_derivatives_match_casadi(params):
    import casadi as ca

    rng = np.random.default_rng(1)
    for overrides in ({}, {"damage_form": "slack"}, {"cost_form": "integrators"}):
        for solver in ("ipopt", "fatrop"):
            config = MpcConfig(horizon_s=2.0, solver=solver, **overrides)
            lay = transcription.Layout(config.n_intervals, config, params)
            mine = {f.name(): f
                    for f in transcription.structured_functions(params, config, lay, solver)}
            plugin, options = transcription.solver_options(config, lay, warm=False)
            auto = ca.nlpsol("auto", plugin, transcription.build_nlp(params, config, lay),
                             options)
            w = rng.normal(size=lay.nw)
            p = np.r_[params.initial_state, 300.0, 1e6 * rng.normal(size=config.n_intervals + 1),
                      0.6, 0.4]
            lam = rng.normal(size=lay.ng)
            for name in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l"):
                ref = auto.get_function(name)
                args = [w, p] if ref.n_in() == 2 else [w, p, 0.7, lam]
                for a, b in zip(ref.call(args), mine[name].call(args), strict=True):
                    a, b = ca.densify(a).full(), ca.densify(b).full()
                    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * (1 + np.abs(a).max()))


def test_gathered_assembly_is_the_sparse_assembly():
    import casadi as ca

    a, b = ca.MX.sym("a", ca.Sparsity.lower(3)), ca.MX.sym("b", 2)
    ones = ca.DM(ca.Sparsity.triplet(4, 3, [3], [2]), 1.0)  # fills the hole of row 3

    def assemble(a, b, ones):
        return ca.vertcat(a[1:, :], a[0, :], ca.horzcat(b.T, ca.DM(1, 1))) + ones

    direct = ca.Function("direct", [a, b], [assemble(a, b, ones)])
    gathered = ca.Function("gathered", [a, b], [transcription._gathered(assemble,
                                                                        [a, b, ones])])
    values = (ca.DM(ca.Sparsity.lower(3), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), [7.0, 8.0])
    want, got = direct(*values), gathered(*values)
    assert want.sparsity() == got.sparsity()
    np.testing.assert_array_equal(np.asarray(want.nonzeros()), np.asarray(got.nonzeros()))
    with pytest.raises(ValueError, match="exactly once"):  # a sum of overlapping entries
        transcription._gathered(lambda a, b: a + a, [a, b])
    with pytest.raises(ValueError, match="exactly once"):  # a constant that is not a part
        transcription._gathered(lambda a, b: assemble(a, b, ones), [a, b])


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="solver"):
        MpcConfig(solver="snopt")
    with pytest.raises(ValueError, match="slack"):
        MpcConfig(cost_form="integrators", damage_form="slack")
    with pytest.raises(ValueError, match="limited-memory"):
        MpcConfig(solver="fatrop", hessian="limited-memory")


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_absurd_excitation_is_refused_as_a_counted_failure(solver, params):
    mpc = MpcController(params, MpcConfig(horizon_s=HORIZON_S, solver=solver))
    x0, forecast = _excited_case(mpc.n)
    sol = mpc.solve(x0, 0.0, forecast * 1e24, (0.6, 0.4))
    assert not sol.success and sol.status == "Input_Out_Of_Range" and sol.fallback == "zero"
    assert mpc.failures == 1
    assert mpc.solve(x0, 0.0, forecast, (0.6, 0.4)).success


def test_prediction_is_computed_on_first_access_and_matches_the_model(params):
    mpc = MpcController(params, MpcConfig(horizon_s=HORIZON_S))
    x0, forecast = _excited_case(mpc.n)
    given = forecast.copy()
    sol = mpc.solve(x0, 100.0, forecast, (0.6, 0.4))
    assert sol.success and callable(sol._xi)
    forecast[:] = 0.0  # the caller's array may change before the prediction is read
    mpc.solve(x0, 100.0, forecast, (0.6, 0.4))  # and the controller may solve again
    xi = sol.xi
    assert xi is sol.xi and xi.shape == (mpc.n + 1, 7)
    simulated = mpc.predict(x0, sol.u, given)
    np.testing.assert_allclose(xi[:, :5], simulated[:, :5], rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(xi[:, 5:], simulated[:, 5:], rtol=1e-5, atol=1e-9)
