"""Adaptive weight study: the weight-index supervisor for several seas and damage targets.

Each (wave, J_d) pair is one closed loop with the paper's heuristic (evaluation every 25 s,
target time t_bd); the fixed-weight front of the same sea (:mod:`.pareto`) is the yardstick:
the adaptive run should keep its damage near J_d and harvest at least as much as every fixed
weight whose damage stays within J_d.

Public API
----------
adaptive_cases(waves, targets, duration_s, target_time_s, ...) -> {(wave label, J_d): Case}
adaptive_rows(cases, results, front_rows=None) -> list of row dicts (TABLE_COLUMNS)
target_energy_differences(rows) -> {wave: % energy difference between the lowest and highest
                                    target}
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from degwec_bringup.experiments.sweep import Case, closed_loop_case, wave_name
from degwec_plant.scenario import Scenario, WaveSpec

__all__ = ["adaptive_cases", "adaptive_rows", "target_energy_differences", "TABLE_COLUMNS"]

TABLE_COLUMNS = ("wave", "J_d", "J2", "J2_over_Jd_pct", "J2_max_over_Jd_pct", "energy_MJ",
                 "final_index", "index_changes", "best_fixed_w2", "best_fixed_J2",
                 "best_fixed_energy_MJ", "gain_over_best_fixed_pct", "solve_ms_median")


def adaptive_cases(waves: Sequence[WaveSpec], targets: Sequence[float], *,
                   duration_s: float, target_time_s: float, t0: float = 0.0,
                   horizon_s: float = 60.0, step_s: float = 0.5, plant: str = "nominal",
                   eval_every_s: float = 25.0, initial_index: int = 6, n_weights: int = 15,
                   supervisor: str = "heuristic",
                   mpc_options: Mapping[str, Any] | None = None,
                   ros: bool = False) -> dict[tuple[str, float], Case]:
    """One adaptive closed-loop case per (wave, J_d), supervised by the rule ``supervisor``."""
    cases = {}
    for wave in waves:
        for target in targets:
            scenario = Scenario(
                wave=wave, duration_s=duration_s, horizon_s=horizon_s, step_s=step_s,
                plant=plant, t0=t0, index=initial_index, adaptive=True,
                damage_target=float(target), target_time_s=target_time_s,
                eval_every_s=eval_every_s, n_weights=n_weights, supervisor=supervisor)
            rule = "" if supervisor == "heuristic" else f" {supervisor}"
            cases[(wave_name(wave), float(target))] = closed_loop_case(
                scenario,
                label=f"adaptive{rule} J_d={target:g} {wave_name(wave)} {duration_s:g} s",
                mpc_options=mpc_options, ros=ros)
    return cases


def adaptive_rows(cases: Mapping[tuple[str, float], Case],
                  results: Mapping[str, Mapping[str, Any]],
                  front: Sequence[Mapping[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Table rows (see :data:`TABLE_COLUMNS`); the ``best_fixed_*`` columns need ``front``.

    ``best_fixed`` is the fixed weight of the same wave with the most energy among those whose
    damage is at most J_d; the gain is ``(E_adaptive - E_best_fixed) / E_best_fixed`` [%].
    """
    rows = []
    for (label, target), case in sorted(cases.items()):
        res = results[case.key]["result"]
        s = res["summary"]
        j2_max = max(res["trace"]["J2"]) if res["trace"]["J2"] else float("nan")
        row: dict[str, Any] = {
            "wave": label, "J_d": target, "J2": s["J2"],
            "J2_over_Jd_pct": 100.0 * (s["J2"] - target) / target,
            "J2_max_over_Jd_pct": 100.0 * (j2_max - target) / target,
            "energy_MJ": -s["J1_MJ"], "final_index": s["final_index"],
            "index_changes": s["index_changes"], "best_fixed_w2": float("nan"),
            "best_fixed_J2": float("nan"), "best_fixed_energy_MJ": float("nan"),
            "gain_over_best_fixed_pct": float("nan"),
            "solve_ms_median": s["solve_ms"]["median"]}
        admissible = [f for f in (front or []) if f["wave"] == label and f["J2"] <= target]
        if admissible:
            best = max(admissible, key=lambda f: f["energy_MJ"])
            row.update({"best_fixed_w2": best["w2"], "best_fixed_J2": best["J2"],
                        "best_fixed_energy_MJ": best["energy_MJ"],
                        "gain_over_best_fixed_pct": 100.0 * (row["energy_MJ"]
                                                             - best["energy_MJ"])
                        / best["energy_MJ"]})
        rows.append(row)
    return rows


def target_energy_differences(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Per wave: energy of the highest target minus the lowest, relative to the highest [%]."""
    out: dict[str, float] = {}
    by_wave: dict[str, list] = {}
    for r in rows:
        by_wave.setdefault(r["wave"], []).append(r)
    for wave, items in by_wave.items():
        if len(items) < 2:
            continue
        items = sorted(items, key=lambda r: r["J_d"])
        high, low = items[-1]["energy_MJ"], items[0]["energy_MJ"]
        out[wave] = 100.0 * (high - low) / high
    return out
