"""Offline closed loop (no ROS): sea -> forecast -> weight supervisor -> MPC -> plant.

This is the reference the ROS node system is checked against: ``degwec run`` (nodes in
lockstep) and ``degwec simulate`` (this module) perform the same operations in the same order
and agree to rounding.

Public API
----------
run_closed_loop(scenario, params=None, mpc_config=None, progress=None) -> ClosedLoopResult
TraceRow, ClosedLoopResult
summarize(...)
    The summary dictionary shared with the ROS runner.
make_weight_controller(scenario)
    The supervisor of a scenario (``None`` when the weights are fixed by ``w2``).
TRACE_COLUMNS
    Columns of the per-step CSV trace.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from degwec_estimator.estimator import StateEstimator
from degwec_estimator.scoring import EstimationScore
from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import ESTIMATE_INVALID_STATUS, MpcController
from degwec_plant.forecast_skill import SkillTracker, band_edges_for
from degwec_plant.params import ModelParams, default_params
from degwec_plant.plant_sim import PlantSimulator
from degwec_plant.sensors import SensorModel
from degwec_plant.wave_spec import make_forecaster, make_wave_source, sea_height_at
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.budget import SupervisorConfig, make_supervisor
from degwec_weight_ctrl.heuristic import WeightController

__all__ = [
    "run_closed_loop",
    "ClosedLoopResult",
    "TraceRow",
    "TRACE_COLUMNS",
    "summarize",
    "make_weight_controller",
    "weights_for",
    "write_trace_csv",
    "skill_summary",
]

TRACE_COLUMNS = ("time_s", "u_kV2", "theta_rad", "delta_rad_s", "J1_MJ", "J2",
                 "weight_index", "w2", "solve_ms", "iterations", "solver_status", "fallback")


@dataclasses.dataclass(frozen=True)
class TraceRow:
    """One sampling period: the state *after* the period and the solve that planned it."""

    time_s: float
    """End of the period [s]."""
    u_kV2: float
    """Input at the end of the period (the planned u[1]) [kV^2]."""
    theta_rad: float
    delta_rad_s: float
    J1_MJ: float
    J2: float
    weight_index: int
    """Index used for the solve at the start of the period (0 = fixed by w2)."""
    w2: float
    solve_ms: float
    iterations: int
    solver_status: str
    fallback: str

    def as_tuple(self) -> tuple:
        return dataclasses.astuple(self)


@dataclasses.dataclass
class ClosedLoopResult:
    """Trace and summary of a closed-loop run."""

    scenario: Scenario
    rows: list[TraceRow]
    summary: dict[str, Any]

    @property
    def applied_inputs(self) -> np.ndarray:
        """u at the end of every period [kV^2]."""
        return np.array([r.u_kV2 for r in self.rows])

    @property
    def index_history(self) -> np.ndarray:
        """Weight index used for every solve."""
        return np.array([r.weight_index for r in self.rows], dtype=int)


def make_weight_controller(scenario: Scenario, **settings) -> WeightController | None:
    """The supervisor of ``scenario``: adaptive, fixed index, or None (fixed ``w2``).

    ``settings``: further :class:`~degwec_weight_ctrl.budget.SupervisorConfig` fields (e.g.
    the budget rule's ``budget_window_steps``), validated like every setting.
    """
    if scenario.index == 0:
        return None
    return make_supervisor(SupervisorConfig(
        supervisor=scenario.supervisor,
        t_start_s=scenario.t0,
        n_weights=scenario.n_weights,
        initial_index=scenario.index,
        eval_interval_steps=scenario.eval_interval_steps,
        step_s=scenario.step_s,
        damage_target=scenario.damage_target,
        target_time_s=scenario.target_time_s,
        adaptive=scenario.adaptive,
        **settings,
    ))


def weights_for(scenario: Scenario) -> tuple[float, float]:
    """The fixed weights (w1, w2) of a scenario without supervisor."""
    return (1.0 - scenario.w2, scenario.w2)


def _stats(values: Sequence[float]) -> dict[str, float]:
    if len(values) == 0:
        return {"median": float("nan"), "p95": float("nan"), "max": float("nan")}
    arr = np.asarray(values, dtype=float)
    return {"median": float(np.median(arr)), "p95": float(np.percentile(arr, 95)),
            "max": float(arr.max())}


def summarize(scenario: Scenario, *, J1: float, J1_with_storage: float, J2: float,
              steps: int, solve_ms: Iterable[float], failures: int, fallbacks: int,
              index_history: Sequence[int], wall_time_s: float,
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary JSON of a closed-loop run (shared by ``simulate`` and ``run``)."""
    index_history = list(index_history)
    changes = int(sum(1 for a, b in zip(index_history, index_history[1:], strict=False) if a != b))
    out: dict[str, Any] = {
        "J1_MJ": float(J1),
        "J1_with_storage_MJ": float(J1_with_storage),
        "J2": float(J2),
        "duration_s": float(steps * scenario.step_s),
        "mpc_steps": int(steps),
        "solve_ms": _stats(list(solve_ms)),
        "solver_failures": int(failures),
        "fallbacks": int(fallbacks),
        "final_index": int(index_history[-1]) if index_history else int(scenario.index),
        "index_changes": changes,
        "wall_time_s": float(wall_time_s),
        "scenario": scenario.to_dict(),
    }
    if extra:
        out.update(extra)
    return out


def skill_summary(tracker: SkillTracker) -> dict[str, float | None]:
    """Skill per lead band for a summary, by band (``{"0-5s": 0.99, ...}``; None before a
    forecast was scored)."""
    return {label.replace(" ", ""): (value if np.isfinite(value) else None)
            for label, value in tracker.summary().items()}


def run_closed_loop(scenario: Scenario, params: ModelParams | None = None,
                    mpc_config: MpcConfig | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    forecaster=None, supervisor=None) -> ClosedLoopResult:
    """Simulate ``scenario`` offline and return its trace and summary.

    Parameters
    ----------
    scenario : Scenario
    params : ModelParams, optional
        Model parameters (default: the packaged ones).
    mpc_config : MpcConfig, optional
        Solver configuration; horizon and step are taken from the scenario.
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after every step.
    forecaster : callable, optional
        ``forecaster(source, scenario)`` -> the forecaster to use instead of the scenario's
        (offline studies of forecasts no node offers, e.g. ``bench/study_forecast_reach.py``);
        it gets the scenario's excitation source and must have the forecast interface of
        :class:`degwec_plant.forecasters.ExcitationForecaster`.
    supervisor : callable, optional
        ``supervisor(scenario)`` -> the weight supervisor to use instead of the scenario's
        (offline studies of settings that are not scenario fields, e.g. the budget rule's
        gains in ``bench/study_budget.py``); it must have the interface of
        :class:`degwec_weight_ctrl.heuristic.WeightController`.
    """
    wall_start = time.perf_counter()
    params = params or default_params()
    base = mpc_config or MpcConfig()
    config = dataclasses.replace(base, horizon_s=scenario.horizon_s, step_s=scenario.step_s)
    source = make_wave_source(scenario.wave, params)
    loop = Estimation(scenario, params) if scenario.estimator != "none" else None
    if forecaster is None:
        # with an estimator the causal forecast fits on the estimated excitation; the
        # perfect and noisy ones stay idealised references that read the true sea
        seen = loop.estimator.excitation_source() \
            if loop is not None and scenario.wave.forecast == "ar" else source
        forecaster = make_forecaster(scenario.wave, seen, t_start_s=scenario.t0)
    else:
        forecaster = forecaster(source, scenario)
    n_steps = scenario.n_steps
    # Fail before the first solve if a record is too short for the whole run (the causal
    # forecast reads nothing beyond the present: the plant's last period is what it needs).
    ahead = 0 if scenario.wave.forecast == "ar" else config.n_intervals - 1
    scenario.check_covered(source, ahead)
    mpc = MpcController(params, config)
    plant = PlantSimulator(scenario.plant_model(params), scenario.step_s, source.excitation,
                           mode=scenario.plant, substeps=scenario.substeps, t0=scenario.t0,
                           samples=loop.per_step if loop is not None else 0)
    if loop is not None:
        loop.start(plant)
    supervisor = make_weight_controller(scenario) if supervisor is None else supervisor(scenario)
    fixed = weights_for(scenario)
    skill = SkillTracker(scenario.step_s, config.n_intervals,
                         band_edges_s=band_edges_for(scenario.horizon_s))

    rows: list[TraceRow] = []
    solve_ms: list[float] = []
    fallbacks = 0
    for k in range(n_steps):
        t_k = scenario.t0 + k * scenario.step_s
        if supervisor is not None:
            decision = supervisor.update(k, t_k, plant.J2, plant.u, sea_height_at(source, t_k))
            index = decision.index
            weights = supervisor.weight_set.pair(index)
        else:
            index, weights = 0, fixed
        forecast = forecaster.forecast(t_k, scenario.step_s, mpc.n)
        skill.update(k * scenario.step_s, forecast)  # on the step grid whatever t0 is
        if loop is None:
            sol = mpc.solve(plant.x, plant.u, forecast, weights)
        elif loop.estimate.valid:
            sol = mpc.solve(loop.estimate.x, plant.u, forecast, weights)
        else:
            sol = mpc.hold(loop.estimate.x, plant.u, forecast, ESTIMATE_INVALID_STATUS)
        if sol.fallback:
            fallbacks += 1
        u_start = plant.u
        plant.advance(sol.u[1])
        if loop is not None:
            loop.period(k, plant, u_start, source)
        solve_ms.append(sol.solve_time_s * 1e3)
        rows.append(TraceRow(
            time_s=plant.t, u_kV2=plant.u, theta_rad=float(plant.xi[0]),
            delta_rad_s=float(plant.xi[1]), J1_MJ=plant.J1, J2=plant.J2, weight_index=index,
            w2=float(weights[1]), solve_ms=sol.solve_time_s * 1e3, iterations=sol.iterations,
            solver_status=sol.status, fallback=sol.fallback))
        if progress is not None:
            progress(k + 1, n_steps)
    summary = summarize(
        scenario, J1=plant.J1, J1_with_storage=plant.J1_with_storage, J2=plant.J2,
        steps=n_steps, solve_ms=solve_ms, failures=mpc.failures, fallbacks=fallbacks,
        index_history=[r.weight_index for r in rows],
        wall_time_s=time.perf_counter() - wall_start,
        extra={"mpc_build_s": mpc.build_time_s, "wave": scenario.wave.label,
               "forecast_skill": skill_summary(skill),
               **({"estimation": loop.summary()} if loop is not None else {})})
    return ClosedLoopResult(scenario=scenario, rows=rows, summary=summary)


class Estimation:
    """The device's side of a run from measurements: the sensors on the plant and the
    estimator (:class:`degwec_estimator.estimator.StateEstimator` on the controller's
    model ``params``), with the score of its estimates against the truth."""

    def __init__(self, scenario: Scenario, params: ModelParams) -> None:
        self.scenario = scenario
        self.sensors = SensorModel(scenario.sensor_config, scenario.step_s)
        self.per_step = self.sensors.per_step
        self.estimator = StateEstimator(params, scenario.estimator_config,
                                        scenario.sensor_config, scenario.step_s)
        self.score = EstimationScore(scenario.t0)

    @property
    def estimate(self):
        return self.estimator.estimate

    def start(self, plant: PlantSimulator) -> None:
        """The first measurement, at the plant's start."""
        first = self.sensors.measure_start(plant)
        self.estimator.start(plant.t, first[0] if first else None, plant.u)

    def period(self, k: int, plant: PlantSimulator, u_start: float, source) -> None:
        """The samples of period k (the plant has just integrated it) through the filter."""
        samples = self.sensors.measure_period(k, plant, u_start)  # as the plant node does
        began = time.perf_counter()
        estimate = self.estimator.period(k, samples, plant.u)
        cost = time.perf_counter() - began
        history = self.estimator.history[:, -self.per_step:]
        self.score.add_excitation(history[0], history[1], source.excitation(history[0]))
        self.score.add_state(estimate.t, estimate.x, plant.x, estimate.valid, cost)

    def summary(self) -> dict[str, Any]:
        counters = dict(self.estimator.counters, dropped=self.sensors.dropped)
        out = self.score.summary(counters)
        out["estimator"] = self.scenario.estimator_config.label()
        out["sensors"] = self.scenario.sensor_config.label()
        if self.estimator.last_restart:
            out["last_restart"] = self.estimator.last_restart
        return out


def write_trace_csv(path: str | Path, rows: Iterable[TraceRow]) -> None:
    """Write the per-step trace as CSV with :data:`TRACE_COLUMNS`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRACE_COLUMNS)
        for row in rows:
            writer.writerow([repr(v) if isinstance(v, float) else v for v in row.as_tuple()])
