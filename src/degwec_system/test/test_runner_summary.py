"""The summary of ``degwec run`` from what the monitor heard and what happened to the
processes: node figures summed over restarted processes, the outage, the printed lines
(without starting ROS: the monitor is a stand-in holding the same fields)."""

from __future__ import annotations

import io
import math
import types

import pytest

from degwec_system.closed_loop import TraceRow
from degwec_system.node_params import RunOptions
from degwec_system.scenario import Scenario
from degwec_system.summary import (
    CARRIED_OVER,
    NODE_COUNTERS,
    OPTIONAL_NODES,
    RunOutcome,
    node_figures,
    print_run_figures,
    run_summary,
)

SCENARIO = Scenario(duration_s=1.0, horizon_s=5.0, step_s=0.5, plant="nominal")


def _row(k: int, J1: float, J2: float, solve_ms: float) -> TraceRow:
    return TraceRow(time_s=0.5 * (k + 1), u_kV2=1.0, theta_rad=0.0, delta_rad_s=0.0,
                    J1_MJ=J1, J2=J2, weight_index=3, w2=0.4, solve_ms=solve_ms,
                    iterations=5, solver_status="Solve_Succeeded", fallback="")


def _monitor(rows, node_status, previous=None, end_costs=None):
    """What :func:`run_summary` reads of a RunMonitor."""
    steps = {len(rows): types.SimpleNamespace(costs=end_costs)} if end_costs else {}
    return types.SimpleNamespace(rows=lambda: rows, node_status=node_status,
                                 previous_status=previous or {}, steps=steps,
                                 completed_steps=lambda: len(rows))


def _outcome(**changes) -> RunOutcome:
    values = dict(wall_time_s=2.5, interrupted=False, error="", recorder_error="",
                  recorder_note="", domain_id=None, log_dir="logs", exit_codes={"plant": 0},
                  restarts={"mpc": 0}, restart_events=[])
    values.update(changes)
    return RunOutcome(**values)


def test_node_figures_sum_over_processes_except_carried_over():
    previous = {"wave": [{"forecasts_published": "10", "out_of_record": "1"}],
                "weight_ctrl": [{"index": "4", "evaluations": "3", "dropped_messages": "2"}]}
    status = {"wave": {"forecasts_published": "5", "out_of_record": "0", "other": "x"},
              "weight_ctrl": {"index": "5", "evaluations": "4", "dropped_messages": "1"},
              "plant": {"steps": "2", "safe_input_steps": "1.5"},
              "mpc": {"solves": "two"}}
    totals, by_process = node_figures(status, previous)
    assert totals["wave"] == {"forecasts_published": 15, "out_of_record": 1}
    # The supervisor restores index and evaluations itself: the last process's are the run's.
    assert set(CARRIED_OVER["weight_ctrl"]) >= {"index", "evaluations"}
    assert totals["weight_ctrl"] == {"index": 5, "evaluations": 4, "dropped_messages": 3}
    assert totals["plant"] == {"steps": 2, "safe_input_steps": 1.5}
    assert totals["mpc"] == {"solves": "two"}  # not a number: the last value as reported
    # every node's counters, but an optional node's only when it ran
    assert set(totals) == set(NODE_COUNTERS) - set(OPTIONAL_NODES)
    assert by_process == {"wave": [{"forecasts_published": 10, "out_of_record": 1},
                                   {"forecasts_published": 5, "out_of_record": 0}],
                          "weight_ctrl": [{"index": 4, "evaluations": 3, "dropped_messages": 2},
                                          {"index": 5, "evaluations": 4,
                                           "dropped_messages": 1}]}


@pytest.mark.parametrize("realtime, outage", [(0.0, 2), (1.0, 7)])
def test_run_summary_of_a_complete_run(realtime, outage):
    rows = [_row(0, 1.0, 0.01, 12.0), _row(1, 2.5, 0.02, math.nan)]
    status = {"plant": {"safe_input_steps": "2", "deadline_misses": "7", "J1_MJ": "2.5"},
              "mpc": {"failures": "1", "fallbacks": "0"}}
    monitor = _monitor(rows, status, end_costs=(2.5, 2.75, 0.02, 1.0))
    events = [{"node": "mpc", "exit_code": -9, "step": 1, "restarted_at_step": 2}]
    summary = run_summary(SCENARIO, RunOptions(realtime_factor=realtime, bag="b"), monitor,
                          _outcome(restarts={"mpc": 1}, restart_events=events, domain_id=43))
    assert summary["rows"] is rows
    assert (summary["J1_MJ"], summary["J1_with_storage_MJ"], summary["J2"]) == (2.5, 2.75, 0.02)
    assert summary["mpc_steps"] == 2 and summary["complete"] is True
    # the step without a plan has no solve time
    assert summary["solve_ms"] == {"median": 12.0, "p95": 12.0, "max": 12.0}
    assert (summary["solver_failures"], summary["fallbacks"]) == (1, 0)
    assert summary["mode"] == ("realtime" if realtime else "lockstep")
    assert summary["outage_steps"] == outage
    assert (summary["restarts"], summary["restart_events"]) == ({"mpc": 1}, events)
    assert (summary["domain_id"], summary["bag"], summary["log_dir"]) == (43, "b", "logs")
    assert summary["wall_time_s"] == 2.5 and summary["wave"] == SCENARIO.wave.label


def test_run_summary_of_a_run_that_ended_early():
    monitor = _monitor([], {"plant": {"J1_MJ": "0.5"}})
    summary = run_summary(SCENARIO, RunOptions(), monitor,
                          _outcome(error="node 'plant' exited with code 1", interrupted=True))
    assert summary["complete"] is False and summary["mpc_steps"] == 0
    assert math.isnan(summary["J1_MJ"]) and summary["J1_with_storage_MJ"] == 0.5
    assert summary["domain_id"] == 0  # the ROS default
    assert summary["error"].startswith("node 'plant'") and summary["interrupted"] is True


def test_printed_figures_and_restarts():
    summary = {"nodes": {"plant": {"steps": 2}, "mpc": {"solves": 2, "failures": 0}},
               "restart_events": [], "mode": "lockstep", "outage_steps": 0}
    out = io.StringIO()
    print_run_figures(summary, out)
    assert out.getvalue() == "  plant: steps 2\n  mpc: solves 2, failures 0\n"
    summary["restart_events"] = [
        {"node": "mpc", "exit_code": -9, "step": 4, "restarted_at_step": 6},
        {"node": "wave", "exit_code": 1, "step": 9, "restarted_at_step": None}]
    summary["outage_steps"] = 2
    out = io.StringIO()
    print_run_figures(summary, out)
    assert out.getvalue().splitlines()[-1] == (
        "restarts: mpc (exit code -9 at step 4, back at step 6), wave (exit code 1 at step 9, "
        "not restarted before the end); steps without a plan in time: 2 (safe-input steps)")
