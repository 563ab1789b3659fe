"""Fixed-weight Pareto fronts: one closed loop per damage weight w2 (w1 = 1 - w2).

Public API
----------
PAPER_W2
    ``1 - linspace(0.05, 0.95, 15)`` (the supervisor's weights) plus the extreme points
    0.01 and 0.99, ascending.
pareto_cases(waves, w2_values, duration_s, ...) -> {(wave label, w2): Case}
front_rows(cases, results) -> list of row dicts (wave, w2, J1, J2, energy, solve times)
is_monotone(rows, tol=...) -> bool
    More damage weight never gives more damage (per wave).
energy_spread_pct(rows) -> {wave: (max E - min E) / max E in %}
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from degwec_experiments.sweep import Case, closed_loop_case, wave_name
from degwec_plant.wave_spec import WaveSpec
from degwec_system.scenario import Scenario

__all__ = ["PAPER_W2", "pareto_cases", "front_rows", "is_monotone", "energy_spread_pct",
           "FRONT_COLUMNS"]

PAPER_W2: tuple[float, ...] = tuple(sorted(
    [float(1.0 - w) for w in np.linspace(0.05, 0.95, 15)] + [0.01, 0.99]))

FRONT_COLUMNS = ("wave", "w2", "J1_MJ", "J2", "energy_MJ", "solve_ms_median", "solve_ms_p95",
                 "fallbacks", "duration_s")


def pareto_cases(waves: Sequence[WaveSpec], w2_values: Sequence[float], *,
                 duration_s: float, t0: float = 0.0, horizon_s: float = 60.0,
                 step_s: float = 0.5, plant: str = "nominal",
                 mpc_options: Mapping[str, Any] | None = None,
                 ros: bool = False) -> dict[tuple[str, float], Case]:
    """One fixed-weight closed-loop case per (wave, w2)."""
    cases = {}
    for wave in waves:
        for w2 in w2_values:
            scenario = Scenario(wave=wave, duration_s=duration_s, horizon_s=horizon_s,
                                step_s=step_s, plant=plant, t0=t0, w2=float(w2))
            cases[(wave_name(wave), float(w2))] = closed_loop_case(
                scenario, label=f"fixed w2={w2:.4g} {wave_name(wave)} {duration_s:g} s",
                mpc_options=mpc_options, ros=ros)
    return cases


def front_rows(cases: Mapping[tuple[str, float], Case],
               results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows of the fronts (see :data:`FRONT_COLUMNS`), by wave then w2."""
    rows = []
    for (label, w2), case in sorted(cases.items()):
        s = results[case.key]["result"]["summary"]
        rows.append({"wave": label, "w2": w2, "J1_MJ": s["J1_MJ"], "J2": s["J2"],
                     "energy_MJ": -s["J1_MJ"], "solve_ms_median": s["solve_ms"]["median"],
                     "solve_ms_p95": s["solve_ms"]["p95"], "fallbacks": s.get("fallbacks", 0),
                     "duration_s": s["duration_s"]})
    return rows


def is_monotone(rows: Sequence[Mapping[str, Any]], tol: float = 1e-9) -> bool:
    """Per wave: J2 does not increase as w2 grows (more damage weight, less damage).

    J1 is not checked: a closed loop with fixed weights is not Pareto-optimal over the whole
    run (each solve only sees its horizon), so its energy need not fall monotonically.
    """
    by_wave: dict[str, list] = {}
    for r in rows:
        by_wave.setdefault(r["wave"], []).append(r)
    for items in by_wave.values():
        items = sorted(items, key=lambda r: r["w2"])
        for a, b in zip(items, items[1:], strict=False):
            if b["J2"] > a["J2"] + tol * max(1.0, abs(a["J2"])):
                return False
    return True


def energy_spread_pct(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Per wave: ``(max E - min E) / max E`` over the weights [%]."""
    out: dict[str, list[float]] = {}
    for r in rows:
        out.setdefault(r["wave"], []).append(r["energy_MJ"])
    return {w: 100.0 * (max(e) - min(e)) / max(e) for w, e in out.items()}
