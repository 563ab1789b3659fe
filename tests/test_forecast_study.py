"""``degwec forecast-study``: closed loops with perfect, noisy and AR forecasts.

Tiny runs on the shipped record excerpt from t0 = 100 s, with AR settings small enough that
the AR model is fitted after a few seconds, on CasADi's virtual machine (no C compilation).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from degwec_experiments import sweep
from degwec_experiments.forecast_study import (
    FORECAST_MODELS,
    forecast_cases,
    run_skill,
    skill_bands,
    study_rows,
)
from degwec_experiments.sweep import EXECUTION_LOG, run_cases
from degwec_plant.wave_spec import WaveSpec

RECORD = str(Path(__file__).parent / "data" / "wave_records_excerpt.csv")
WAVE = WaveSpec(record=RECORD, column="seed_1_Nm")
T0 = 100.0
AR = ["--ar-order", "2", "--ar-window", "10", "--ar-refit-interval", "2"]
AR_OPTIONS = {"order": 2, "window_s": 10.0, "refit_interval_s": 2.0}
VM = {"codegen": "none"}


def _degwec(argv: list[str]) -> int:
    from degwec_cli.main import main

    return main(argv)


def _executions(out: Path) -> list[str]:
    log = out / EXECUTION_LOG
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


def _study(out: Path, *extra: str) -> int:
    return _degwec(["forecast-study", "--wave-record", RECORD, "--wave-columns", "seed_1_Nm",
                    "--t0", str(T0), "--duration", "8", "--step", "1", "--horizons", "3,5",
                    "--forecast-error", "0.5", *AR, "--jobs", "1", "--mpc-option",
                    "codegen=none", "--out", str(out), "--quiet", *extra])


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _same(text: str, value) -> bool:
    if isinstance(value, float):
        return (math.isnan(value) and text == "nan") or float(text) == value
    return text == str(value)


def test_forecast_study_end_to_end_resumes_and_its_table_is_consistent(tmp_path, capsys):
    out = tmp_path / "fs"
    assert _study(out) == 0
    for name in ("forecast_study.csv", "forecast_study.json", "forecast_study.png",
                 "forecast_skill.png"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "forecast_damage.png").exists()  # only with --adaptive
    assert len(_executions(out)) == 3 * 2
    printed = capsys.readouterr().out
    assert "most energy with the ar forecast at horizon" in printed

    rows = json.loads((out / "forecast_study.json").read_text())
    table = _csv_rows(out / "forecast_study.csv")
    assert len(rows) == len(table) == 6
    for row, line in zip(rows, table, strict=True):
        assert set(row) == set(line)
        assert all(_same(line[c], row[c]) for c in row), (row, line)
    assert [(r["forecast"], r["horizon_s"]) for r in rows] == [
        (m, h) for m in FORECAST_MODELS for h in (3.0, 5.0)]
    bands = skill_bands(rows)
    assert bands and bands[0].startswith("0-")
    by = {(r["forecast"], r["horizon_s"]): r for r in rows}
    for h in (3.0, 5.0):
        perfect = by[("perfect", h)]
        assert perfect["energy_rel_perfect"] == 1.0 and perfect["energy_diff_pct"] == 0.0
        assert perfect["objective_diff_pct"] == 0.0
        for model in ("noisy", "ar"):
            other = by[(model, h)]
            assert perfect["energy_MJ"] > 0
            assert other["energy_rel_perfect"] == other["energy_MJ"] / perfect["energy_MJ"]
            assert other["energy_diff_pct"] == pytest.approx(
                100.0 * (other["energy_rel_perfect"] - 1.0), rel=1e-9, abs=1e-9)
            assert other["objective"] == pytest.approx(0.6 * other["J1_MJ"]
                                                       + 0.4 * other["J2"], abs=0, rel=1e-15)
        skills = [perfect[f"skill_{b.replace(' ', '')}"] for b in bands]
        scored = [s for s in skills if not math.isnan(s)]
        assert scored and all(s == 1.0 for s in scored)  # the perfect forecast is the truth
        for model in ("noisy", "ar"):  # each model's own forecast reached the loop
            other = [by[(model, h)][f"skill_{b.replace(' ', '')}"] for b in bands]
            assert any(s < 1.0 for s in other) and all(s < 1.0 for s in other
                                                       if not math.isnan(s)), model

    before = (out / "forecast_study.json").read_text()
    assert _study(out) == 0  # resumed: nothing new is computed, the same table
    assert len(_executions(out)) == 6
    assert (out / "forecast_study.json").read_text() == before


def test_adaptive_study_tracks_damage_at_t_bd(tmp_path):
    out = tmp_path / "adaptive"
    assert _study(out, "--adaptive", "--target", "0.001", "--target-time", "6",
                  "--eval-every", "2", "--forecasts", "ar", "--no-plots") == 0
    rows = json.loads((out / "forecast_study.json").read_text())
    assert {r["forecast"] for r in rows} == {"perfect", "ar"}  # perfect: the reference
    results = {}
    for path in (out / "cases").glob("*.json"):
        doc = json.loads(path.read_text())
        results[doc["case"]["label"]] = doc["result"]
    for r in rows:
        assert r["J_d"] == 0.001 and r["t_bd_s"] == 6.0
        label = next(k for k in results if k.startswith(f"{r['forecast']} forecast, horizon "
                                                        f"{r['horizon_s']:g} s"))
        trace = results[label]["trace"]
        at = trace["time_s"].index(T0 + 6.0)
        assert r["J2_at_t_bd"] == trace["J2"][at]
        assert r["J2_at_t_bd_over_Jd_pct"] == pytest.approx(
            100.0 * (r["J2_at_t_bd"] - 0.001) / 0.001, rel=1e-12)
        assert r["final_index"] == trace["weight_index"][-1]
    assert _study(tmp_path / "plots", "--adaptive", "--target", "0.001", "--eval-every", "2",
                  "--horizons", "3", "--forecasts", "perfect") == 0
    assert (tmp_path / "plots" / "forecast_damage.png").stat().st_size > 0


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


@pytest.mark.parametrize(("argv", "expected"), [
    (["--forecast-error", "-0.1"], "--forecast-error -0.1"),
    (["--horizons", "0,5"], "horizon 0.0"),
    (["--w2", "1.5"], "w2 = 1.5"),
    (["--ar-order", "0"], "order"),
    (["--ar-window", "1"], "window_s = 1.0"),
    (["--duration", "7.5"], "duration_s = 7.5"),
    (["--skill-from", "8"], "--skill-from 8.0"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, capsys, argv, expected):
    assert _study(tmp_path / "bad", *argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1, err
    assert not (tmp_path / "bad" / "forecast_study.csv").exists()


def test_unknown_forecast_model_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        _degwec(["forecast-study", "--forecasts", "perfect,oracle"])
    assert exc.value.code == 2
    assert "'perfect,oracle': expected comma-separated forecast models" in \
        capsys.readouterr().err
