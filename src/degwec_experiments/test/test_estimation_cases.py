"""The estimation study's cases and table: case keys per sensor set, model and mismatch, the
full-information reference of each case, the plant's sub-steps per sensor rate, mismatch
texts, the rows of hand-made results and of computed cases (the ``degwec estimation-study``
command is tested in the repository's ``tests/test_estimation_study.py``).

Tiny runs on the shipped record excerpt from t0 = 100 s, on CasADi's virtual machine.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from degwec_experiments.estimation_study import (
    FULL_INFORMATION,
    ROW_COLUMNS,
    SENSOR_SETS,
    SUMMARY_COLUMNS,
    CaseId,
    estimation_cases,
    mismatch_label,
    parse_mismatch,
    study_rows,
    substeps_for,
    summary_rows,
)
from degwec_experiments.sweep import closed_loop_case, run_cases, scenario_of
from degwec_plant.wave_spec import WaveSpec

#: the published-record excerpt of the repository (``tests/data``; its source is stated there)
RECORD = str(Path(__file__).resolve().parents[3] / "tests" / "data"
             / "wave_records_excerpt.csv")
WAVE = WaveSpec(record=RECORD, column="seed_1_Nm")
T0 = 100.0
VM = {"codegen": "none"}
C0 = (("capacitance_C0", 1.1),)


def _study(**kw):
    options = dict(duration_s=4.0, t0=T0, horizon_s=3.0, step_s=1.0, mpc_options=VM)
    options.update(kw)
    return estimation_cases([WAVE], **options)


def test_substeps_are_a_multiple_of_the_samples_per_period_and_at_least_ten():
    assert substeps_for(SENSOR_SETS["default"], 0.5) == 10
    assert substeps_for(SENSOR_SETS["2hz"], 0.5) == 10
    assert substeps_for(SENSOR_SETS["50hz"], 0.5) == 25
    assert substeps_for(SENSOR_SETS["100hz"], 0.5) == 50
    assert substeps_for(SENSOR_SETS["default"], 1.0) == 20
    assert substeps_for(SENSOR_SETS["2hz"], 2.0) == 12


def test_mismatch_texts():
    assert parse_mismatch("none") == () and parse_mismatch(" ") == ()
    assert parse_mismatch("capacitance_C0=1.1") == C0
    both = parse_mismatch("capacitance_C0=1.1+stiffness=0.9")
    assert both == (("capacitance_C0", 1.1), ("stiffness", 0.9))
    assert mismatch_label(both) == "capacitance_C0=1.1+stiffness=0.9"
    assert mismatch_label(()) == "none"
    for bad, named in (("C0=1.1", "C0"), ("stiffness=-1", "stiffness=-1"),
                       ("stiffness", "stiffness"), ("damping=x", "damping=x")):
        with pytest.raises(ValueError, match=named):
            parse_mismatch(bad)


def test_every_case_has_its_full_information_twin_and_keys_follow_the_settings():
    study = _study(sensor_sets=["default", "angle-only", "2hz"], models=["ho", "rw"],
                   forecasts=["perfect", "ar"], mismatches=[(), C0], step_s=0.5)
    assert len(study.cases) == 3 * 2 * 2 * 2
    # the references: one per forecast and mismatch (the sensor sets integrate alike here)
    assert len(study.all_cases()) == len(study.cases) + 2 * 2
    assert len({c.key for c in study.cases.values()}) == len(study.cases)
    for case_id, case in study.cases.items():
        scenario = scenario_of(case.config)
        assert scenario.estimator == "kf" and scenario.estimator_model == case_id.model
        sensors = SENSOR_SETS[case_id.sensors]
        assert scenario.sensor_rate_hz == sensors.rate_hz
        assert scenario.velocity_noise_deg_s == sensors.velocity_noise_deg_s
        assert scenario.plant == "fine"
        assert mismatch_label(scenario.plant_params) == case_id.mismatch
        assert scenario.wave.forecast == case_id.forecast
        reference = study.reference(case_id)
        # the reference is the same scenario with full information, under the key the
        # sweep gives any full-information case (the estimator fields left out)
        twin = dataclasses.replace(scenario, estimator="none")
        assert reference.key == closed_loop_case(twin, "", mpc_options=VM).key
        assert "estimator" not in reference.config["scenario"]
        assert "sensor_rate_hz" not in reference.config["scenario"]
        assert ("plant_params" in reference.config["scenario"]) == (case_id.mismatch != "none")
    ids = list(study.cases)
    assert study.reference(ids[0]).key == study.reference(
        ids[0]._replace(model="rw", sensors="2hz")).key
    # a sensor set that integrates the plant otherwise has a reference of its own
    fast = _study(sensor_sets=["default", "50hz"], models=["ho"], forecasts=["perfect"],
                  step_s=0.5, duration_s=2.0, horizon_s=2.0)
    refs = {case_id.sensors: fast.reference(case_id).key for case_id in fast.cases}
    assert refs["default"] != refs["50hz"]
    # the same settings give the same keys; another model only changes its own
    again = _study(sensor_sets=["default"], models=["ho"], forecasts=["perfect"], step_s=0.5)
    first = CaseId("seed_1", "default", "ho", "perfect", "none")
    assert again.cases[first].key == study.cases[first].key


def test_unknown_names_are_refused_naming_them():
    for kw, named in ((dict(sensor_sets=["fast"]), "fast"), (dict(models=["kf"]), "kf"),
                      (dict(forecasts=["noisy"]), "noisy"), (dict(sensor_sets=[]), "sensor")):
        with pytest.raises(ValueError, match=named):
            _study(**kw)


def _summary(j1, j2, nrmse=None, cost=None, solve=10.0, restarts=0):
    out = {"J1_MJ": j1, "J2": j2, "solve_ms": {"median": solve}, "fallbacks": 0}
    if nrmse is not None:
        out["estimation"] = {"excitation_nrmse": nrmse, "theta_rmse_rad": math.radians(0.01),
                             "delta_rmse_rad_s": math.radians(0.1), "z_nrmse": [0.1, 0.3, 0.2],
                             "cost_ms": {"median": cost}, "invalid_steps": 3,
                             "restarts": restarts}
    return {"result": {"summary": out}}


def test_rows_relate_each_case_to_its_reference():
    study = _study(sensor_sets=["default", "2hz"], models=["ho"], forecasts=["ar"], step_s=0.5)
    ids = sorted(study.cases, key=lambda c: c.sensors != "default")
    results = {study.reference(ids[0]).key: _summary(-2.0, 0.5)}
    results[study.cases[ids[0]].key] = _summary(-1.96, 0.51, nrmse=0.04, cost=0.5)
    results[study.cases[ids[1]].key] = _summary(-1.5, 0.4, nrmse=0.2, cost=0.2, restarts=1)
    rows = study_rows(study, results)
    assert [(r["sensors"], r["model"]) for r in rows] == [
        (FULL_INFORMATION, FULL_INFORMATION), ("default", "ho"), ("2hz", "ho")]
    for r in rows:
        assert list(r)[:5] == list(CaseId._fields) and set(ROW_COLUMNS) <= set(r)
    ref, default, slow = rows
    assert ref["energy_rel_full"] == 1.0 and ref["damage_rel_full"] == 1.0
    assert math.isnan(ref["excitation_nrmse"]) and math.isnan(ref["cost_pct_of_solve"])
    assert default["energy_rel_full"] == pytest.approx(0.98)
    assert default["damage_rel_full"] == pytest.approx(1.02)
    assert default["cost_pct_of_solve"] == pytest.approx(5.0)
    assert default["theta_rmse_deg"] == pytest.approx(0.01)
    assert default["delta_rmse_deg_s"] == pytest.approx(0.1)
    assert default["z_nrmse_max"] == 0.3 and default["invalid_steps"] == 3
    assert slow["energy_rel_full"] == pytest.approx(0.75) and slow["restarts"] == 1
    summary = summary_rows(rows)
    assert [s["sensors"] for s in summary] == ["default", "2hz"]
    for s in summary:
        assert list(s) == list(SUMMARY_COLUMNS)
    assert summary[0]["seas"] == 1 and summary[0]["excitation_nrmse_max"] == 0.04
    # a reference that harvests nothing or takes no damage: no ratio
    results[study.reference(ids[0]).key] = _summary(0.1, 0.0)
    bare = study_rows(study, results)[1]
    assert math.isnan(bare["energy_rel_full"]) and math.isnan(bare["damage_rel_full"])


def test_rows_of_computed_cases(tmp_path):
    # 64 s at 1 s steps: the estimator's scores start 60 s into the run
    study = _study(sensor_sets=["2hz"], models=["ho"], forecasts=["perfect"],
                   duration_s=64.0, horizon_s=2.0)
    results = run_cases(study.all_cases(), tmp_path, jobs=1)
    ref, row = study_rows(study, results)
    s = results[study.cases[CaseId("seed_1", "2hz", "ho", "perfect", "none")].key][
        "result"]["summary"]
    assert row["excitation_nrmse"] == s["estimation"]["excitation_nrmse"]
    assert 0.0 < row["excitation_nrmse"] < 1.0
    assert row["energy_MJ"] == -s["J1_MJ"] and row["J2"] == s["J2"]
    if ref["energy_MJ"] > 0:
        assert row["energy_rel_full"] == pytest.approx(row["energy_MJ"] / ref["energy_MJ"])
    else:  # no harvest to compare with
        assert math.isnan(row["energy_rel_full"])
    if ref["J2"] > 0:
        assert row["damage_rel_full"] == pytest.approx(row["J2"] / ref["J2"])
    else:  # no damage to compare with
        assert math.isnan(row["damage_rel_full"])
    assert row["estimator_ms_median"] == s["estimation"]["cost_ms"]["median"] > 0
    assert ref["sensors"] == FULL_INFORMATION and "estimation" not in results[
        study.reference(CaseId("seed_1", "2hz", "ho", "perfect", "none")).key][
        "result"]["summary"]


def test_estimator_w2_moves_only_the_loops_from_measurements():
    same = _study(sensor_sets=["default"], models=["ho"], forecasts=["ar"])
    moved = _study(sensor_sets=["default"], models=["ho"], forecasts=["ar"], estimator_w2=0.385)
    (case_id,) = moved.cases
    assert scenario_of(moved.cases[case_id].config).w2 == 0.385
    assert scenario_of(moved.reference(case_id).config).w2 == 0.4
    # the reference is the same case as in a study at equal weights; the loop is another
    assert moved.reference(case_id).key == same.reference(case_id).key
    assert moved.cases[case_id].key != same.cases[case_id].key
    with pytest.raises(ValueError, match="estimator_w2 = 1.5"):
        _study(estimator_w2=1.5)
