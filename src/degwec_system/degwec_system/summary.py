"""The summary of a ``degwec run``: what the run produced, the figures of every node and the
restarts, assembled from what the run monitor heard and what happened to the processes.

The summary has the keys of ``degwec simulate``'s (:func:`~degwec_system.closed_loop.summarize`)
plus those of a run of node processes: the mode, the error and the recorder's, the exit codes,
``restarts`` and ``restart_events`` (node, exit code, step of the death, step of the restart),
``outage_steps`` (steps without a plan in time), ``nodes`` (the counters of every node over
the run, :data:`NODE_COUNTERS`) and ``node_processes`` (those of each process of a restarted
node).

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
print_run_figures(summary, stream=None)
    The per-node figures and the restarts, as ``degwec run`` prints them after the summary.
"""

from __future__ import annotations

import dataclasses
import math
import sys

from degwec_system.closed_loop import summarize
from degwec_system.node_params import RunOptions
from degwec_system.scenario import Scenario

__all__ = ["RunOutcome", "run_summary", "node_figures", "print_run_figures",
           "NODE_COUNTERS", "CARRIED_OVER", "wave_skill"]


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
        })
    summary["rows"] = rows
    return summary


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
              "costs_resends", "pauses"),
    "mpc": ("solves", "failures", "fallbacks", "plans_published", "dropped_states",
            "dropped_forecasts", "dropped_weights", "repeated_states", "stale_weight_solves",
            "time_limit_hits"),
    "weight_ctrl": ("index", "evaluations", "changes", "dropped_messages"),
    "wave": ("forecasts_published", "excitations_published", "states_received",
             "states_dropped", "out_of_record", "forecasts_scored"),
}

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
    for node, figures in summary["nodes"].items():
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
