"""End to end: ``degwec run`` starts the nodes as separate processes and cleans up after itself.

These tests start real processes (ROS 2 nodes in their own DDS participants), so they are
the slowest of the suite; each uses its own topic prefix and domain id so that parallel runs
never see each other.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from helpers import degwec_process

from degwec_cli.simulate import add_scenario_arguments, scenario_from_args
from degwec_system.closed_loop import make_weight_controller, run_closed_loop

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"


def _processes_with(tag: str) -> list[str]:
    """Command lines of live processes that mention ``tag`` (our unique topic prefix)."""
    out = subprocess.run(["ps", "-ww", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if tag in line and "ps -eo" not in line]


def _domain() -> str:
    return str(101 + os.getpid() % 100)


def test_degwec_run_as_processes_matches_simulate_and_leaves_no_process(tmp_path):
    tag = f"/e2e_{os.getpid()}"
    common = ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--plant",
              "nominal", "--horizon", "10", "--duration", "15", "--quiet"]
    run_summary = tmp_path / "run.json"
    proc = subprocess.run(
        degwec_process("run", *common, "--topic-prefix", tag, "--domain-id", _domain(),
                       "--summary", str(run_summary), "--trace", str(tmp_path / "run.csv")),
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    sim_summary = tmp_path / "sim.json"
    proc_sim = subprocess.run(
        degwec_process("simulate", *common, "--summary", str(sim_summary), "--trace",
                       str(tmp_path / "sim.csv")), capture_output=True, text=True, timeout=300)
    assert proc_sim.returncode == 0, proc_sim.stderr
    run, sim = json.loads(run_summary.read_text()), json.loads(sim_summary.read_text())
    assert run["complete"] and run["mode"] == "lockstep" and run["mpc_steps"] == 30
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2"):
        assert run[key] == pytest.approx(sim[key], rel=1e-9, abs=1e-12), key
    run_u = [line.split(",")[1] for line in (tmp_path / "run.csv").read_text().splitlines()]
    sim_u = [line.split(",")[1] for line in (tmp_path / "sim.csv").read_text().splitlines()]
    assert run_u == sim_u
    figures = run["nodes"]
    assert figures["plant"]["steps"] == 30 and figures["plant"]["safe_input_steps"] == 0
    assert figures["mpc"]["solves"] >= 30 and figures["mpc"]["fallbacks"] == 0
    # the wave node's figures are those of the final instant, not of its last periodic
    # status (every 20 steps: 30 steps gave 21 states received)
    assert figures["wave"]["states_received"] >= 31
    assert figures["wave"]["forecasts_published"] >= 31
    assert set(run["exit_codes"]) == {"plant", "wave", "mpc", "weight_ctrl"}
    assert _processes_with(tag) == []


def test_degwec_run_with_the_causal_forecast_matches_simulate(tmp_path):
    # 240 s: the default AR model is fitted from 90 s on (72 s of history needed, refits
    # every 30 s), so most of the run is controlled on the model's forecasts.
    tag = f"/e2e_ar_{os.getpid()}"
    common = ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--plant",
              "nominal", "--horizon", "10", "--duration", "240", "--forecast", "ar", "--quiet"]
    run_summary = tmp_path / "run.json"
    proc = subprocess.run(
        degwec_process("run", *common, "--topic-prefix", tag, "--domain-id", _domain(),
                       "--summary", str(run_summary), "--trace", str(tmp_path / "run.csv")),
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    sim_summary = tmp_path / "sim.json"
    proc_sim = subprocess.run(
        degwec_process("simulate", *common, "--summary", str(sim_summary), "--trace",
                       str(tmp_path / "sim.csv")), capture_output=True, text=True, timeout=600)
    assert proc_sim.returncode == 0, proc_sim.stderr
    run, sim = json.loads(run_summary.read_text()), json.loads(sim_summary.read_text())
    assert run["complete"] and run["mpc_steps"] == 480
    assert run["scenario"]["wave"]["forecast"] == "ar"
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2"):
        assert run[key] == sim[key], key
    run_u = [line.split(",")[1] for line in (tmp_path / "run.csv").read_text().splitlines()]
    sim_u = [line.split(",")[1] for line in (tmp_path / "sim.csv").read_text().splitlines()]
    assert run_u == sim_u
    # The wave node's last status (instant 460 of 480) scored nearly the same forecasts as
    # the offline loop's summary (all of them).
    assert list(run["forecast_skill"]) == list(sim["forecast_skill"]) == ["0-5s", "5-10s"]
    for band, value in sim["forecast_skill"].items():
        assert run["forecast_skill"][band] == pytest.approx(value, abs=0.05), band
    assert run["nodes"]["wave"]["forecasts_scored"] > 400
    assert _processes_with(tag) == []


def _run_and_simulate(tmp_path, tag: str, common: list[str]) -> tuple[dict, dict, list, list]:
    """``degwec run`` (processes, lockstep) and ``degwec simulate`` with the same options:
    both summaries and both traces without the solve times (the only wall-clock column)."""
    run_summary, sim_summary = tmp_path / "run.json", tmp_path / "sim.json"
    proc = subprocess.run(
        degwec_process("run", *common, "--topic-prefix", tag, "--domain-id", _domain(),
                       "--summary", str(run_summary), "--trace", str(tmp_path / "run.csv")),
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    proc_sim = subprocess.run(
        degwec_process("simulate", *common, "--summary", str(sim_summary), "--trace",
                       str(tmp_path / "sim.csv")), capture_output=True, text=True, timeout=600)
    assert proc_sim.returncode == 0, proc_sim.stderr
    traces = []
    for name in ("run.csv", "sim.csv"):
        rows = [line.split(",") for line in (tmp_path / name).read_text().splitlines()]
        timing = rows[0].index("solve_ms")
        traces.append([row[:timing] + row[timing + 1:] for row in rows])
    assert _processes_with(tag) == []
    return (json.loads(run_summary.read_text()), json.loads(sim_summary.read_text()),
            traces[0], traces[1])


def test_degwec_run_on_a_scheduled_sea_matches_simulate(tmp_path):
    # 120 s on the generated sea whose state changes from 20 s to 100 s (Hs 0.3 -> 0.5 m,
    # Tp 10 -> 13 s): plant and wave node each build the scheduled sea from the file.
    schedule = tmp_path / "sea.csv"
    schedule.write_text("t_s,Hs_m,Tp_s\n20,0.3,10\n100,0.5,13\n")
    run, sim, run_trace, sim_trace = _run_and_simulate(
        tmp_path, f"/e2e_sea_{os.getpid()}",
        ["--sea-schedule", str(schedule), "--seed", "3", "--plant", "nominal", "--horizon", "10",
         "--duration", "120", "--quiet"])
    assert run["complete"] and run["mpc_steps"] == 240
    assert run["scenario"]["wave"]["sea_schedule"] == str(schedule)
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2"):
        assert run[key] == sim[key], key
    # The whole trace: state, costs, input, weights, solver.
    assert len(run_trace) == 241 and run_trace == sim_trace


def test_degwec_run_with_the_budget_supervisor_matches_simulate(tmp_path):
    # A tiny budget on seed 4 with an evaluation every 2 s: the budget rule raises the index
    # twice (6 -> 8 -> 10) while the damage lags and lowers it (10 -> 8) when it comes.
    run, sim, run_trace, sim_trace = _run_and_simulate(
        tmp_path, f"/e2e_budget_{os.getpid()}",
        ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--plant", "nominal",
         "--horizon", "10", "--duration", "80", "--adaptive", "--supervisor", "budget",
         "--damage-target", "6e-6", "--target-time", "70", "--eval-every", "2", "--quiet"])
    assert run["complete"] and run["mpc_steps"] == 160
    assert run["scenario"]["supervisor"] == sim["scenario"]["supervisor"] == "budget"
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2", "final_index", "index_changes"):
        assert run[key] == sim[key], key
    assert sim["index_changes"] >= 3, "the scenario should move the index both ways"
    # The whole trace, the index history included.
    assert len(run_trace) == 161 and run_trace == sim_trace
    index = sim_trace[0].index("weight_index")
    assert {"6", "8", "10"} <= {row[index] for row in sim_trace[1:]}
    assert run["nodes"]["weight_ctrl"]["changes"] == sim["index_changes"]


def test_degwec_run_with_the_budget_supervisor_on_a_scheduled_sea_matches_simulate(tmp_path):
    # The budget rule on a sea that rises from 10 s to 50 s (Hs 0.25 -> 0.5 m): the plant
    # reports the sea state in plant/costs and the rule converts its window by it.  Offline,
    # the conversion changes the index history (6 -> 8 -> 6 -> 5; unconverted 6 -> 8 -> 7 -> 6),
    # so the lockstep run equal to simulate shows the sea state reached the rule in time.
    schedule = tmp_path / "rise.csv"
    schedule.write_text("t_s,Hs_m,Tp_s\n10,0.25,10\n50,0.5,13\n")
    args = ["--sea-schedule", str(schedule), "--seed", "3", "--plant", "nominal",
            "--horizon", "10", "--duration", "80", "--adaptive", "--supervisor", "budget",
            "--damage-target", "1e-4", "--target-time", "70", "--eval-every", "2"]
    parser = argparse.ArgumentParser()
    add_scenario_arguments(parser)
    scenario = scenario_from_args(parser.parse_args(args))
    unconverted = run_closed_loop(scenario, supervisor=functools.partial(
        make_weight_controller, budget_sea_exponent=0.0))
    run, sim, run_trace, sim_trace = _run_and_simulate(
        tmp_path, f"/e2e_budget_sea_{os.getpid()}", [*args, "--quiet"])
    assert run["complete"] and run["mpc_steps"] == 160
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2", "final_index", "index_changes"):
        assert run[key] == sim[key], key
    assert len(run_trace) == 161 and run_trace == sim_trace
    index = sim_trace[0].index("weight_index")
    history = [int(row[index]) for row in sim_trace[1:]]
    assert history != [r.weight_index for r in unconverted.rows]
    assert sim["index_changes"] >= 3 and min(history) < 6 < max(history)


def test_ctrl_c_stops_every_process_and_still_writes_the_summary(tmp_path):
    tag = f"/e2e_int_{os.getpid()}"
    summary = tmp_path / "summary.json"
    proc = subprocess.Popen(
        degwec_process("run", "--horizon", "10", "--duration", "3000", "--topic-prefix", tag,
                       "--domain-id", _domain(), "--summary", str(summary)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Wait until steps complete (progress lines on stderr), then press Ctrl-C.
        deadline = time.monotonic() + 120
        seen = ""
        while time.monotonic() < deadline and not re.search(r"step [1-9][0-9]*/", seen):
            chunk = proc.stderr.read(16)
            if not chunk:  # the runner ended before a step was done
                break
            seen += chunk
        assert len(_processes_with(tag)) >= 4, \
            f"the node processes should be running; runner exit {proc.poll()}, stderr: {seen}"
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            alive = _processes_with(tag)
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"degwec run did not stop within 60 s of SIGINT; processes still "
                        f"alive: {alive}; stderr tail: {err[-2000:]}")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    data = json.loads(summary.read_text())
    assert data["interrupted"] and not data["complete"]
    assert 0 < data["mpc_steps"] < 6000
    deadline = time.monotonic() + 10
    while _processes_with(tag) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(tag) == []


def test_degwec_run_from_measurements_matches_simulate(tmp_path):
    # 90 s from the sensors through the estimator node, with a plant whose DEG capacitance
    # differs from the controller's model: the MPC holds its fallback plan while the
    # estimate settles (5 s), then solves from the estimate; the last 30 s are scored.
    run, sim, run_trace, sim_trace = _run_and_simulate(
        tmp_path, f"/e2e_kf_{os.getpid()}",
        ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--horizon", "10",
         "--duration", "90", "--estimator", "kf", "--plant-param", "capacitance_C0=1.1",
         "--quiet"])
    assert run["complete"] and run["mpc_steps"] == 180
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2"):
        assert run[key] == sim[key], key
    assert len(run_trace) == 181 and run_trace == sim_trace
    status = sim_trace[0].index("solver_status")
    assert {row[status] for row in sim_trace[1:11]} == {"Estimate_Invalid"}
    estimation, offline = run["estimation"], sim["estimation"]
    for key in ("excitation_nrmse", "theta_rmse_rad", "delta_rmse_rad_s"):
        assert estimation[key] == pytest.approx(offline[key], rel=1e-6), key
    assert estimation["z_nrmse"] == pytest.approx(offline["z_nrmse"], rel=1e-6)
    for key in ("invalid_steps", "samples", "missing", "restarts", "updates", "dropped"):
        assert estimation[key] == offline[key], key
    assert set(estimation["cost_ms"]) == {"median", "p95", "max"}
    figures = run["nodes"]
    assert figures["estimator"]["periods"] == 180
    assert figures["estimator"]["dropped_messages"] == 0
    assert figures["mpc"]["estimate_invalid"] == 10
    assert set(run["exit_codes"]) == {"plant", "wave", "mpc", "weight_ctrl", "estimator"}


def test_degwec_run_from_measurements_with_the_causal_forecast_matches_simulate(tmp_path):
    # 150 s: the AR model fits on the estimated excitation from 90 s on; the wave node
    # answers the estimator's instants.
    run, sim, run_trace, sim_trace = _run_and_simulate(
        tmp_path, f"/e2e_kf_ar_{os.getpid()}",
        ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--horizon", "10",
         "--duration", "150", "--estimator", "kf", "--forecast", "ar", "--velocity-noise",
         "off", "--quiet"])
    assert run["complete"] and run["mpc_steps"] == 300
    assert run["scenario"]["wave"]["forecast"] == "ar"
    for key in ("J1_MJ", "J1_with_storage_MJ", "J2"):
        assert run[key] == sim[key], key
    assert len(run_trace) == 301 and run_trace == sim_trace
    assert run["estimation"]["excitation_nrmse"] == \
        pytest.approx(sim["estimation"]["excitation_nrmse"], rel=1e-6)
    assert run["nodes"]["wave"]["states_received"] >= 300
