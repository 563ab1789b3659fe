"""``degwec forecast-study``: closed loops with perfect, noisy and AR forecasts (the cases and
rows are tested in ``src/degwec_experiments/test/test_forecast_cases.py``).

Tiny runs on the shipped record excerpt from t0 = 100 s, with AR settings small enough that
the AR model is fitted after a few seconds, on CasADi's virtual machine (no C compilation).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
from helpers import run_degwec

from degwec_experiments.forecast_study import FORECAST_MODELS, skill_bands
from degwec_experiments.sweep import EXECUTION_LOG

RECORD = str(Path(__file__).parent / "data" / "wave_records_excerpt.csv")
T0 = 100.0
AR = ["--ar-order", "2", "--ar-window", "10", "--ar-refit-interval", "2"]


def _executions(out: Path) -> list[str]:
    log = out / EXECUTION_LOG
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


def _study(out: Path, *extra: str) -> int:
    return run_degwec(["forecast-study", "--wave-record", RECORD, "--wave-columns", "seed_1_Nm",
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
    assert "ar forecast: its most energy at horizon" in printed
    assert "perfect forecast: its most energy at horizon" in printed  # every model, named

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


@pytest.mark.parametrize(("argv", "expected"), [
    (["--forecast-error", "-0.1"], "--forecast-error -0.1"),
    (["--horizons", "0,5"], "horizon 0.0"),
    (["--w2", "1.5"], "--w2 1.5"),
    (["--ar-order", "0"], "--ar-order 0"),
    (["--ar-window", "1"], "--ar-window 1.0: expected >= 3 s = 3 x --ar-order x "
                           "--ar-fit-interval"),
    (["--duration", "7.5"], "--duration 7.5: expected a multiple of --step"),
    (["--horizons", "2.5"], "--horizons 2.5: expected a multiple of --step"),
    (["--skill-from", "8"], "--skill-from 8.0"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, capsys, argv, expected):
    assert _study(tmp_path / "bad", *argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1, err
    assert not (tmp_path / "bad" / "forecast_study.csv").exists()


def test_unknown_forecast_model_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        run_degwec(["forecast-study", "--forecasts", "perfect,oracle"])
    assert exc.value.code == 2
    assert "'perfect,oracle': expected comma-separated forecast models" in \
        capsys.readouterr().err
