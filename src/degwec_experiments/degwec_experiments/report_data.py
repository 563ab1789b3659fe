"""A recorded run's meaning: its time series, its summary and what run it was.

:func:`topic_series` picks the time series a report shows from the topics that
:func:`load_bag` read (:mod:`degwec_experiments.bag_data`, whose API this module exports
too), :func:`summarize` condenses a run into a JSON-able dict and :func:`describe_run` says
what run it was (sea, weights, J_d and t_bd, duration; from the bag's status topics, else
from the ``summary.json`` of ``degwec run --out`` next to the bag).  Both the report
(:mod:`degwec_experiments.report`) and its figures (:mod:`degwec_experiments.report_figures`)
build on this module.

A run with the estimator node adds its two topics (:data:`TOPIC_ESTIMATE`,
:data:`TOPIC_ESTIMATED_EXCITATION`): the series then hold the estimates next to the truth, and
the summary an ``estimation`` block (their errors against ``plant/state`` and
``wave/excitation``).  Bags without them read as before.

Public API: :class:`TopicData`, :func:`load_bag`, :func:`topic_series`, :func:`changes`,
:func:`summarize`, :func:`estimation_errors`, :func:`matched_error`, :func:`describe_run`,
:data:`DAMAGE_THRESHOLD_KV2`, :data:`TOPIC_ESTIMATE`, :data:`TOPIC_ESTIMATED_EXCITATION`,
:data:`ESTIMATE_NAMES`, :data:`COUNTED_ONLY`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from degwec_estimator.scoring import SCORE_AFTER_S
from degwec_experiments.bag_data import COUNTED_ONLY, TopicData, load_bag
from degwec_ros import topic_names as itf

__all__ = ["TopicData", "load_bag", "topic_series", "changes", "summarize",
           "estimation_errors", "matched_error", "describe_run", "DAMAGE_THRESHOLD_KV2",
           "TOPIC_ESTIMATE", "TOPIC_ESTIMATED_EXCITATION", "ESTIMATE_NAMES", "COUNTED_ONLY"]

#: The estimator node's estimate at every MPC instant and the estimated excitation of each
#: period, with the joint names of the estimate: the node graph's (:mod:`degwec_ros.topic_names`).
TOPIC_ESTIMATE = itf.TOPIC_ESTIMATE
TOPIC_ESTIMATED_EXCITATION = itf.TOPIC_ESTIMATED_EXCITATION
ESTIMATE_NAMES = itf.ESTIMATE_JOINT_NAMES

#: Input above which the DEG accumulates damage [kV^2] (22 kV squared).
DAMAGE_THRESHOLD_KV2 = 484.0


# -- run quantities --------------------------------------------------------------------
def topic_series(data: dict[str, TopicData], namespace: str) -> dict[str, tuple[np.ndarray,
                                                                          np.ndarray]]:
    """Named (time [s], value) series of the run, for whatever topics are present."""
    def get(name: str) -> TopicData | None:
        item = data.get(itf.topic(namespace, name))
        return item if item is not None and len(item) else None

    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    state = get(itf.TOPIC_STATE) or get(itf.TOPIC_JOINT_STATES)
    if state is not None and state.fields.get("position") is not None \
            and state.fields["position"].shape[1] >= 1:
        out["theta_rad"] = (state.t, state.fields["position"][:, 0])
    plant_state = get(itf.TOPIC_STATE)
    if plant_state is not None and plant_state.fields["position"].shape[1] >= 2:
        out["delta_rad_s"] = (plant_state.t, plant_state.fields["position"][:, 1])
    out.update(_estimate_series(get(TOPIC_ESTIMATE), get(TOPIC_ESTIMATED_EXCITATION)))
    plan = get(itf.TOPIC_PLAN)
    if plan is not None and plan.fields["first_positions"].shape[1] >= 1:
        out["u_plan_kV2"] = (plan.t, plan.fields["first_positions"][:, 0])
        # What each plan asks for at the next instant, at that instant: in a healthy
        # lockstep run it is what the plant applies there.
        second = plan.fields["second_positions"]
        if second.shape[1] >= 1 and np.any(np.isfinite(second[:, 0])):
            out["u_planned_kV2"] = (plan.t + plan.fields["second_time_from_start"],
                                    second[:, 0])
    costs = get(itf.TOPIC_COSTS)
    if costs is not None:
        pos = costs.fields["position"]
        for col, key in enumerate(("J1_MJ", "J1_with_storage_MJ", "J2", "u_applied_kV2")):
            if pos.shape[1] > col:
                out[key] = (costs.t, pos[:, col])
    excitation = get(itf.TOPIC_EXCITATION)
    if excitation is not None:
        torque = excitation.fields["torque"]
        spread = np.nanstd(torque, axis=0) if torque.size else np.zeros(3)
        axis = int(np.nanargmax(spread)) if np.any(np.isfinite(spread)) else 0
        out["excitation_Nm"] = (excitation.t, torque[:, axis])
    index = get(itf.TOPIC_WEIGHT_INDEX)
    if index is not None and "data" in index.fields:
        out["weight_index"] = (index.t, index.fields["data"])
    weights = get(itf.TOPIC_WEIGHTS)
    if weights is not None and weights.fields["position"].shape[1] >= 2:
        out["w2"] = (weights.t, weights.fields["position"][:, 1])
    wave = get(itf.TOPIC_WAVE_STATUS)
    if wave is not None:  # the generated sea's state at each status (NaN: a record)
        for key in ("Hs_m", "Tp_s"):
            if key in wave.fields and np.any(np.isfinite(wave.fields[key])):
                out[key] = (wave.t, wave.fields[key])
    status = get(itf.TOPIC_MPC_STATUS)
    if status is not None:
        for key in ("solve_ms", "iterations"):
            if key in status.fields:
                out[key] = (status.t, status.fields[key])
    return out


def _estimate_series(state: TopicData | None, excitation: TopicData | None
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The estimator's series: ``theta_hat_rad``, ``delta_hat_rad_s`` and their ``*_std``,
    ``estimate_valid`` (at the MPC instants, from :data:`TOPIC_ESTIMATE`), ``d_hat_Nm`` and
    ``d_hat_std_Nm`` (at every sensor sample from :data:`TOPIC_ESTIMATED_EXCITATION`, else at
    the MPC instants from the state)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if state is not None and state.fields.get("position") is not None:
        column = {name: i for i, name in enumerate(state.names)}
        position, effort = state.fields["position"], state.fields.get("effort")
        for name, key in (("theta", "theta_hat_rad"), ("delta", "delta_hat_rad_s"),
                          ("d", "d_hat_Nm"), ("valid", "estimate_valid")):
            i = column.get(name)
            if i is None or i >= position.shape[1]:
                continue
            out[key] = (state.t, position[:, i])
            if name != "valid" and effort is not None and i < effort.shape[1] \
                    and np.any(np.isfinite(effort[:, i])):
                out[key.replace("_hat_", "_hat_std_")] = (state.t, effort[:, i])
    if excitation is not None and "points_positions" in excitation.fields:
        times = excitation.t[:, None] + excitation.fields["points_time_from_start"]
        values = excitation.fields["points_positions"]
        t = times.ravel()
        keep = np.isfinite(t)
        order = np.argsort(t[keep], kind="stable")
        t = t[keep][order]
        for j, key in enumerate(("d_hat_Nm", "d_hat_std_Nm")[:values.shape[2]]):
            v = values[:, :, j].ravel()[keep][order]
            # a repeated instant (a period republished): its last estimate
            last = np.append(np.diff(t) > 1e-9, True)
            out[key] = (t[last], v[last])
    return out


def matched_error(truth: tuple[np.ndarray, np.ndarray], estimate: tuple[np.ndarray,
                  np.ndarray], t_from: float = -math.inf
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(times, estimate - truth, truth) at the true series' times from ``t_from`` on that
    the estimate covers (the estimate interpolated linearly between its samples: exact where
    it has a sample at the true time); None where there is no such time."""
    t_true, v_true = truth
    t_est, v_est = estimate
    finite = np.isfinite(t_est) & np.isfinite(v_est)
    t_est, v_est = t_est[finite], v_est[finite]
    if t_est.size < 2:
        return None
    keep = ((t_true >= t_from - 1e-9) & (t_true >= t_est[0] - 1e-9)
            & (t_true <= t_est[-1] + 1e-9) & np.isfinite(v_true))
    if not np.any(keep):
        return None
    return (t_true[keep], np.interp(t_true[keep], t_est, v_est) - v_true[keep],
            v_true[keep])


def estimation_errors(series: dict[str, tuple[np.ndarray, np.ndarray]],
                      score_after_s: float = SCORE_AFTER_S) -> dict[str, Any] | None:
    """The errors of a recorded run's estimates (None without an estimator): the
    ``excitation_nrmse`` (rms(d_hat - d) / rms(d) at the times of ``wave/excitation``),
    ``theta_rmse_rad`` and ``delta_rmse_rad_s`` (at the times of ``plant/state``), from
    ``score_after_s`` after the first estimate on, as the run's own summary scores them,
    and the number of MPC instants at which the estimate was not valid."""
    if not any(k in series for k in ("d_hat_Nm", "theta_hat_rad", "delta_hat_rad_s")):
        return None
    starts = [float(series[k][0][0]) for k in ("d_hat_Nm", "theta_hat_rad")
              if k in series and series[k][0].size]
    t_from = min(starts, default=0.0) + score_after_s
    out: dict[str, Any] = {"scored_from_s": t_from}

    def rms(values: np.ndarray) -> float:
        return float(np.sqrt(np.mean(values * values)))

    for true_key, est_key, name, normalise in (
            ("excitation_Nm", "d_hat_Nm", "excitation_nrmse", True),
            ("theta_rad", "theta_hat_rad", "theta_rmse_rad", False),
            ("delta_rad_s", "delta_hat_rad_s", "delta_rmse_rad_s", False)):
        matched = (matched_error(series[true_key], series[est_key], t_from)
                   if true_key in series and est_key in series else None)
        if matched is None:
            out[name] = None
            continue
        _, err, truth = matched
        scale = rms(truth) if normalise else 1.0
        out[name] = rms(err) / scale if scale > 0 else None
    if "estimate_valid" in series:
        valid = series["estimate_valid"][1]
        out["invalid_steps"] = int(np.count_nonzero(np.isfinite(valid) & (valid < 0.5)))
    return out


def _stats(values: np.ndarray) -> dict[str, float]:
    values = values[np.isfinite(values)]
    if not values.size:
        return {}
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "max": float(np.max(values)),
            "min": float(np.min(values))}


def summarize(data: dict[str, TopicData], namespace: str = itf.DEFAULT_NAMESPACE,
              bag: str | Path | None = None) -> dict[str, Any]:
    """JSON-able summary: topic counts and rates, final costs, input, flap, MPC, weights."""
    series = topic_series(data, namespace)
    times = [d.log_time for d in data.values() if len(d)]
    start = min((float(t[0]) for t in times), default=0.0)
    end = max((float(t[-1]) for t in times), default=0.0)
    summary: dict[str, Any] = {
        "bag": str(bag) if bag is not None else None,
        "duration_s": end - start,
        "message_count": int(sum(len(d) for d in data.values())),
        "topics": {name: {"type": d.type, "count": len(d),
                          "rate_hz": (len(d) - 1) / (d.log_time[-1] - d.log_time[0])
                          if len(d) > 1 and d.log_time[-1] > d.log_time[0] else None}
                   for name, d in sorted(data.items())},
    }
    final = {k: float(series[k][1][-1]) for k in ("J1_MJ", "J1_with_storage_MJ", "J2")
             if k in series and series[k][1].size}
    if final:
        summary["final_costs"] = final
    u_key = "u_applied_kV2" if "u_applied_kV2" in series else (
        "u_plan_kV2" if "u_plan_kV2" in series else None)
    if u_key is not None:
        u = series[u_key][1]
        finite = u[np.isfinite(u)]
        summary["input"] = {
            "source": u_key, **_stats(u),
            "fraction_above_damage_threshold": float(np.mean(finite > DAMAGE_THRESHOLD_KV2))
            if finite.size else None}
    if "theta_rad" in series:
        summary["flap"] = {"theta_max_abs_rad": float(np.nanmax(np.abs(series["theta_rad"][1])))}
    if "solve_ms" in series or "iterations" in series:
        mpc: dict[str, Any] = {}
        if "solve_ms" in series:
            mpc["solve_ms"] = _stats(series["solve_ms"][1])
        if "iterations" in series:
            mpc["iterations"] = _stats(series["iterations"][1])
        status = data.get(itf.topic(namespace, itf.TOPIC_MPC_STATUS))
        if status is not None and "status" in status.text:
            counts: dict[str, int] = {}
            for value in status.text["status"]:
                if value:  # a status without a solve (start-up, final) has none
                    counts[value] = counts.get(value, 0) + 1
            mpc["status_counts"] = counts
        summary["mpc"] = mpc
    estimation = estimation_errors(series)
    if estimation is not None:
        summary["estimation"] = estimation
    if "weight_index" in series:
        idx = series["weight_index"][1]
        summary["weight_index"] = {"initial": int(idx[0]), "final": int(idx[-1]),
                                   "changes": int(np.count_nonzero(np.diff(idx)))}
    return summary


# -- what the run was ------------------------------------------------------------------
def _run_summary(bag: Path | None) -> dict[str, Any] | None:
    """The ``summary.json`` that ``degwec run --out DIR`` writes next to ``DIR/bag``, if it
    belongs to ``bag`` (its ``bag`` entry names the same directory); else None."""
    if bag is None:
        return None
    path = bag.parent / "summary.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get("scenario"), dict):
        return None
    if Path(str(stored.get("bag") or "")).name != bag.name:
        return None
    return stored


def _last(item: TopicData | None, key: str) -> float | None:
    """Last finite value of a numeric status key, or None."""
    if item is None or key not in item.fields:
        return None
    values = item.fields[key][np.isfinite(item.fields[key])]
    return float(values[-1]) if values.size else None


def changes(values: np.ndarray) -> bool:
    """Whether the finite values of a series take more than one value (a weight, a sea state
    that moved during the run)."""
    values = values[np.isfinite(values)]
    return bool(values.size > 1 and np.any(values != values[0]))


def describe_run(data: dict[str, TopicData], namespace: str = itf.DEFAULT_NAMESPACE,
                 bag: str | Path | None = None) -> dict[str, Any]:
    """What run a recording holds: sea, forecast, weights, duration, step and horizon.

    Read from the bag's own topics (``wave/status`` names the sea and the forecast model,
    ``weight_ctrl/status`` the supervisor's mode, J_d and t_bd, ``mpc/status`` the weights,
    ``plant/costs`` the
    time axis, ``mpc/plan`` the horizon); what they lack is taken from the ``summary.json``
    that ``degwec run --out DIR`` writes next to ``DIR/bag``.  Keys that neither tells are
    left out.  ``weights`` is ``fixed`` (with ``w2``), ``index`` (a fixed weight index, with
    ``index`` and ``w2``), ``adaptive`` (with ``initial_index``, ``damage_target``,
    ``target_time_s``) or ``varying`` (the weights change, controller unknown).
    """
    def get(name: str) -> TopicData | None:
        item = data.get(itf.topic(namespace, name))
        return item if item is not None and len(item) else None

    info: dict[str, Any] = {}
    sources: list[str] = []
    wave = get(itf.TOPIC_WAVE_STATUS)
    seas = [v for v in (wave.text.get("sea", []) if wave is not None else []) if v]
    if seas:
        info["sea"] = seas[-1]
    models = [v for v in (wave.text.get("forecast", []) if wave is not None else []) if v]
    if models:
        info["forecast"] = models[-1]
    series = topic_series(data, namespace)
    clock = series.get("J2") or series.get("theta_rad")
    if clock is not None and clock[0].size > 1:
        t = clock[0]
        steps = np.diff(t)
        steps = steps[steps > 0]
        if steps.size:
            info["step_s"] = float(np.round(np.median(steps), 9))
        info["t_start_s"] = float(t[0])
        info["duration_s"] = float(t[-1] - t[0])
    plan = get(itf.TOPIC_PLAN)
    if plan is not None:
        horizon = plan.fields["last_time_from_start"]
        horizon = horizon[np.isfinite(horizon)]
        if horizon.size:
            info["horizon_s"] = float(np.median(horizon))
    ctrl = get(itf.TOPIC_WEIGHT_STATUS)
    mpc = get(itf.TOPIC_MPC_STATUS)
    w2 = series.get("w2")
    w2_values = w2[1] if w2 is not None else (
        mpc.fields["w2"] if mpc is not None and "w2" in mpc.fields else np.zeros(0))
    w2_values = w2_values[np.isfinite(w2_values)]
    index = series.get("weight_index")
    if ctrl is not None and _last(ctrl, "adaptive") is not None:
        first_index = (float(index[1][0]) if index is not None
                       else ctrl.fields.get("index", np.full(1, np.nan))[0])
        if _last(ctrl, "adaptive") == 1.0:
            info["weights"] = "adaptive"
            if np.isfinite(first_index):
                info["initial_index"] = int(first_index)
            for key in ("damage_target", "target_time_s"):
                value = _last(ctrl, key)
                if value is not None:
                    info[key] = value
            rules = [v for v in ctrl.text.get("supervisor", []) if v]
            if rules:
                info["supervisor"] = rules[-1]
        elif np.isfinite(first_index) and first_index >= 1:
            info["weights"], info["index"] = "index", int(first_index)
        else:
            info["weights"] = "fixed"
    elif w2_values.size:
        info["weights"] = "varying" if changes(w2_values) else "fixed"
    if info.get("weights") in ("fixed", "index") and w2_values.size:
        info["w2"] = float(w2_values[-1])
    if info:
        sources.append("bag")
    stored = _run_summary(Path(bag) if bag is not None else None)
    if stored is not None:
        scenario = stored["scenario"]
        wave_spec = scenario.get("wave") or {}
        known = {"sea": _sea_label(wave_spec),
                 "sea_schedule": wave_spec.get("sea_schedule") or None,
                 "duration_s": scenario.get("duration_s"),
                 "step_s": scenario.get("step_s"), "horizon_s": scenario.get("horizon_s"),
                 "plant": scenario.get("plant"),
                 "wave_scale": wave_spec.get("scale"),
                 "forecast": wave_spec.get("forecast"),
                 "forecast_error": wave_spec.get("forecast_error")}
        if scenario.get("adaptive"):
            known.update(weights="adaptive", initial_index=scenario.get("index"),
                         damage_target=scenario.get("damage_target"),
                         target_time_s=scenario.get("target_time_s"),
                         eval_every_s=scenario.get("eval_every_s"))
        elif scenario.get("index"):
            known.update(weights="index", index=scenario.get("index"))
        else:
            known.update(weights="fixed", w2=scenario.get("w2"))
        added = {k: v for k, v in known.items() if v is not None and k not in info}
        if added:
            info.update(added)
            sources.append("summary.json")
    if info:
        info["sources"] = sources
    return info


def _sea_label(wave: dict[str, Any]) -> str | None:
    """``WaveSpec.label`` of a stored wave specification."""
    if wave.get("record"):
        return f"{wave['record']}:{wave.get('column', '')}"
    if "seed" in wave:
        schedule = wave.get("sea_schedule") or ""
        return f"bretschneider seed {wave['seed']}" + (
            f", schedule {Path(schedule).name}" if schedule else "")
    return None
