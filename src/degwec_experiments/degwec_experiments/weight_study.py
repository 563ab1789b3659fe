"""Adaptive weight study: the weight supervisors for several seas and damage targets.

Each (sea, supervisor, J_d) triple is one closed loop (evaluation every 25 s, target time
t_bd); the fixed-weight front of the same sea (:mod:`.pareto`) is the yardstick: an adaptive
run should end near J_d at t_bd (the issue's band: 0.9 J_d to 1.03 J_d) and harvest at least as
much as every fixed weight whose damage stays within J_d.  The seas may be stationary (a seed
or a record column) or change over the run (a sea-state schedule,
:mod:`degwec_plant.sea_schedule`).

Public API
----------
adaptive_cases(waves, targets, duration_s, target_time_s, supervisors=..., ...)
    -> {(wave label, supervisor, J_d): Case}
adaptive_rows(cases, results, front_rows=None) -> list of row dicts (TABLE_COLUMNS)
supervisor_summary(rows) -> one row per supervisor (SUMMARY_COLUMNS)
target_energy_differences(rows) -> {(wave, supervisor): % energy difference between the lowest
                                    and highest target}
sea_state_series(wave, t0, duration_s) -> {"time_s", "Hs_m", "Tp_s"} or None (a record)
damage_at(trace, time_s) -> accumulated damage at a time, interpolated in the trace
BAND
    The band (low, high) of J2(t_bd) / J_d that counts as "used the budget".
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from degwec_experiments.sweep import Case, closed_loop_case, wave_name
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec, make_wave_source
from degwec_system.scenario import Scenario

__all__ = ["adaptive_cases", "adaptive_rows", "supervisor_summary",
           "target_energy_differences", "sea_state_series", "damage_at", "TABLE_COLUMNS",
           "SUMMARY_COLUMNS", "BAND"]

#: J2(t_bd) / J_d inside this band counts as "ended on budget" (the paper allows 3 % over).
BAND = (0.9, 1.03)

TABLE_COLUMNS = ("wave", "supervisor", "J_d", "J2_tbd", "J2_over_Jd_pct", "in_band",
                 "J2_max_over_Jd_pct", "energy_MJ", "final_index", "index_changes",
                 "best_fixed_w2", "best_fixed_J2", "best_fixed_energy_MJ",
                 "gain_over_best_fixed_pct", "solve_ms_median")

SUMMARY_COLUMNS = ("supervisor", "runs", "in_band", "over_budget", "J2_over_Jd_pct_min",
                   "J2_over_Jd_pct_max", "beats_best_fixed", "gain_pct_mean")


def adaptive_cases(waves: Sequence[WaveSpec], targets: Sequence[float], *,
                   duration_s: float, target_time_s: float,
                   supervisors: Sequence[str] = ("heuristic",), t0: float = 0.0,
                   horizon_s: float = 60.0, step_s: float = 0.5, plant: str = "nominal",
                   eval_every_s: float = 25.0, initial_index: int = 6, n_weights: int = 15,
                   mpc_options: Mapping[str, Any] | None = None,
                   ros: bool = False) -> dict[tuple[str, str, float], Case]:
    """One adaptive closed-loop case per (wave, supervisor, J_d)."""
    cases = {}
    for wave in waves:
        for supervisor in supervisors:
            for target in targets:
                scenario = Scenario(
                    wave=wave, duration_s=duration_s, horizon_s=horizon_s, step_s=step_s,
                    plant=plant, t0=t0, index=initial_index, adaptive=True,
                    supervisor=supervisor, damage_target=float(target),
                    target_time_s=target_time_s, eval_every_s=eval_every_s,
                    n_weights=n_weights)
                cases[(wave_name(wave), supervisor, float(target))] = closed_loop_case(
                    scenario, label=f"{supervisor} J_d={target:g} {wave_name(wave)} "
                                    f"{duration_s:g} s", mpc_options=mpc_options, ros=ros)
    return cases


def damage_at(trace: Mapping[str, Sequence[float]], time_s: float) -> float:
    """Accumulated damage at ``time_s``, interpolated linearly in the trace (whose times are
    the ends of the periods; before the first one the damage is 0 at the run's start, after
    the last one the last value)."""
    t = np.asarray(trace["time_s"], dtype=float)
    j2 = np.asarray(trace["J2"], dtype=float)
    if t.size == 0:
        return math.nan
    return float(np.interp(time_s, t, j2))


def _ratio_in_band(ratio: float) -> bool:
    return BAND[0] <= ratio <= BAND[1]


def adaptive_rows(cases: Mapping[tuple[str, str, float], Case],
                  results: Mapping[str, Mapping[str, Any]],
                  front: Sequence[Mapping[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Table rows (see :data:`TABLE_COLUMNS`) in the order of ``cases``; the ``best_fixed_*``
    columns need ``front``.

    ``J2_tbd`` is the damage at the case's target time t_bd (the run's end by default);
    ``in_band`` says whether it lies in :data:`BAND` times J_d.  ``best_fixed`` is the fixed
    weight of the same sea with the most energy among those whose damage at the end of the run
    is at most J_d; the gain is ``(E_adaptive - E_best_fixed) / E_best_fixed`` [%], both
    energies at the end of the run.
    """
    rows = []
    for (label, supervisor, target), case in cases.items():
        res = results[case.key]["result"]
        s = res["summary"]
        trace = res["trace"]
        t_bd = float(case.config["scenario"]["target_time_s"])
        j2_tbd = damage_at(trace, t_bd)
        j2_max = max(trace["J2"]) if trace["J2"] else math.nan
        row: dict[str, Any] = {
            "wave": label, "supervisor": supervisor, "J_d": target, "J2_tbd": j2_tbd,
            "J2_over_Jd_pct": 100.0 * (j2_tbd - target) / target,
            "in_band": "yes" if _ratio_in_band(j2_tbd / target) else "no",
            "J2_max_over_Jd_pct": 100.0 * (j2_max - target) / target,
            "energy_MJ": -s["J1_MJ"], "final_index": s["final_index"],
            "index_changes": s["index_changes"], "best_fixed_w2": math.nan,
            "best_fixed_J2": math.nan, "best_fixed_energy_MJ": math.nan,
            "gain_over_best_fixed_pct": math.nan,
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


def supervisor_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per supervisor: how many runs ended in the band, over budget (J2(t_bd) > 1.03 J_d), the
    range of J2(t_bd) against J_d, and how many harvested more than the best admissible fixed
    weight (among the runs with a front), with the mean gain over it."""
    out = []
    for supervisor in dict.fromkeys(r["supervisor"] for r in rows):
        mine = [r for r in rows if r["supervisor"] == supervisor]
        ratios = [r["J2_over_Jd_pct"] for r in mine]
        gains = [r["gain_over_best_fixed_pct"] for r in mine
                 if math.isfinite(r["gain_over_best_fixed_pct"])]
        out.append({
            "supervisor": supervisor, "runs": len(mine),
            "in_band": sum(r["in_band"] == "yes" for r in mine),
            "over_budget": sum(r["J2_tbd"] > BAND[1] * r["J_d"] for r in mine),
            "J2_over_Jd_pct_min": min(ratios), "J2_over_Jd_pct_max": max(ratios),
            "beats_best_fixed": f"{sum(g > 0 for g in gains)}/{len(gains)}",
            "gain_pct_mean": float(np.mean(gains)) if gains else math.nan})
    return out


def target_energy_differences(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str],
                                                                         float]:
    """Per (wave, supervisor): energy of the highest target minus the lowest, relative to the
    highest [%]."""
    out: dict[tuple[str, str], float] = {}
    groups: dict[tuple[str, str], list] = {}
    for r in rows:
        groups.setdefault((r["wave"], r["supervisor"]), []).append(r)
    for key, items in groups.items():
        if len(items) < 2:
            continue
        items = sorted(items, key=lambda r: r["J_d"])
        high, low = items[-1]["energy_MJ"], items[0]["energy_MJ"]
        out[key] = 100.0 * (high - low) / high
    return out


def sea_state_series(wave: WaveSpec, t0: float, duration_s: float,
                     points: int = 301) -> dict[str, np.ndarray] | None:
    """Significant wave height and peak period of a generated sea over the run (a schedule's,
    or the constant ones of the stationary sea); None for a record (its sea state is not
    known)."""
    if wave.record:
        return None
    t = np.linspace(t0, t0 + duration_s, points)
    hs, tp = make_wave_source(wave, default_params()).sea_state(t)
    return {"time_s": t, "Hs_m": np.asarray(hs, dtype=float),
            "Tp_s": np.asarray(tp, dtype=float)}
