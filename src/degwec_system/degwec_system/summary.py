"""The summary of a ``degwec run``: what the run produced, the figures of every node and the
restarts, assembled from what the run monitor heard and what happened to the processes.

The summary has the keys of ``degwec simulate``'s (:func:`~degwec_system.closed_loop.summarize`)
plus those of a run of node processes: the mode, the error and the recorder's, the exit codes,
``restarts`` and ``restart_events`` (node, exit code, step of the death, step of the restart),
``outage_steps`` (steps without a plan in time), ``nodes`` (the counters of every node over
the run, :data:`NODE_COUNTERS`) and ``node_processes`` (those of each process of a restarted
node).  With an estimator it has the ``estimation`` block of ``degwec simulate`` too
(:func:`estimation_summary`): the estimates the monitor received scored against the plant's
true state and the scenario's sea, the counters and the cost per period from the estimator's
status.

Public API
----------
RunOutcome
    What the supervision of the processes produced (errors, exit codes, restarts, wall time).
run_summary(scenario, options, monitor, outcome) -> dict
    The summary dictionary (with ``rows``, the trace).
node_figures(node_status, previous) -> (totals, by_process)
    The counters of every node, summed over its processes.
wave_skill(values) -> dict
    The forecast skill per lead band of the wave node's status (``forecast_skill``).
estimation_summary(scenario, monitor) -> dict
    The ``estimation`` block of a run with an estimator.
print_run_figures(summary, stream=None)
    The per-node figures and the restarts, as ``degwec run`` prints them after the summary.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from degwec_estimator.scoring import EstimationScore
from degwec_plant.params import N_STATE, default_params
from degwec_plant.wave_spec import make_wave_source
from degwec_system.closed_loop import summarize
from degwec_system.node_params import RunOptions
from degwec_system.scenario import Scenario

__all__ = ["RunOutcome", "run_summary", "node_figures", "print_run_figures",
           "NODE_COUNTERS", "CARRIED_OVER", "OPTIONAL_NODES", "wave_skill", "estimation_summary"]


@dataclasses.dataclass(frozen=True)
class RunOutcome:
    """What the supervision of a run's processes produced, for its summary."""

    wall_time_s: float
    """Wall time of the run, from the start of the processes [s]."""
    interrupted: bool
    """Ctrl-C or SIGTERM ended the run."""
    error: str
    """Why the run ended before the scenario did ("" if it did not)."""
    recorder_error: str
    """How the recording failed ("" if it did not)."""
    recorder_note: str
    """A recorder that ended badly after it had closed the bag ("" otherwise)."""
    domain_id: int | None
    """The run's ROS domain (None: the ROS default)."""
    log_dir: str
    """The directory of the nodes' logs."""
    exit_codes: dict
    """Exit code of every node process (None: still running)."""
    restarts: dict
    """Restarts per respawned node."""
    restart_events: list
    """One entry per death of a respawned node: node, exit_code, step, restarted_at_step."""
    foxglove_url: str = ""
    """Where the Foxglove bridge served the run ("" without one)."""
    foxglove_error: str = ""
    """How the Foxglove bridge failed ("" if it did not, or there was none)."""


def run_summary(scenario: Scenario, options: RunOptions, monitor,
                outcome: RunOutcome) -> dict:
    """The summary dictionary of a run; ``rows`` holds its trace (a list of
    :class:`~degwec_system.closed_loop.TraceRow`)."""
    rows = monitor.rows()
    figures, by_process = node_figures(monitor.node_status, monitor.previous_status)
    plant, mpc = figures.get("plant", {}), figures.get("mpc", {})
    final = rows[-1] if rows else None
    realtime = options.realtime_factor > 0
    outage = plant.get("deadline_misses" if realtime else "safe_input_steps", 0)
    summary = summarize(
        scenario,
        J1=final.J1_MJ if final else float("nan"),
        J1_with_storage=_final_with_storage(
            monitor, float(monitor.node_status.get("plant", {}).get("J1_MJ", "nan"))),
        J2=final.J2 if final else float("nan"),
        steps=len(rows),
        # the solves there were (a step without a plan in time has no solve time)
        solve_ms=[r.solve_ms for r in rows if math.isfinite(r.solve_ms)],
        failures=int(mpc.get("failures", 0) or 0),
        fallbacks=int(mpc.get("fallbacks", 0) or 0),
        index_history=[r.weight_index for r in rows],
        wall_time_s=outcome.wall_time_s,
        extra={
            "mode": "realtime" if realtime else "lockstep",
            "realtime_factor": options.realtime_factor,
            "interrupted": outcome.interrupted,
            "error": outcome.error,
            "recorder_error": outcome.recorder_error,
            "recorder_note": outcome.recorder_note,
            "complete": len(rows) == scenario.n_steps and not outcome.error
            and not outcome.interrupted,
            "bag": options.bag,
            "domain_id": outcome.domain_id if outcome.domain_id is not None else 0,
            "namespace": options.namespace,
            "log_dir": outcome.log_dir,
            "exit_codes": outcome.exit_codes,
            "restarts": dict(outcome.restarts),
            "restart_events": outcome.restart_events,
            "outage_steps": int(outage or 0),
            "nodes": figures,
            "node_processes": by_process,
            "wave": scenario.wave.label,
            "forecast_skill": wave_skill(monitor.node_status.get("wave", {})),
            **({"estimation": estimation_summary(scenario, monitor, len(rows))}
               if scenario.estimator != "none" else {}),
            **({"foxglove": {"url": outcome.foxglove_url, "error": outcome.foxglove_error}}
               if options.foxglove_port is not None else {}),
        })
    summary["rows"] = rows
    return summary


def estimation_summary(scenario: Scenario, monitor, n_steps: int | None = None) -> dict:
    """The ``estimation`` block of a run with an estimator, as the offline loop's
    (:class:`~degwec_system.closed_loop.Estimation`): the excitation estimates of every
    period against the sea's excitation at their sample times, the state estimate of every
    instant after the start against the plant's state, the estimator's counters and its cost
    per period (``cost_ms``, from its status: the median, p95 and maximum over its last
    process).  ``n_steps``: the periods to score (default: every completed one)."""
    n = monitor.completed_steps() if n_steps is None else int(n_steps)
    score = EstimationScore(scenario.t0)
    source = make_wave_source(scenario.wave, default_params())
    h = scenario.step_s / scenario.sensor_config.samples_per_step(scenario.step_s)
    for k in range(n):
        entry = monitor.excitation.get(k)
        if entry is not None:
            offsets, d_hat, _std = entry
            # the sample times as the estimator has them (the stamps are rounded to 1 ns)
            t = scenario.t0 + k * scenario.step_s + h * np.rint(offsets / h)
            score.add_excitation(t, d_hat, np.asarray(source.excitation(t), dtype=float))
    for k in range(1, n + 1):
        estimate, end = monitor.estimates.get(k), monitor.steps.get(k)
        if estimate is None or end is None or end.state is None:
            continue
        values = estimate[0]
        score.add_state(scenario.t0 + k * scenario.step_s, np.array(values[:N_STATE]),
                        np.array(end.state[:N_STATE]), values[-1] == 1.0, 0.0)
    status = monitor.node_status.get("estimator", {})
    plant = monitor.node_status.get("plant", {})
    counters = {"samples": _number(status.get("samples", "0")),
                "missing": _number(status.get("missing_samples", "0")),
                "restarts": _number(status.get("restarts", "0")),
                "updates": _number(status.get("updates", "0")),
                "dropped": _number(plant.get("samples_dropped", "0"))}
    out = score.summary(counters)
    costs = {key: _number(status.get(f"cost_ms_{key}", "nan"))
             for key in ("median", "p95", "max")}
    out["cost_ms"] = costs if all(isinstance(v, float) and math.isfinite(v)
                                  for v in costs.values()) else None
    out["estimator"] = scenario.estimator_config.label()
    out["sensors"] = scenario.sensor_config.label()
    last = status.get("last_restart", "none")
    if last and last != "none":
        out["last_restart"] = last
    out["estimates_received"] = len(monitor.estimates)
    return out


def wave_skill(values: dict[str, str]) -> dict[str, float | None]:
    """The forecast skill per lead band in the wave node's last status (``skill_0-5s`` ...),
    as :func:`~degwec_system.closed_loop.skill_summary` gives it (None: not scored yet)."""
    out: dict[str, float | None] = {}
    for key, text in values.items():
        if key.startswith("skill_"):
            value = _number(text)
            out[key.removeprefix("skill_")] = float(value) \
                if isinstance(value, (int, float)) and math.isfinite(value) else None
    return out


def _final_with_storage(monitor, fallback: float) -> float:
    """J1 including the storage change at the last completed step [MJ]."""
    n = monitor.completed_steps()
    entry = monitor.steps.get(n)
    if entry is None or entry.costs is None:
        return fallback
    return float(entry.costs[1])


#: Counters reported in the summary, per node.
NODE_COUNTERS = {
    "plant": ("steps", "messages_published", "plans_received", "plans_used", "plans_late",
              "plans_malformed", "safe_input_steps", "deadline_misses", "state_resends",
              "costs_resends", "pauses", "measurements_published", "samples_dropped",
              "measurements_resends"),
    "mpc": ("solves", "failures", "fallbacks", "plans_published", "dropped_states",
            "dropped_forecasts", "dropped_weights", "repeated_states", "stale_weight_solves",
            "time_limit_hits", "estimate_invalid"),
    "weight_ctrl": ("index", "evaluations", "changes", "dropped_messages"),
    "wave": ("forecasts_published", "excitations_published", "states_received",
             "states_dropped", "out_of_record", "forecasts_scored"),
    "estimator": ("periods", "messages_received", "dropped_messages", "dropped_old",
                  "missing_periods", "estimates_published", "restarts"),
}

#: Nodes that run only in some runs (the estimator: with ``--estimator kf``); their figures
#: are in the summary when they ran.
OPTIONAL_NODES = ("estimator",)

#: Figures a restarted node carries over itself (the supervisor restores them from its state
#: file): the last process's value is the run's, not the sum over the processes.
CARRIED_OVER = {"weight_ctrl": ("index", "evaluations", "changes")}


def node_figures(node_status: dict[str, dict[str, str]],
                 previous: dict[str, list[dict[str, str]]] | None = None
                 ) -> tuple[dict[str, dict], dict[str, list[dict]]]:
    """The counters of every node over the whole run, and those of each process of the
    nodes that were restarted.

    A node's counters are those its processes reported last, summed over its processes (a
    new process counts from 0), except :data:`CARRIED_OVER`.
    """
    previous = previous or {}
    totals: dict[str, dict] = {}
    by_process: dict[str, list[dict]] = {}
    for node, keys in NODE_COUNTERS.items():
        if node in OPTIONAL_NODES and node not in node_status and node not in previous:
            continue  # not part of this run
        processes = [*previous.get(node, []), node_status.get(node, {})]
        figures = [{k: _number(values[k]) for k in keys if k in values}
                   for values in processes]
        total: dict = {}
        for key in keys:
            seen = [f[key] for f in figures if key in f]
            if not seen:
                continue
            numbers = all(isinstance(v, (int, float)) for v in seen)
            total[key] = sum(seen) if numbers and key not in CARRIED_OVER.get(node, ()) \
                else seen[-1]
        totals[node] = total
        if len(processes) > 1:
            by_process[node] = figures
    return totals, by_process


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


def print_run_figures(summary: dict, stream=None) -> None:
    """The counters of every node, one line each, and one line on the restarts and what the
    outage cost (none without a restart), to ``stream`` (default: stdout)."""
    stream = stream or sys.stdout
    scenario = summary.get("scenario", {})
    if not summary.get("complete", True):
        # a node reports its counters every few steps: an ended run's are a little older
        print(f"  (the run ended after {summary['mpc_steps']} steps; each node's counters are "
              "from its last status)", file=stream)
    for node, figures in summary["nodes"].items():
        if node == "weight_ctrl" and not scenario.get("adaptive"):
            # the supervisor holds the weights; its index and evaluations say nothing here
            fixed = (f"fixed index {scenario['index']}" if scenario.get("index")
                     else f"fixed weights w2 = {scenario.get('w2', 0):g}")
            print(f"  {node}: {fixed}, dropped_messages "
                  f"{figures.get('dropped_messages', 0)}", file=stream)
            continue
        print(f"  {node}: " + ", ".join(f"{k} {v}" for k, v in figures.items()), file=stream)
    events = summary.get("restart_events") or []
    if not events:
        return
    told = []
    for e in events:
        back = f"back at step {e['restarted_at_step']}" if e["restarted_at_step"] is not None \
            else "not restarted before the end"
        told.append(f"{e['node']} (exit code {e['exit_code']} at step {e['step']}, {back})")
    what = "deadline misses" if summary["mode"] == "realtime" else "safe-input steps"
    print(f"restarts: {', '.join(told)}; steps without a plan in time: "
          f"{summary['outage_steps']} ({what})", file=stream)
