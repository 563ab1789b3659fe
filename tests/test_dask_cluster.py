"""Sweeps on a real dask.distributed cluster, and what its workers need.

The module fixture starts ``dask scheduler`` and two ``dask worker`` processes (one process,
one thread each) on 127.0.0.1 with the test's Python, the way the README describes a
cluster, and stops them all at the end (terminate, then kill; nothing may be left).  The
tests drive it through ``degwec pareto --dask-scheduler`` and compare with local runs.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from helpers import DEGWEC_SCRIPT

from degwec_experiments import sweep
from degwec_plant.wave_spec import WaveSpec
from degwec_system.scenario import Scenario

RECORD = str(Path(__file__).parent / "data" / "wave_records_excerpt.csv")
# Two fixed weights over 30 s where the optimum actuates above the damage threshold, so the
# front has two different points (J2 > 0 for the small weight); the CasADi VM, no compilation.
PARETO = ["pareto", "--wave-record", RECORD, "--wave-columns", "seed_1_Nm", "--t0", "100",
          "--w2", "0.05,0.95", "--duration", "30", "--horizon", "20", "--step", "1",
          "--mpc-option", "codegen=none", "--no-plots", "--quiet"]
# Generous: start-up on a loaded 2-core machine; these bound waits, they assert nothing.
START_TIMEOUT_S = 180.0
STOP_TIMEOUT_S = 60.0
RUN_TIMEOUT_S = 900.0
#: What depends on the machine's speed, not on the computation.
TIMING_KEYS = ("solve_ms", "wall_time_s", "mpc_build_s")


# ------------------------------------------------------------------------------------------
# processes
# ------------------------------------------------------------------------------------------
def _group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # gone meanwhile
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # state, ppid, pgrp, ...
        if fields[0] != "Z" and int(fields[2]) == pgid:
            members.append(int(entry.name))
    return members


def _wait_for(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return bool(condition())
        time.sleep(0.1)
    return True


def _start(argv: list[str], log: Path, cwd: Path) -> subprocess.Popen:
    """A dask process in a process group of its own (its children included)."""
    with log.open("w") as out:
        return subprocess.Popen([sys.executable, "-m", "dask", *argv], cwd=cwd,
                                stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM (dask closes cleanly), SIGKILL to the whole group if anything is left."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pass
    if _group_members(proc.pid):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(STOP_TIMEOUT_S)
    _wait_for(lambda: not _group_members(proc.pid), STOP_TIMEOUT_S)


def _scheduler_address(path: Path) -> str:
    try:
        return json.loads(path.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return ""


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    distributed = pytest.importorskip("distributed")
    base = tmp_path_factory.mktemp("dask_cluster")
    scheduler_file = base / "scheduler.json"
    loopback = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    processes: list[subprocess.Popen] = []
    client = None
    try:
        processes.append(_start(["scheduler", "--scheduler-file", str(scheduler_file),
                                 "--port", "0", *loopback], base / "scheduler.log", base))
        _wait_for(lambda: _scheduler_address(scheduler_file) or processes[0].poll() is not None,
                  START_TIMEOUT_S)
        address = _scheduler_address(scheduler_file)
        assert address.startswith("tcp://127.0.0.1:"), (base / "scheduler.log").read_text()
        for i in (1, 2):
            processes.append(_start(
                ["worker", address, "--nworkers", "1", "--nthreads", "1", "--name",
                 f"worker{i}", "--local-directory", str(base / f"worker{i}"), *loopback],
                base / f"worker{i}.log", base))
        client = distributed.Client(address, timeout=START_TIMEOUT_S)
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield SimpleNamespace(address=address, client=client,
                              worker_pids=set(client.run(os.getpid).values()))
    finally:
        if client is not None:
            client.close()
        # Workers first: a worker whose scheduler is gone waits for it before closing.
        for proc in reversed(processes):
            _stop(proc)
        left = {p.pid: _group_members(p.pid) for p in processes}
        assert not any(left.values()), f"dask processes left running: {left}"


def _run_degwec_script(argv: list[str]) -> subprocess.CompletedProcess:
    """Run the installed ``degwec`` script with ``argv``; it must succeed."""
    assert DEGWEC_SCRIPT.is_file(), f"{DEGWEC_SCRIPT} is missing (run tools/bootstrap.sh --test)"
    proc = subprocess.run([str(DEGWEC_SCRIPT), *argv], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    return proc


def _cases(out: Path) -> dict[str, dict]:
    docs = [json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))]
    return {doc["key"]: doc for doc in docs}


def _numbers(doc: dict) -> dict:
    """A case result without what depends on the machine's speed."""
    result = doc["result"]
    return {"trace": {k: v for k, v in result["trace"].items() if k not in TIMING_KEYS},
            "summary": {k: v for k, v in result["summary"].items() if k not in TIMING_KEYS}}


def _pid(where: str) -> int:
    return int(where.rpartition(":")[2])


# ------------------------------------------------------------------------------------------
# tests
# ------------------------------------------------------------------------------------------
def test_pareto_on_the_cluster_equals_the_local_run(cluster, tmp_path):
    remote, local = tmp_path / "cluster", tmp_path / "local"
    _run_degwec_script([*PARETO, "--out", str(remote), "--dask-scheduler", cluster.address])
    _run_degwec_script([*PARETO, "--out", str(local), "--jobs", "1"])

    front = {d: json.loads((d / "pareto_front.json").read_text()) for d in (remote, local)}
    for rows in front.values():
        for row in rows:
            del row["solve_ms_median"], row["solve_ms_p95"]
    assert front[remote] == front[local]
    assert front[local][0]["J2"] > front[local][1]["J2"] > 0.0  # two different points

    cases = {d: _cases(d) for d in (remote, local)}
    assert len(cases[local]) == 2 and cases[remote].keys() == cases[local].keys()
    for key, doc in cases[remote].items():
        assert doc["case"] == cases[local][key]["case"]
        assert _numbers(doc) == _numbers(cases[local][key])
        # computed by the cluster's workers; the caller wrote the files and the log
        assert _pid(doc["computed"]["where"]) in cluster.worker_pids
    logged = [line.split() for line in (remote / sweep.EXECUTION_LOG).read_text().splitlines()]
    assert sorted(line[0] for line in logged) == sorted(cases[remote])
    assert {_pid(line[2]) for line in logged} <= cluster.worker_pids

    # A rerun against the cluster reuses every stored case.
    _run_degwec_script([*PARETO, "--out", str(remote), "--dask-scheduler", cluster.address])
    assert len((remote / sweep.EXECUTION_LOG).read_text().splitlines()) == 2


@pytest.mark.ros
def test_ros_cases_run_their_nodes_on_the_workers(cluster, tmp_path):
    argv = ["pareto", "--wave-record", RECORD, "--wave-columns", "seed_1_Nm", "--t0", "100",
            "--w2", "0.1,0.5", "--duration", "3", "--horizon", "5", "--step", "0.5",
            "--no-plots", "--quiet"]
    ros, offline = tmp_path / "ros", tmp_path / "offline"
    # The cases run in the test's exported ROS_DOMAIN_ID, each in a namespace of its own.
    _run_degwec_script([*argv, "--ros", "--out", str(ros),
                        "--dask-scheduler", cluster.address])
    _run_degwec_script([*argv, "--out", str(offline), "--jobs", "1"])
    by_w2 = {d: {doc["case"]["config"]["scenario"]["w2"]: doc for doc in _cases(d).values()}
             for d in (ros, offline)}
    assert sorted(by_w2[ros]) == sorted(by_w2[offline]) == [0.1, 0.5]
    for w2, doc in by_w2[ros].items():
        assert doc["case"]["config"]["backend"] == "ros"
        a, b = _numbers(doc), _numbers(by_w2[offline][w2])
        assert a["trace"] == b["trace"]
        for name in ("J1_MJ", "J1_with_storage_MJ", "J2", "mpc_steps", "final_index"):
            assert a["summary"][name] == b["summary"][name], name
        # The nodes ran in a child process on a worker's host (not in the worker itself)
        # and left the case's bag under OUT/bags/<key>/ on that host (here: the same disk).
        assert _pid(doc["computed"]["where"]) not in cluster.worker_pids
        bag = ros / "bags" / doc["key"]
        assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))


# ------------------------------------------------------------------------------------------
# what a worker checks (no cluster needed)
# ------------------------------------------------------------------------------------------
def _tiny_case(record: str) -> sweep.Case:
    return sweep.closed_loop_case(
        Scenario(wave=WaveSpec(record=record, column="seed_1_Nm"), duration_s=3.0,
                 horizon_s=3.0, step_s=1.0, plant="nominal", t0=100.0, w2=0.5),
        label="tiny", mpc_options={"codegen": "none"})


def test_a_worker_refuses_a_missing_or_different_wave_record(tmp_path):
    record = tmp_path / "record.csv"
    shutil.copyfile(RECORD, record)
    case = _tiny_case(str(record))
    assert sweep.execute_case(case)["key"] == case.key
    with record.open("a") as handle:  # the same path, other contents
        handle.write("# another copy\n")
    with pytest.raises(sweep.SweepError, match="has other contents .* same file at the same"):
        sweep.execute_case(case)
    record.unlink()
    with pytest.raises(sweep.SweepError, match="cannot be read on .* at the same path"):
        sweep.execute_case(case)


def test_a_case_in_a_child_process_gives_the_same_document(tmp_path):
    case = _tiny_case(RECORD)
    isolated = sweep.execute_case_isolated(case, {"out_dir": str(tmp_path)})
    assert isolated["key"] == case.key
    assert _pid(isolated["computed"]["where"]) != os.getpid()
    assert _numbers(isolated) == _numbers(sweep.execute_case(case))
    beyond = sweep.closed_loop_case(
        Scenario(wave=WaveSpec(record=RECORD, column="seed_1_Nm"), duration_s=600.0,
                 horizon_s=3.0, step_s=1.0, plant="nominal", t0=100.0),
        label="beyond the record", mpc_options={"codegen": "none"})
    with pytest.raises(sweep.SweepError, match="'beyond the record' in a child process"):
        sweep.execute_case_isolated(beyond)
