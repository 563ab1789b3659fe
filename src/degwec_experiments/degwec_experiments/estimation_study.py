"""What controlling from measurements costs: closed loops with the Kalman filter of
:mod:`degwec_estimator` per sea, sensor set, excitation model, forecast and plant mismatch,
each against its full-information twin.

Every (sea, sensor set, estimator model, forecast, mismatch) is one closed loop on the fine
plant (the sensors sample the state inside a period) in which the MPC starts from the
estimate and the AR forecast fits on the estimated excitation.  Its reference is the same
scenario with ``estimator = "none"`` (the MPC reads the plant's full state, the forecast the
true excitation): same sea, forecast, weights, plant integration and mismatch.  The rows give
the estimator's errors (the summary's ``estimation`` block), its cost per step against the
MPC solve, and energy and damage relative to the reference (``energy_rel_full = E / E_full``,
``damage_rel_full = J2 / J2_full``).

A sensor set is a named :class:`SensorSet` (rate, angle noise, velocity noise or none); the
plant integrates with the smallest multiple of the sensor samples per period that is at least
:data:`MIN_SUBSTEPS` (10 RK4 sub-steps: the default fine plant), and the reference integrates
alike.  A mismatch is a tuple of ``(parameter, factor)`` pairs of the plant
(:attr:`degwec_system.scenario.Scenario.plant_params`), written ``none`` or
``capacitance_C0=1.1`` (several joined by ``+``).

Public API
----------
SensorSet, SENSOR_SETS, DEFAULT_SENSOR_SETS, MODELS, FORECASTS, FULL_INFORMATION
parse_mismatch(text) -> mismatch, mismatch_label(mismatch) -> text
substeps_for(sensors, step_s) -> RK4 sub-steps of the plant
EstimationStudy
    The cases of a study (:attr:`~EstimationStudy.cases`, by :class:`CaseId`) and the
    full-information reference of each (:meth:`~EstimationStudy.reference`).
estimation_cases(waves, sensor_sets, models, forecasts, mismatches, *, duration_s, ...)
    -> EstimationStudy
study_rows(study, results) -> list of row dicts (:data:`ROW_COLUMNS`)
summary_rows(rows) -> one row per (sensor set, model, forecast, mismatch) over the seas
    (:data:`SUMMARY_COLUMNS`)
TARGETS
    The issue's targets the rows are checked against.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from degwec_estimator.estimator import MODELS as ESTIMATOR_MODELS
from degwec_experiments.forecast_study import forecast_wave
from degwec_experiments.sweep import Case, closed_loop_case, wave_name
from degwec_plant.ar_forecast import ArConfig
from degwec_plant.sensors import SensorConfig
from degwec_plant.wave_spec import WaveSpec
from degwec_system.scenario import Scenario

__all__ = ["SensorSet", "SENSOR_SETS", "DEFAULT_SENSOR_SETS", "MODELS", "FORECASTS",
           "FULL_INFORMATION", "MIN_SUBSTEPS", "TARGETS", "CaseId", "EstimationStudy",
           "parse_mismatch", "mismatch_label", "substeps_for", "estimation_cases",
           "study_rows", "summary_rows", "ROW_COLUMNS", "SUMMARY_COLUMNS"]

_SENSORS = SensorConfig()


@dataclasses.dataclass(frozen=True)
class SensorSet:
    """A named set of flap sensors (the other :class:`~degwec_plant.sensors.SensorConfig`
    fields keep their defaults)."""

    name: str
    rate_hz: float = _SENSORS.rate_hz
    """Sampling rate of angle and velocity [Hz]."""
    angle_noise_deg: float = _SENSORS.angle_noise_deg
    """Noise of the angle sensor [deg]."""
    velocity_noise_deg_s: float | None = _SENSORS.velocity_noise_deg_s
    """Noise of the velocity sensor [deg/s]; None: no velocity sensor."""
    about: str = ""
    """What the set stands for (tables and ``--help``)."""

    def label(self) -> str:
        velocity = ("no velocity" if self.velocity_noise_deg_s is None
                    else f"velocity {self.velocity_noise_deg_s:g} deg/s")
        return f"{self.rate_hz:g} Hz, angle {self.angle_noise_deg:g} deg, {velocity}"


#: The named sensor sets, in the order of tables and figures.
SENSOR_SETS: dict[str, SensorSet] = {s.name: s for s in (
    SensorSet("default", about="the defaults: a good absolute encoder and a gyro"),
    SensorSet("angle-only", velocity_noise_deg_s=None, about="the encoder alone"),
    SensorSet("2hz", rate_hz=2.0, about="both sensors at 2 Hz"),
    SensorSet("noisy", angle_noise_deg=0.05, velocity_noise_deg_s=0.25,
              about="five times the default noise"),
    SensorSet("quiet-gyro", velocity_noise_deg_s=0.005, about="a gyro ten times quieter"),
    SensorSet("quiet", angle_noise_deg=0.001, velocity_noise_deg_s=0.005,
              about="encoder and gyro ten times quieter"),
    SensorSet("50hz", rate_hz=50.0, about="both sensors at 50 Hz"),
    SensorSet("100hz", rate_hz=100.0, about="both sensors at 100 Hz"),
)}
DEFAULT_SENSOR_SETS: tuple[str, ...] = ("default", "angle-only", "2hz", "noisy")
#: Excitation models of the filter (``ho``: resonator bank, ``rw``: random walk).
MODELS: tuple[str, ...] = tuple(ESTIMATOR_MODELS)
#: Forecasts of the study: the idealised perfect one and the causal AR forecast.
FORECASTS: tuple[str, ...] = ("perfect", "ar")
#: The sensor-set and model name of a reference row.
FULL_INFORMATION = "full"
#: Fewest RK4 sub-steps per period of the plant (those of the default fine plant).
MIN_SUBSTEPS = 10

#: The issue's targets: excitation NRMSE with the default sensors, energy and damage of
#: estimator + AR against full information with AR, estimator cost against the MPC solve.
TARGETS = {"excitation_nrmse": 0.05, "energy_rel_full": 0.98, "damage_rel_full": 0.05,
           "cost_pct_of_solve": 10.0}

ROW_COLUMNS = ("wave", "sensors", "model", "forecast", "mismatch", "w2", "excitation_nrmse",
               "theta_rmse_deg", "delta_rmse_deg_s", "z_nrmse_max", "estimator_ms_median",
               "solve_ms_median", "cost_pct_of_solve", "energy_MJ", "J2", "energy_rel_full",
               "damage_rel_full", "invalid_steps", "restarts", "fallbacks")
SUMMARY_COLUMNS = ("sensors", "model", "forecast", "mismatch", "seas", "excitation_nrmse_mean",
                   "excitation_nrmse_max", "theta_rmse_deg_mean", "z_nrmse_max",
                   "cost_pct_of_solve_max", "energy_rel_full_mean", "energy_rel_full_min",
                   "damage_rel_full_mean", "damage_rel_full_max", "restarts")


class CaseId(NamedTuple):
    """What identifies a case of the study (``sensors``/``model`` are
    :data:`FULL_INFORMATION` for a reference)."""

    wave: str
    sensors: str
    model: str
    forecast: str
    mismatch: str


def parse_mismatch(text: str) -> tuple[tuple[str, float], ...]:
    """``"none"`` -> ``()``, ``"capacitance_C0=1.1+stiffness=0.9"`` -> the pairs (checked by
    :class:`~degwec_system.scenario.Scenario`); ValueError naming the text otherwise."""
    text = text.strip()
    if text in ("", "none"):
        return ()
    pairs = []
    for item in text.split("+"):
        name, sep, factor = item.strip().partition("=")
        try:
            value = float(factor)
        except ValueError:
            value = math.nan
        if not sep or not name or not (math.isfinite(value) and value > 0):
            raise ValueError(f"plant mismatch {text!r}: expected none or NAME=FACTOR "
                             "(factor > 0; several joined by +), e.g. capacitance_C0=1.1")
        pairs.append((name.strip(), value))
    Scenario(plant_params=tuple(pairs))  # the parameter names are the scenario's to check
    return tuple(pairs)


def mismatch_label(mismatch: Sequence[tuple[str, float]]) -> str:
    """The text of a mismatch (inverse of :func:`parse_mismatch`)."""
    return "+".join(f"{name}={factor:g}" for name, factor in mismatch) or "none"


def substeps_for(sensors: SensorSet, step_s: float) -> int:
    """RK4 sub-steps per period of the plant: the smallest multiple of the sensor samples per
    period that is at least :data:`MIN_SUBSTEPS`."""
    per_step = SensorConfig(rate_hz=sensors.rate_hz).samples_per_step(step_s)
    return per_step * max(1, math.ceil(MIN_SUBSTEPS / per_step))


@dataclasses.dataclass
class EstimationStudy:
    """The cases of an estimation study and their references."""

    cases: dict[CaseId, Case]
    """The closed loops with the estimator."""
    references: dict[CaseId, Case]
    """The full-information case of each id of :attr:`cases`."""

    def reference(self, case_id: CaseId) -> Case:
        return self.references[case_id]

    def all_cases(self) -> list[Case]:
        """Every case to compute, each reference once and before its first case (so that an
        interrupted sweep leaves comparable pairs)."""
        unique: dict[str, Case] = {}
        for case_id, case in self.cases.items():
            reference = self.references[case_id]
            unique.setdefault(reference.key, reference)
            unique.setdefault(case.key, case)
        return list(unique.values())


def _names(kind: str, chosen: Sequence[str], known: Sequence[str]) -> list[str]:
    unknown = [n for n in chosen if n not in known]
    if not chosen or unknown:
        raise ValueError(f"{kind} {list(unknown or chosen)}: expected some of {list(known)}")
    return [n for n in known if n in chosen]


def estimation_cases(waves: Sequence[WaveSpec],
                     sensor_sets: Sequence[str] = DEFAULT_SENSOR_SETS,
                     models: Sequence[str] = MODELS, forecasts: Sequence[str] = FORECASTS,
                     mismatches: Sequence[Sequence[tuple[str, float]]] = ((),), *,
                     duration_s: float, t0: float = 0.0, horizon_s: float = 60.0,
                     step_s: float = 0.5, w2: float = 0.4, estimator_w2: float | None = None,
                     ar_options: Mapping[str, Any] | None = None,
                     mpc_options: Mapping[str, Any] | None = None,
                     ros: bool = False) -> EstimationStudy:
    """One case per (sea, sensor set, model, forecast, mismatch), and its full-information
    reference (the same scenario with ``estimator = "none"``; the references of the models
    and of sensor sets that integrate the plant alike are one case).

    ``w2`` is the fixed damage weight of the references and, unless ``estimator_w2`` is
    given, of the loops from measurements too (the same weights); ``estimator_w2`` compares
    at another weight, e.g. one that gives the loops from measurements the reference's
    damage (energy at equal damage).

    ``ar_options`` are :class:`~degwec_plant.ar_forecast.ArConfig` fields of the AR forecast
    (the same for a case and its reference); without ``fit_interval_s`` the AR fit grid is
    put on the MPC instants if the default is not on them (a step other than 0.5 s).
    """
    sensor_sets = _names("sensor set(s)", list(sensor_sets), list(SENSOR_SETS))
    models = _names("estimator model(s)", list(models), list(MODELS))
    forecasts = _names("forecast(s)", list(forecasts), list(FORECASTS))
    if not mismatches:
        raise ValueError("mismatches = []: expected at least one (() = none)")
    for name, value in (("w2", w2), ("estimator_w2", estimator_w2)):
        if value is not None and not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} = {value!r}: expected a weight in [0, 1]")
    ar_options = _ar_on_the_step_grid(ar_options, step_s)
    cases: dict[CaseId, Case] = {}
    references: dict[CaseId, Case] = {}
    for wave in waves:
        for forecast in forecasts:
            spec = forecast_wave(wave, forecast, ar_options=ar_options)
            for mismatch in mismatches:
                mismatch = tuple((str(n), float(f)) for n, f in mismatch)
                what = (f"{forecast} forecast, mismatch {mismatch_label(mismatch)}, "
                        f"{wave_name(wave)} {duration_s:g} s")
                for name in sensor_sets:
                    sensors = SENSOR_SETS[name]
                    base = Scenario(wave=spec, duration_s=duration_s, horizon_s=horizon_s,
                                    step_s=step_s, plant="fine",
                                    substeps=substeps_for(sensors, step_s), t0=t0, w2=w2,
                                    plant_params=mismatch)
                    reference = closed_loop_case(
                        base, label=f"full information, {what}", mpc_options=mpc_options,
                        ros=ros)
                    for model in models:
                        scenario = dataclasses.replace(
                            base, estimator="kf", estimator_model=model,
                            w2=w2 if estimator_w2 is None else estimator_w2,
                            sensor_rate_hz=sensors.rate_hz,
                            angle_noise_deg=sensors.angle_noise_deg,
                            velocity_noise_deg_s=sensors.velocity_noise_deg_s)
                        case_id = CaseId(wave_name(wave), name, model, forecast,
                                         mismatch_label(mismatch))
                        cases[case_id] = closed_loop_case(
                            scenario, label=f"kf {model}, sensors {name}, {what}",
                            mpc_options=mpc_options, ros=ros)
                        references[case_id] = reference
    return EstimationStudy(cases, references)


def _ar_on_the_step_grid(options: Mapping[str, Any] | None, step_s: float) -> dict[str, Any]:
    """The AR options with the fit grid on the MPC instants (where the estimator publishes
    the excitation): the forecaster's default fit interval unless it is no multiple of the
    step, then the step; one given explicitly is kept (and checked by the scenario)."""
    options = dict(options or {})
    if "fit_interval_s" not in options:
        default = ArConfig().fit_interval_s
        ratio = default / step_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            options["fit_interval_s"] = float(step_s)
    return options


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def _or_nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _summary(results: Mapping[str, Mapping[str, Any]], case: Case) -> Mapping[str, Any]:
    return results[case.key]["result"]["summary"]


def study_rows(study: EstimationStudy,
               results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows by sea, forecast, mismatch, then the reference and the sensor sets and models in
    their study order.

    ``energy_MJ = -J1``; against the reference of the row: ``energy_rel_full = E / E_full``
    and ``damage_rel_full = J2 / J2_full`` (NaN where the reference harvests nothing or
    takes no damage); ``cost_pct_of_solve`` = median estimator time per step over the median
    MPC solve time [%].  A reference row has ``sensors = model = "full"`` and NaN estimation
    columns.
    """
    order = {name: i for i, name in enumerate(SENSOR_SETS)}
    model_order = {name: i for i, name in enumerate(MODELS)}
    forecast_order = {name: i for i, name in enumerate(FORECASTS)}

    def sort_key(case_id: CaseId):
        return (case_id.wave, forecast_order[case_id.forecast], case_id.mismatch != "none",
                case_id.mismatch, order.get(case_id.sensors, -1),
                model_order.get(case_id.model, -1))

    rows: list[dict[str, Any]] = []
    seen_refs: set[tuple] = set()
    for case_id in sorted(study.cases, key=sort_key):
        ref_case = study.reference(case_id)
        ref = _summary(results, ref_case)
        ref_id = (case_id.wave, case_id.forecast, case_id.mismatch, ref_case.key)
        if ref_id not in seen_refs:
            seen_refs.add(ref_id)
            rows.append(_row(case_id._replace(sensors=FULL_INFORMATION, model=FULL_INFORMATION),
                             ref, ref))
        rows.append(_row(case_id, _summary(results, study.cases[case_id]), ref))
    return rows


def _row(case_id: CaseId, s: Mapping[str, Any], ref: Mapping[str, Any]) -> dict[str, Any]:
    est = s.get("estimation") or {}
    cost = (est.get("cost_ms") or {}).get("median")
    solve = s["solve_ms"]["median"]
    z = est.get("z_nrmse")
    energy, energy_ref = -s["J1_MJ"], -ref["J1_MJ"]
    return {
        **case_id._asdict(),
        "w2": float(s.get("scenario", {}).get("w2", math.nan)),
        "excitation_nrmse": _or_nan(est.get("excitation_nrmse")),
        "theta_rmse_deg": math.degrees(_or_nan(est.get("theta_rmse_rad"))),
        "delta_rmse_deg_s": math.degrees(_or_nan(est.get("delta_rmse_rad_s"))),
        "z_nrmse_max": float(max(z)) if z else math.nan,
        "estimator_ms_median": _or_nan(cost), "solve_ms_median": solve,
        "cost_pct_of_solve": 100.0 * _ratio(_or_nan(cost), solve),
        "energy_MJ": energy, "J2": s["J2"],
        "energy_rel_full": _ratio(energy, energy_ref),
        "damage_rel_full": _ratio(s["J2"], ref["J2"]),
        "invalid_steps": int(est.get("invalid_steps", 0)),
        "restarts": int(est.get("restarts", 0)), "fallbacks": int(s.get("fallbacks", 0))}


def _finite(values) -> np.ndarray:
    arr = np.asarray(list(values), dtype=float)
    return arr[np.isfinite(arr)]


def _stat(values, how) -> float:
    arr = _finite(values)
    return float(how(arr)) if arr.size else math.nan


def summary_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (sensor set, model, forecast, mismatch) over the seas of ``rows`` (the
    reference rows left out): mean and worst of the excitation NRMSE, energy and damage
    ratios, the worst cost share, the restarts in all."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        if r["sensors"] != FULL_INFORMATION:
            groups.setdefault((r["sensors"], r["model"], r["forecast"], r["mismatch"]),
                              []).append(r)
    out = []
    for (sensors, model, forecast, mismatch), items in groups.items():
        out.append({
            "sensors": sensors, "model": model, "forecast": forecast, "mismatch": mismatch,
            "seas": len(items),
            "excitation_nrmse_mean": _stat((r["excitation_nrmse"] for r in items), np.mean),
            "excitation_nrmse_max": _stat((r["excitation_nrmse"] for r in items), np.max),
            "theta_rmse_deg_mean": _stat((r["theta_rmse_deg"] for r in items), np.mean),
            "z_nrmse_max": _stat((r["z_nrmse_max"] for r in items), np.max),
            "cost_pct_of_solve_max": _stat((r["cost_pct_of_solve"] for r in items), np.max),
            "energy_rel_full_mean": _stat((r["energy_rel_full"] for r in items), np.mean),
            "energy_rel_full_min": _stat((r["energy_rel_full"] for r in items), np.min),
            "damage_rel_full_mean": _stat((r["damage_rel_full"] for r in items), np.mean),
            "damage_rel_full_max": _stat((r["damage_rel_full"] for r in items), np.max),
            "restarts": sum(r["restarts"] for r in items)})
    order = {name: i for i, name in enumerate(SENSOR_SETS)}
    out.sort(key=lambda r: (r["mismatch"] != "none", r["mismatch"],
                            FORECASTS.index(r["forecast"]), order[r["sensors"]],
                            MODELS.index(r["model"])))
    return out
