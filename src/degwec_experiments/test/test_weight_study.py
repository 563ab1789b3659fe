"""The weight study's tables on hand-made results: damage at t_bd, the band, the best
admissible fixed weight, the per-supervisor summary (no closed loop is run)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from degwec_experiments.sweep import Case
from degwec_experiments.weight_study import (
    BAND,
    adaptive_rows,
    damage_at,
    supervisor_summary,
    target_energy_differences,
)


def _case(name: str, t_bd: float) -> Case:
    return Case("closed_loop", name, {"scenario": {"target_time_s": t_bd}, "name": name})


def _result(j2_end: float, energy: float, t_end: float = 100.0) -> dict:
    t = np.linspace(1.0, t_end, 100)
    return {"result": {
        "summary": {"J1_MJ": -energy, "final_index": 7, "index_changes": 3,
                    "solve_ms": {"median": 4.0}},
        "trace": {"time_s": list(t), "J2": list(j2_end * t / t_end)}}}


def test_damage_at_interpolates_in_the_trace():
    trace = {"time_s": [1.0, 2.0, 3.0], "J2": [0.1, 0.3, 0.4]}
    assert damage_at(trace, 2.5) == pytest.approx(0.35)
    assert damage_at(trace, 9.0) == 0.4  # after the run: the last value
    assert math.isnan(damage_at({"time_s": [], "J2": []}, 1.0))


def test_rows_band_and_best_admissible_fixed_weight():
    cases = {("sea", "budget", 0.3): _case("a", 100.0),
             ("sea", "heuristic", 0.3): _case("b", 100.0),
             ("sea", "budget", 0.5): _case("c", 50.0)}   # t_bd at half the run
    results = {cases[("sea", "budget", 0.3)].key: _result(0.29, 10.0),
               cases[("sea", "heuristic", 0.3)].key: _result(0.25, 9.9),
               cases[("sea", "budget", 0.5)].key: _result(1.0, 11.0)}
    front = [{"wave": "sea", "w2": 0.2, "J2": 0.35, "energy_MJ": 10.5},   # over J_d 0.3
             {"wave": "sea", "w2": 0.4, "J2": 0.28, "energy_MJ": 9.95},   # best within 0.3
             {"wave": "sea", "w2": 0.6, "J2": 0.20, "energy_MJ": 9.5},
             {"wave": "other", "w2": 0.4, "J2": 0.1, "energy_MJ": 99.0}]  # another sea
    rows = {(r["supervisor"], r["J_d"]): r for r in adaptive_rows(cases, results, front)}
    budget = rows[("budget", 0.3)]
    assert budget["J2_tbd"] == pytest.approx(0.29)
    assert budget["in_band"] == "yes" and budget["best_fixed_w2"] == 0.4
    assert budget["gain_over_best_fixed_pct"] == pytest.approx(100 * (10.0 - 9.95) / 9.95)
    heuristic = rows[("heuristic", 0.3)]
    assert heuristic["in_band"] == "no"   # 0.25 / 0.3 = 0.83 < 0.9
    assert heuristic["J2_over_Jd_pct"] == pytest.approx(100 * (0.25 - 0.3) / 0.3)
    assert heuristic["gain_over_best_fixed_pct"] < 0
    half = rows[("budget", 0.5)]
    assert half["J2_tbd"] == pytest.approx(0.5, rel=0.02)  # at t_bd = 50 s, not at the end
    assert half["best_fixed_w2"] == 0.2                    # 0.35 <= 0.5 with the most energy
    summary = {r["supervisor"]: r for r in supervisor_summary(list(rows.values()))}
    assert summary["budget"]["runs"] == 2 and summary["heuristic"]["runs"] == 1
    assert summary["heuristic"]["beats_best_fixed"] == "0/1"
    assert summary["budget"]["over_budget"] == 0
    assert summary["heuristic"]["J2_over_Jd_pct_max"] == pytest.approx(-16.667, abs=1e-3)


def test_rows_without_a_front_and_over_budget():
    cases = {("sea", "budget", 0.3): _case("a", 100.0)}
    results = {cases[("sea", "budget", 0.3)].key: _result(0.3 * (BAND[1] + 0.01), 10.0)}
    (row,) = adaptive_rows(cases, results, front=None)
    assert row["in_band"] == "no" and math.isnan(row["gain_over_best_fixed_pct"])
    (summary,) = supervisor_summary([row])
    assert summary["over_budget"] == 1 and summary["beats_best_fixed"] == "0/0"
    assert math.isnan(summary["gain_pct_mean"])


def test_target_energy_differences_per_sea_and_supervisor():
    rows = [{"wave": "s", "supervisor": "budget", "J_d": 0.3, "energy_MJ": 9.0},
            {"wave": "s", "supervisor": "budget", "J_d": 0.5, "energy_MJ": 10.0},
            {"wave": "s", "supervisor": "heuristic", "J_d": 0.3, "energy_MJ": 9.0}]
    assert target_energy_differences(rows) == {("s", "budget"): pytest.approx(10.0)}
