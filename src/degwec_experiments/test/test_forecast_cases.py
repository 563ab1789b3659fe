"""The forecast study's cases and table: case keys per forecast model, rows of computed cases
and the skill of the forecasts the MPC received (the ``degwec forecast-study`` command is
tested in the repository's ``tests/test_forecast_study.py``).

Tiny runs on the shipped record excerpt from t0 = 100 s, on CasADi's virtual machine.
"""

from __future__ import annotations

from pathlib import Path

from degwec_experiments import sweep
from degwec_experiments.forecast_study import (
    FORECAST_MODELS,
    forecast_cases,
    run_skill,
    study_rows,
)
from degwec_experiments.sweep import run_cases
from degwec_plant.wave_spec import WaveSpec

#: the published-record excerpt of the repository (``tests/data``; its source is stated there)
RECORD = str(Path(__file__).resolve().parents[3] / "tests" / "data"
             / "wave_records_excerpt.csv")
WAVE = WaveSpec(record=RECORD, column="seed_1_Nm")
T0 = 100.0
AR_OPTIONS = {"order": 2, "window_s": 10.0, "refit_interval_s": 2.0}
VM = {"codegen": "none"}


def test_case_keys_depend_only_on_the_settings_of_their_model():
    def keys(**kw):
        cases = forecast_cases([WAVE], [3.0], duration_s=4.0, t0=T0, step_s=1.0,
                               mpc_options=VM, **kw)
        return {m: c.key for (_, m, _), c in cases.items()}

    base = keys()
    assert set(base) == set(FORECAST_MODELS)
    other_ar = keys(ar_options={"order": 8})
    other_error = keys(forecast_error=0.2)
    assert other_ar["perfect"] == base["perfect"] and other_ar["noisy"] == base["noisy"]
    assert other_ar["ar"] != base["ar"]
    assert other_error["perfect"] == base["perfect"] and other_error["ar"] == base["ar"]
    assert other_error["noisy"] != base["noisy"]
    assert set(keys(models=["noisy"])) == {"perfect", "noisy"}


def test_rows_of_computed_cases_and_the_skill_of_the_forecasts_the_mpc_received(tmp_path):
    cases = forecast_cases([WAVE], [3.0], ["perfect", "ar"], duration_s=12.0, t0=T0,
                           step_s=1.0, w2=0.1, ar_options=AR_OPTIONS, mpc_options=VM)
    results = run_cases(list(cases.values()), tmp_path, jobs=1)
    rows = study_rows(cases, results, w2=0.1)
    assert [r["forecast"] for r in rows] == ["perfect", "ar"]
    for r in rows:
        case = cases[(r["wave"], r["forecast"], 3.0)]
        s = results[case.key]["result"]["summary"]
        assert r["J1_MJ"] == s["J1_MJ"] and r["J2"] == s["J2"]
        assert r["energy_MJ"] == -s["J1_MJ"]
        assert r["objective"] == 0.9 * s["J1_MJ"] + 0.1 * s["J2"]
        # Pooled like the loop's summary (the last N + 1 forecasts), the forecasts made again
        # score exactly as those the MPC received; the rows pool the whole run.
        scenario = sweep.scenario_of(case.config)
        assert run_skill(scenario, window=4) == s["forecast_skill"]
        assert r["skill_0-3s"] == run_skill(scenario)["0-3s"]
    assert rows[0]["skill_0-3s"] == 1.0
    ar = sweep.scenario_of(cases[(rows[1]["wave"], "ar", 3.0)].config)
    assert 0.0 < rows[1]["skill_0-3s"] < 1.0
    assert rows[1]["skill_0-3s"] != run_skill(ar, window=4)["0-3s"]
    # 12 forecasts, those of k = 0..8 scored (N = 3); from 5 s on: k = 5..8, the last N + 1
    # scored, which the summary pools
    assert run_skill(ar, skill_from_s=5.0) == s["forecast_skill"]
    later = study_rows(cases, results, w2=0.1, skill_from_s=5.0)
    assert later[1]["skill_0-3s"] == s["forecast_skill"]["0-3s"]
