"""What a forecast that does not know the future costs the MPC: closed loops with the perfect,
a noisy and the causal AR forecast of the excitation, per sea and horizon.

Every (sea, forecast model, horizon) is one closed loop with the same plant, weights and
duration; only the forecast differs.  The perfect forecast is always run: it is the reference
of the relative energy (``energy_rel_perfect = E_model / E_perfect`` of the same sea and
horizon, exactly 1 for the perfect model itself; NaN when the perfect run harvests nothing).
The skill per lead band (``1 - RMSE/RMS`` of the forecasts the MPC received over the whole
run) shows where the forecast stops carrying information.  With ``adaptive`` the weight
supervisor runs instead of a fixed ``w2``, and the rows tell how its damage tracking (J2 at
t_bd against J_d) fares with each forecast.

Public API
----------
DEFAULT_HORIZONS_S, FORECAST_MODELS, REFERENCE_MODEL
forecast_wave(wave, model, forecast_error, forecast_seed, ar_options) -> WaveSpec
forecast_cases(waves, horizons, models, *, duration_s, ...) -> {(wave, model, horizon): Case}
study_rows(cases, results, w2, adaptive=False, skill_from_s=0.0) -> list of row dicts
skill_bands(rows) -> lead bands present, by their edges (from :mod:`.skill_bands`)
run_skill(scenario, window=None, skill_from_s=0.0) -> skill per lead band of the run's
    forecasts
ROW_COLUMNS, ADAPTIVE_COLUMNS, columns_for(rows, adaptive)
skill_column(band), band_edges(band) (from :mod:`.skill_bands`)
best_horizon(rows, wave, model) -> the horizon with the most energy
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

from degwec_experiments.skill_bands import band_edges, skill_bands, skill_column
from degwec_experiments.sweep import Case, closed_loop_case, scenario_of, wave_name
from degwec_plant.ar_forecast import ArConfig
from degwec_plant.forecast_skill import SkillTracker, band_edges_for
from degwec_plant.params import default_params
from degwec_plant.wave_spec import AR_FIELDS, WaveSpec, make_forecaster, make_wave_source
from degwec_system.scenario import Scenario

__all__ = ["DEFAULT_HORIZONS_S", "FORECAST_MODELS", "REFERENCE_MODEL", "forecast_wave",
           "forecast_cases", "study_rows", "skill_bands", "run_skill", "skill_column",
           "band_edges",
           "ROW_COLUMNS", "ADAPTIVE_COLUMNS", "columns_for", "best_horizon"]

DEFAULT_HORIZONS_S: tuple[float, ...] = (10.0, 20.0, 30.0, 45.0, 60.0)
#: Forecast models in the order of tables and legends.
FORECAST_MODELS: tuple[str, ...] = ("perfect", "noisy", "ar")
#: The model every other one is compared with.
REFERENCE_MODEL = "perfect"

#: Columns of every row; the skill columns (one per lead band, see :func:`skill_column`)
#: follow them, then :data:`ADAPTIVE_COLUMNS` for an adaptive study.
ROW_COLUMNS = ("wave", "forecast", "horizon_s", "J1_MJ", "J2", "energy_MJ",
               "energy_rel_perfect", "energy_diff_pct", "objective", "objective_diff_pct",
               "solve_ms_median", "fallbacks", "duration_s")
ADAPTIVE_COLUMNS = ("J_d", "t_bd_s", "J2_at_t_bd", "J2_at_t_bd_over_Jd_pct", "final_index",
                    "index_changes")


def forecast_wave(wave: WaveSpec, model: str, forecast_error: float = 0.1,
                  forecast_seed: int = 0,
                  ar_options: Mapping[str, Any] | None = None) -> WaveSpec:
    """``wave`` with the forecast ``model``; the settings of the other models stay at their
    defaults, so that e.g. the perfect case's key does not depend on the AR options."""
    if model not in FORECAST_MODELS:
        raise ValueError(f"forecast model {model!r}: expected one of {list(FORECAST_MODELS)}")
    noisy = model == "noisy"
    return dataclasses.replace(
        wave, forecast=model, forecast_error=float(forecast_error) if noisy else 0.0,
        forecast_seed=int(forecast_seed) if noisy else 0,
        **_ar_fields((ar_options or {}) if model == "ar" else {}))


def _ar_fields(options: Mapping[str, Any]) -> dict[str, Any]:
    """ArConfig fields (``order``, ``window_s`` ...) as WaveSpec fields, defaults filled in."""
    config = ArConfig(**dict(options))
    return {field: getattr(config, name) for name, field in AR_FIELDS.items()}


def forecast_cases(waves: Sequence[WaveSpec], horizons: Sequence[float],
                   models: Sequence[str] = FORECAST_MODELS, *, duration_s: float,
                   t0: float = 0.0, step_s: float = 0.5, plant: str = "nominal",
                   w2: float = 0.4, adaptive: bool = False, damage_target: float = 0.3,
                   target_time_s: float | None = None, eval_every_s: float = 25.0,
                   initial_index: int = 6, supervisor: str = "heuristic",
                   forecast_error: float = 0.1,
                   forecast_seed: int = 0, ar_options: Mapping[str, Any] | None = None,
                   mpc_options: Mapping[str, Any] | None = None,
                   ros: bool = False) -> dict[tuple[str, str, float], Case]:
    """One closed-loop case per (wave, model, horizon); the perfect model is always included.

    ``adaptive`` runs the weight supervisor (J_d ``damage_target``, t_bd ``target_time_s``,
    default the run's end) from ``initial_index`` with the rule ``supervisor`` instead of the
    fixed ``w2``.
    """
    models = _models(models)
    if not horizons:
        raise ValueError("horizons = []: expected at least one horizon [s]")
    for h in horizons:
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"horizon {h!r}: expected a finite horizon > 0 [s]")
    if not 0.0 <= w2 <= 1.0:
        raise ValueError(f"w2 = {w2!r}: expected a weight in [0, 1]")
    weights: dict[str, Any] = {"w2": float(w2)}
    if adaptive:
        weights = {"index": int(initial_index), "adaptive": True,
                   "damage_target": float(damage_target),
                   "target_time_s": float(target_time_s or duration_s),
                   "eval_every_s": float(eval_every_s), "supervisor": supervisor}
    cases = {}
    for wave in waves:
        for model in models:
            spec = forecast_wave(wave, model, forecast_error, forecast_seed, ar_options)
            for h in horizons:
                scenario = Scenario(wave=spec, duration_s=duration_s, horizon_s=float(h),
                                    step_s=step_s, plant=plant, t0=t0, **weights)
                what = "adaptive" if adaptive else f"w2={w2:g}"
                cases[(wave_name(wave), model, float(h))] = closed_loop_case(
                    scenario, label=f"{model} forecast, horizon {h:g} s, {what}, "
                                    f"{wave_name(wave)} {duration_s:g} s",
                    mpc_options=mpc_options, ros=ros)
    return cases


def _models(models: Sequence[str]) -> list[str]:
    unknown = [m for m in models if m not in FORECAST_MODELS]
    if unknown:
        raise ValueError(f"forecast model(s) {unknown}: expected some of "
                         f"{list(FORECAST_MODELS)}")
    chosen = {REFERENCE_MODEL, *models}
    return [m for m in FORECAST_MODELS if m in chosen]


def run_skill(scenario: Scenario, window: int | None = None,
              skill_from_s: float = 0.0) -> dict[str, float]:
    """Skill per lead band (``{"0-5s": 0.93, ...}``, NaN where nothing was scored) of the
    forecasts the MPC of ``scenario`` receives from ``t0 + skill_from_s`` on, pooled over the
    rest of the run (``skill_from_s`` e.g. beyond the AR model's warm-up, whose forecasts
    know only the present).

    The closed loop's summary reports the skill of the last horizon's forecasts (what the wave
    node shows); a study wants the run's.  A forecast depends only on the forecaster's
    settings and the time (not on the control), so the forecasts are made again here, exactly
    as in the loop; ``window`` (forecasts pooled) = N + 1 gives the summary's figure.
    """
    n = int(round(scenario.horizon_s / scenario.step_s))
    source = make_wave_source(scenario.wave, default_params())
    forecaster = make_forecaster(scenario.wave, source, t_start_s=scenario.t0)
    tracker = SkillTracker(scenario.step_s, n, band_edges_s=band_edges_for(scenario.horizon_s),
                           window=window or scenario.n_steps)
    first = int(math.ceil(skill_from_s / scenario.step_s - 1e-9))
    for k in range(max(0, first), scenario.n_steps):
        tracker.update(k * scenario.step_s,
                       forecaster.forecast(scenario.t0 + k * scenario.step_s,
                                           scenario.step_s, n))
    return {label.replace(" ", ""): float(v) for label, v in tracker.summary().items()}


def columns_for(rows: Sequence[Mapping[str, Any]], adaptive: bool) -> list[str]:
    """The CSV columns of ``rows``: :data:`ROW_COLUMNS`, a skill column per band, and the
    adaptive ones."""
    return [*ROW_COLUMNS, *(skill_column(b) for b in skill_bands(rows)),
            *(ADAPTIVE_COLUMNS if adaptive else ())]


def _value_at(times: Sequence[float], values: Sequence[float], t: float) -> float:
    """The trace value at the last time <= t (NaN before the first)."""
    best = float("nan")
    for ti, vi in zip(times, values, strict=True):
        if ti > t + 1e-9:
            break
        best = float(vi)
    return best


def study_rows(cases: Mapping[tuple[str, str, float], Case],
               results: Mapping[str, Mapping[str, Any]], w2: float,
               adaptive: bool = False, skill_from_s: float = 0.0) -> list[dict[str, Any]]:
    """Rows by wave, model (in :data:`FORECAST_MODELS` order) and horizon.

    ``objective = (1 - w2) J1 + w2 J2`` with the study's ``w2`` (with ``adaptive`` the same
    weights as a yardstick: the supervisor changes the MPC's own).  Against the perfect model
    of the same wave and horizon: ``energy_rel_perfect = E / E_perfect`` (NaN when the perfect
    run harvests nothing, E_perfect <= 0: a ratio of consumptions means nothing),
    ``energy_diff_pct = 100 (E - E_perfect) / |E_perfect|`` and ``objective_diff_pct`` alike
    (negative: a lower, better objective).  The ``skill_*`` columns hold the skill per lead
    band of :func:`run_skill` from ``skill_from_s`` on (NaN where a band is not one of the
    row's horizon: the bands end at the horizon, e.g. 0-5 and 5-10 s for 10 s).
    """
    rows: list[dict[str, Any]] = []
    skills: list[dict[str, float]] = []
    order = {m: i for i, m in enumerate(FORECAST_MODELS)}
    for (label, model, h), case in sorted(cases.items(),
                                          key=lambda kv: (kv[0][0], order[kv[0][1]],
                                                          kv[0][2])):
        res = results[case.key]["result"]
        s = res["summary"]
        row: dict[str, Any] = {
            "wave": label, "forecast": model, "horizon_s": h, "J1_MJ": s["J1_MJ"],
            "J2": s["J2"], "energy_MJ": -s["J1_MJ"],
            "objective": (1.0 - w2) * s["J1_MJ"] + w2 * s["J2"],
            "solve_ms_median": s["solve_ms"]["median"], "fallbacks": s.get("fallbacks", 0),
            "duration_s": s["duration_s"]}
        skills.append(run_skill(scenario_of(case.config), skill_from_s=skill_from_s))
        if adaptive:
            scen = case.config["scenario"]
            target, t_bd = scen["damage_target"], scen["target_time_s"]
            tr = res["trace"]
            j2_bd = _value_at(tr["time_s"], tr["J2"], scen["t0"] + t_bd)
            row.update({"J_d": target, "t_bd_s": t_bd, "J2_at_t_bd": j2_bd,
                        "J2_at_t_bd_over_Jd_pct": 100.0 * (j2_bd - target) / target,
                        "final_index": s["final_index"], "index_changes": s["index_changes"]})
        rows.append(row)
    reference = {(r["wave"], r["horizon_s"]): r for r in rows
                 if r["forecast"] == REFERENCE_MODEL}
    for r in rows:
        ref = reference[(r["wave"], r["horizon_s"])]
        if r is ref:
            r["energy_rel_perfect"], r["energy_diff_pct"] = 1.0, 0.0
        else:
            # A ratio only of harvests; the difference is signed against |E_perfect|.
            r["energy_rel_perfect"] = (r["energy_MJ"] / ref["energy_MJ"]
                                       if ref["energy_MJ"] > 0 else float("nan"))
            r["energy_diff_pct"] = 100.0 * _ratio(r["energy_MJ"] - ref["energy_MJ"],
                                                  abs(ref["energy_MJ"]))
        r["objective_diff_pct"] = (0.0 if r is ref else 100.0 * _ratio(
            r["objective"] - ref["objective"], abs(ref["objective"])))
    bands = sorted({b for skill in skills for b in skill}, key=band_edges)
    for r, skill in zip(rows, skills, strict=True):
        for b in bands:
            r[skill_column(b)] = skill.get(b, float("nan"))
    return rows


def _ratio(a: float, b: float) -> float:
    return a / b if b != 0.0 else float("nan")


def best_horizon(rows: Sequence[Mapping[str, Any]], wave: str, model: str) -> float:
    """The horizon with the most energy of ``model`` on ``wave`` (NaN if none)."""
    items = [r for r in rows if r["wave"] == wave and r["forecast"] == model]
    if not items:
        return float("nan")
    return max(items, key=lambda r: r["energy_MJ"])["horizon_s"]
