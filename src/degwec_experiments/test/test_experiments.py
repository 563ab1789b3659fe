"""The paper's experiments as features: ground truth, horizon study, Pareto front, sweep runner.

Everything runs on the shipped record excerpt with tiny windows and horizons, CasADi's
virtual machine (no C compilation) unless the test is about the default configuration.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from degwec_experiments import sweep
from degwec_experiments.ground_truth import shrinking_horizon_inputs, solve_ground_truth
from degwec_experiments.horizon_study import analyse, deviation, horizon_cases
from degwec_experiments.pareto import PAPER_W2, front_rows, is_monotone, pareto_cases
from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import MpcController
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec, make_wave_source
from degwec_system.closed_loop import run_closed_loop
from degwec_system.scenario import Scenario

#: the published-record excerpt of the repository (``tests/data``; its source is stated there)
RECORD = str(Path(__file__).resolve().parents[3] / "tests" / "data"
             / "wave_records_excerpt.csv")
WAVE = WaveSpec(record=RECORD, column="seed_1_Nm")
VM = {"codegen": "none"}
# A window where the optimum actuates the DEG above the damage threshold (u up to ~580 kV^2).
T0, WINDOW, STEP, WEIGHTS = 100.0, 30.0, 1.0, (0.9, 0.1)


@pytest.fixture(scope="module")
def ground_truth():
    return solve_ground_truth(WAVE, T0, WINDOW, STEP, WEIGHTS, mpc_options=VM)


def _tiny_cases(n: int = 3) -> list[sweep.Case]:
    return [sweep.closed_loop_case(
        Scenario(wave=WAVE, duration_s=3.0, horizon_s=3.0, step_s=1.0, plant="nominal",
                 t0=T0, w2=w2), label=f"tiny w2={w2}", mpc_options=VM)
        for w2 in (0.1, 0.5, 0.9)[:n]]


def _figures(doc) -> dict:
    """The deterministic part of a closed-loop result (no wall/solve times)."""
    res = doc["result"]
    trace = {k: v for k, v in res["trace"].items() if k != "solve_ms"}
    s = res["summary"]
    return {"trace": trace, **{k: s[k] for k in ("J1_MJ", "J1_with_storage_MJ", "J2",
                                                 "final_index", "mpc_steps", "fallbacks")}}


def _executions(out: Path) -> list[str]:
    log = out / sweep.EXECUTION_LOG
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


# ------------------------------------------------------------------------------------------
# ground truth
# ------------------------------------------------------------------------------------------
def test_ground_truth_actuates_and_its_costs_match_the_plant(ground_truth):
    gt = ground_truth
    assert gt.success
    assert len(gt.u) == int(WINDOW / STEP) + 1 and gt.u[0] == 0.0
    assert gt.u.max() > default_params().u_damage and gt.J2 > 0  # not a trivial u = 0 case
    # Applying u_OCP open loop to the nominal plant reproduces the OCP's states and costs.
    from degwec_plant.plant_sim import PlantSimulator

    source = make_wave_source(WAVE, default_params())
    plant = PlantSimulator(default_params(), STEP, source.excitation, mode="nominal", t0=T0)
    for u in gt.u[1:]:
        plant.advance(u)
    np.testing.assert_allclose(plant.xi, gt.xi[-1], rtol=1e-6, atol=1e-9)  # gap tolerance


def test_first_solve_of_mpc_with_window_horizon_is_the_ocp(ground_truth):
    params = default_params()
    mpc = MpcController(params, MpcConfig(horizon_s=WINDOW, step_s=STEP, **VM))
    forecast = make_wave_source(WAVE, params).excitation(T0 + STEP * np.arange(mpc.n + 1))
    sol = mpc.solve(params.initial_state, 0.0, forecast, WEIGHTS)
    np.testing.assert_allclose(sol.u, ground_truth.u, atol=1e-6)
    # The receding-horizon closed loop with that horizon applies the OCP's first move
    # (afterwards its horizon reaches past the window end, so only u[1] is comparable).
    loop = run_closed_loop(Scenario(wave=WAVE, duration_s=STEP, horizon_s=WINDOW, step_s=STEP,
                                    plant="nominal", t0=T0, w2=WEIGHTS[1]),
                           mpc_config=MpcConfig(**VM))
    assert loop.rows[0].u_kV2 == pytest.approx(ground_truth.u[1], abs=1e-4)  # plant clips u >= 0
    assert loop.rows[0].J1_MJ == pytest.approx(ground_truth.xi[1, 5], abs=1e-9)


def test_shrinking_horizon_closed_loop_reproduces_the_ocp(ground_truth):
    """Principle of optimality: re-solving over the remaining window changes nothing."""
    u, xi_end = shrinking_horizon_inputs(WAVE, T0, WINDOW, STEP, WEIGHTS, mpc_options=VM)
    np.testing.assert_allclose(u, ground_truth.u, atol=1e-2)  # kV^2, of inputs up to ~600
    assert xi_end[5] == pytest.approx(ground_truth.J1_MJ, rel=1e-6)
    assert xi_end[6] == pytest.approx(ground_truth.J2, rel=1e-4, abs=1e-9)


def test_deviation_metrics():
    d = deviation(np.array([0.0, 2.0, 0.0, 0.0]), np.zeros(4), step_s=0.5)
    assert d["MAE"] == pytest.approx(0.5)
    assert d["L2"] == pytest.approx(np.sqrt(4.0 * 0.5))
    assert d["RMS"] == pytest.approx(1.0)


def test_horizon_study_against_ground_truth(tmp_path, ground_truth):
    gt_case, loops = horizon_cases(WAVE, [10.0, 30.0], window_s=WINDOW, t0=T0, step_s=STEP,
                                   w2=WEIGHTS[1], mpc_options=VM, ocp_options=VM)
    results = sweep.run_cases([gt_case, *loops.values()], tmp_path, jobs=1)
    from degwec_experiments.ground_truth import GroundTruth

    gt = GroundTruth.from_dict(results[gt_case.key]["result"])
    np.testing.assert_allclose(gt.u, ground_truth.u, atol=1e-9)
    rows = analyse(gt, {h: results[c.key]["result"] for h, c in loops.items()}, STEP)
    assert [r["horizon_s"] for r in rows] == [10.0, 30.0]
    for r in rows:  # RMS >= MAE (Jensen); L2 = RMS * sqrt(window)
        assert np.isfinite(r["MAE_kV2"]) and r["RMS_kV2"] >= r["MAE_kV2"] - 1e-12
        assert r["L2_kV2_sqrt_s"] == pytest.approx(r["RMS_kV2"] * np.sqrt(WINDOW + STEP))
    # With the horizon = window the first applied move equals the OCP's.
    first = results[loops[30.0].key]["result"]["trace"]["u_kV2"][0]
    assert first == pytest.approx(gt.u[1], abs=1e-4)


# ------------------------------------------------------------------------------------------
# Pareto front
# ------------------------------------------------------------------------------------------
def test_paper_weights():
    assert len(PAPER_W2) == 17 and PAPER_W2[0] == 0.01 and PAPER_W2[-1] == 0.99
    assert list(PAPER_W2) == sorted(PAPER_W2)


def test_pareto_front_is_monotone(tmp_path):
    cases = pareto_cases([WAVE], [0.05, 0.5, 0.95], duration_s=WINDOW, t0=T0, horizon_s=20.0,
                         step_s=STEP, mpc_options=VM)
    rows = front_rows(cases, sweep.run_cases(cases.values(), tmp_path, jobs=1))
    j2 = [r["J2"] for r in rows]
    assert j2[0] > 0 and j2[0] > j2[-1]
    assert is_monotone(rows)
    assert not is_monotone([{**rows[0], "w2": 0.99}, *rows[1:]])


# ------------------------------------------------------------------------------------------
# sweep machinery
# ------------------------------------------------------------------------------------------
def test_a_sea_schedule_is_keyed_by_its_contents_and_a_stationary_case_keeps_its_key(
        tmp_path):
    stationary = sweep.closed_loop_case(Scenario(wave=WaveSpec(seed=2)), "x")
    assert "sea_schedule" not in stationary.config["scenario"]["wave"]
    assert "sea_schedule_sha256" not in stationary.config["scenario"]["wave"]
    path = tmp_path / "sea.csv"
    path.write_text("t_s,Hs_m,Tp_s\n0,0.3,10\n100,0.4,12\n")
    scheduled = Scenario(wave=WaveSpec(seed=2, sea_schedule=str(path)))
    case = sweep.closed_loop_case(scheduled, "x")
    assert case.key != stationary.key and case.config["scenario"]["wave"]["sea_schedule_sha256"]
    assert sweep.scenario_of(case.config) == scheduled
    assert sweep.scenario_of(stationary.config) == Scenario(wave=WaveSpec(seed=2))
    ocp = sweep.ocp_case(scheduled.wave, 0.0, 20.0, 0.5, (0.6, 0.4), "x")
    assert sweep._wave_spec_of(ocp.config["wave"]) == scheduled.wave
    path.write_text("t_s,Hs_m,Tp_s\n0,0.3,10\n100,0.5,12\n")  # other contents, same path
    assert sweep.closed_loop_case(scheduled, "x").key != case.key
    with pytest.raises(sweep.SweepError, match=r"sea schedule .*sea.csv.* has other contents"):
        sweep.scenario_of(case.config)


def test_case_key_depends_on_the_whole_configuration():
    a, b, _ = _tiny_cases()
    assert a.key != b.key
    assert a.key == _tiny_cases()[0].key
    relabelled = sweep.Case(a.kind, "another label", a.config)
    assert relabelled.key == a.key  # the label is not part of the configuration
    other_solver = sweep.closed_loop_case(
        sweep.scenario_of(a.config), "x", mpc_options={**VM, "tol": 1e-6})
    assert other_solver.key != a.key
    # Defaults are part of the key: naming the default explicitly is the same case, and a
    # change of a default (e.g. the solver) would give new keys instead of stale results.
    scen = sweep.scenario_of(a.config)
    implicit = sweep.closed_loop_case(scen, "x")
    explicit = sweep.closed_loop_case(scen, "x", mpc_options={"solver": MpcConfig().solver})
    assert implicit.key == explicit.key and implicit.config["mpc"]["solver"] == MpcConfig().solver


def test_sweep_resumes_and_recomputes_missing_or_corrupt_results(tmp_path):
    cases = _tiny_cases()
    first = sweep.run_cases(cases, tmp_path, jobs=1)
    assert sorted(_executions(tmp_path)) == sorted(c.key for c in cases)
    # A rerun computes nothing.
    again = sweep.run_cases(cases, tmp_path, jobs=1)
    assert len(_executions(tmp_path)) == 3
    assert again[cases[0].key] == first[cases[0].key]  # the stored document itself
    # Delete one result and corrupt another: exactly those two are recomputed.
    sweep.result_path(tmp_path, cases[0]).unlink()
    sweep.result_path(tmp_path, cases[1]).write_text('{"key": "trunc')
    progress = []
    redone = sweep.run_cases(cases, tmp_path, jobs=1,
                             progress=lambda *a: progress.append(a))
    runs = _executions(tmp_path)
    assert len(runs) == 5 and sorted(runs[3:]) == sorted([cases[0].key, cases[1].key])
    assert progress[0] == (1, 3, 1, "stored results") and progress[-1][:2] == (3, 3)
    for case in cases:
        assert _figures(redone[case.key]) == _figures(first[case.key])
        assert json.loads(sweep.result_path(tmp_path, case).read_text())["key"] == case.key
    # A file of another configuration under this key's name is not accepted.
    doc = json.loads(sweep.result_path(tmp_path, cases[2]).read_text())
    doc["case"]["config"]["scenario"]["w2"] = 0.123
    sweep.result_path(tmp_path, cases[2]).write_text(json.dumps(doc))
    assert sweep.load_result(tmp_path, cases[2]) is None
    assert not list((tmp_path / "cases").glob("*.tmp"))


def test_process_pool_gives_the_same_results(tmp_path):
    cases = _tiny_cases(2)
    pooled = sweep.run_cases(cases, tmp_path / "pool", jobs=2)
    local = sweep.run_cases(cases, tmp_path / "local", jobs=1)
    assert len(_executions(tmp_path / "pool")) == 2
    for case in cases:
        assert _figures(pooled[case.key]) == _figures(local[case.key])


def test_failed_case_is_reported_and_the_others_are_stored(tmp_path):
    good = _tiny_cases(1)[0]
    bad = sweep.closed_loop_case(
        Scenario(wave=WAVE, duration_s=600.0, horizon_s=3.0, step_s=1.0, plant="nominal",
                 t0=T0), label="beyond the record", mpc_options=VM)
    with pytest.raises(sweep.SweepError, match="beyond the record"):
        sweep.run_cases([good, bad], tmp_path, jobs=1)
    assert sweep.load_result(tmp_path, good) is not None
    assert sweep.load_result(tmp_path, bad) is None


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, scheduler_port=0)
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def test_dask_gives_the_same_results_as_the_local_pool(tmp_path, dask_client):
    cases = _tiny_cases(2)
    remote = sweep.run_cases(cases, tmp_path / "dask", dask_client=dask_client)
    local = sweep.run_cases(cases, tmp_path / "local", jobs=1)
    for case in cases:
        assert _figures(remote[case.key]) == _figures(local[case.key])
    assert sorted(_executions(tmp_path / "dask")) == sorted(c.key for c in cases)
    # By scheduler address, as the command line does; everything is reused now.
    again = sweep.run_cases(cases, tmp_path / "dask",
                            dask_scheduler=dask_client.scheduler.address)
    assert len(_executions(tmp_path / "dask")) == 2
    assert again.keys() == remote.keys()


#: The excerpt's seed 4 with the causal forecast.
AR = WaveSpec(record=RECORD, column="seed_4_Nm", forecast="ar", ar_order=16,
              ar_refit_interval_s=10.0)


def _forecast_scenario(wave: WaveSpec) -> Scenario:
    return Scenario(wave=wave, plant="nominal", horizon_s=10.0, duration_s=5.0)


def test_case_keys_of_perfect_and_noisy_cases_do_not_name_the_forecast_model():
    record = WaveSpec(record=RECORD, column="seed_4_Nm")
    plain = sweep.closed_loop_case(_forecast_scenario(record), "x")
    noisy = sweep.closed_loop_case(_forecast_scenario(WaveSpec(forecast_error=0.1)), "x")
    ar = sweep.closed_loop_case(_forecast_scenario(AR), "x")
    for case in (plain, noisy):
        assert not {"forecast", "ar_order"} & set(case.config["scenario"]["wave"])
    assert ar.config["scenario"]["wave"]["forecast"] == "ar"
    assert ar.config["scenario"]["wave"]["ar_order"] == 16
    assert sweep.scenario_of(ar.config).wave == AR
    assert sweep.scenario_of(noisy.config).wave == WaveSpec(forecast_error=0.1)
