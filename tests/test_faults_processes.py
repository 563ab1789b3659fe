"""Fault injection with the nodes as separate processes (as ``degwec run`` starts them).

- The MPC process is killed mid-run: the plant applies the safe input after its timeout,
  says so (status, log), and uses plans again once a new MPC process is up; the recording
  (recorder process, read back) shows the gap: no plan for those instants, a plant/status
  ``safe`` event for each of them, u = 0 applied.
- The weight supervisor is killed: the lockstep MPC does not block (stale weights, said in
  its status); a restarted supervisor takes over from its state file.
- The recorder is killed with SIGKILL during ``degwec run``: the run goes on to the end and
  says so; ``degwec bag repair`` recovers every message up to the last chunk.
- The bag's filesystem fills up: the recorder stops with a clear error, the run goes on.
- The runner keeps DDS discovery on this host unless ``--network``.

Every test uses its own topic prefix; waits are on conditions, never fixed sleeps.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_bringup.bag import BagReader
from degwec_bringup.monitor import RunMonitor
from degwec_bringup.runner import RunOptions, SystemRun, node_commands
from degwec_plant import interfaces as itf
from degwec_plant.ros_messages import status_values, step_index
from degwec_plant.scenario import Scenario, WaveSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"
STEP_S = 0.5


def _processes_with(tag: str) -> list[str]:
    out = subprocess.run(["ps", "-ww", "-eo", "pid,args"], capture_output=True,
                         text=True).stdout
    return [line for line in out.splitlines() if tag in line and "ps -ww" not in line]


def _pid_of(tag: str, module: str) -> int:
    lines = [line for line in _processes_with(tag) if module in line]
    assert len(lines) == 1, lines
    return int(lines[0].split()[0])


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


class StatusLog:
    """Every status message of the given relative topics, by topic."""

    def __init__(self, node: Node, prefix: str, names) -> None:
        self.messages: dict[str, list[tuple[int, str, dict[str, str]]]] = {n: [] for n in names}
        for name in names:
            node.create_subscription(
                DiagnosticArray, itf.topic(prefix, name),
                lambda m, name=name: self.messages[name].append(
                    (int(m.status[0].level[0]), m.status[0].message, status_values(m))),
                itf.STATUS)


class ProcessSystem:
    """The node processes of a scenario (commands of ``degwec run``) plus an in-process
    monitor; a context manager that stops every process."""

    def __init__(self, ros_context, scenario: Scenario, options: RunOptions, log_dir: Path,
                 extra: dict[str, list[str]] | None = None) -> None:
        self.commands = node_commands(scenario, options)
        # This harness starts the plant itself once its peers are up (degwec run starts it
        # with the others and releases its hold): no hold here.
        self.commands["plant"] = [a.replace("hold:=true", "hold:=false")
                                  for a in self.commands["plant"]]
        for name, args in (extra or {}).items():
            self.commands[name] = self.commands[name] + args
        self.scenario, self.options = scenario, options
        self.killed: set[str] = set()
        self.system = SystemRun(self.commands, _env(), log_dir)
        self.monitor = RunMonitor(options.topic_prefix, scenario.t0, scenario.step_s,
                                  expect_recorder=bool(options.bag), context=ros_context)
        self.executor = SingleThreadedExecutor(context=ros_context)
        self.executor.add_node(self.monitor)
        self.status = StatusLog(self.monitor, options.topic_prefix,
                                (itf.TOPIC_MPC_STATUS, itf.TOPIC_WEIGHT_STATUS,
                                 itf.TOPIC_PLANT_STATUS))

    def __enter__(self) -> ProcessSystem:
        self.system.__enter__()
        self.system.start([n for n in self.commands if n != "plant"])
        topics = [itf.topic(self.options.topic_prefix, t) for t in
                  (itf.TOPIC_PLAN, itf.TOPIC_FORECAST, itf.TOPIC_WEIGHTS)]
        assert self.spin(lambda: all(self.monitor.count_publishers(t) for t in topics)
                         and self.monitor.recorder_ready(), 120.0), self.logs()
        self.system.start(["plant"])
        return self

    def __exit__(self, *exc) -> None:
        self.system.stop()
        self.executor.shutdown(timeout_sec=1.0)
        self.monitor.destroy_node()

    def spin(self, condition, timeout_s: float) -> bool:
        def check() -> bool:
            dead = {n: c for n, c in self.system.dead().items() if n not in self.killed}
            assert not dead, (dead, self.logs())
            return condition()
        return spin_until(self.executor, check, timeout_s)

    def kill(self, name: str) -> None:
        self.killed = self.killed | {name}
        proc = self.system.procs[name]
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL

    def restart(self, name: str) -> None:
        old = self.system.procs.pop(name)
        (self.system.log_dir / f"{name}.log").rename(self.system.log_dir / f"{name}.1.log")
        self.killed = self.killed - {name}
        self.system.start([name])
        assert old.returncode is not None

    def log(self, name: str) -> str:
        return (self.system.log_dir / f"{name}.log").read_text(errors="replace")

    def logs(self) -> str:
        return "\n".join(f"--- {n}\n{self.system.log_tail(n, 8)}" for n in self.commands)


def _bag_messages(bag: Path, prefix: str):
    """(relative topic, step index of the stamp, message) of every stamped message."""
    types = {itf.TOPIC_PLAN: JointTrajectory, itf.TOPIC_STATE: JointState,
             itf.TOPIC_COSTS: JointState, itf.TOPIC_PLANT_STATUS: DiagnosticArray,
             itf.TOPIC_MPC_STATUS: DiagnosticArray}
    out = []
    with BagReader(bag) as reader:
        topics = [itf.topic(prefix, name) for name in types]
        for m in reader.messages(topics):
            name = m.topic[len(prefix) + 1:]
            msg = deserialize_message(m.data, types[name])
            out.append((name, step_index(msg.header.stamp, 0.0, STEP_S), msg))
    return out


def test_killed_mpc_gives_safe_input_then_a_new_mpc_resumes_and_the_bag_shows_the_gap(
        ros_context, tmp_path):
    tag = f"/pf_mpc_{os.getpid()}"
    bag = tmp_path / "bag"
    # 240 steps: the loop (a few ms per step) is still running when the monitor, which
    # polls at 20 Hz, has seen the first steps and the MPC is killed.
    scenario = Scenario(duration_s=120.0, horizon_s=10.0, plant="nominal", w2=0.4)
    options = RunOptions(bag=str(bag), topic_prefix=tag, plan_timeout_s=0.5)
    n = scenario.n_steps
    with ProcessSystem(ros_context, scenario, options, tmp_path / "logs") as run:
        monitor = run.monitor
        assert run.spin(lambda: monitor.completed_steps() >= 6, 120.0), run.logs()
        run.kill("mpc")
        k_kill = monitor.completed_steps()
        plant_status = run.status.messages[itf.TOPIC_PLANT_STATUS]
        assert run.spin(lambda: sum(1 for s in plant_status if s[2].get("event") == "safe")
                        >= 3, 60.0), run.logs()
        assert any(level == 1 and "safe input" in message
                   for level, message, _ in plant_status)
        run.restart("mpc")
        assert run.spin(lambda: monitor.plant_finished, 180.0), run.logs()
        assert run.spin(lambda: monitor.completed_steps() >= n, 10.0)
        final = monitor.node_status["plant"]
        plant_log = run.log("plant")
    assert _processes_with(tag) == []
    safe_steps = int(final["safe_input_steps"])
    assert safe_steps >= 3 and int(final["steps"]) == n
    assert "applying the safe input u = 0" in plant_log

    messages = _bag_messages(bag, tag)
    states = sorted(k for name, k, _ in messages if name == itf.TOPIC_STATE)
    plans = {k for name, k, _ in messages if name == itf.TOPIC_PLAN}
    applied = {k: msg.position[3] for name, k, msg in messages if name == itf.TOPIC_COSTS}
    safe = {k - 1 for name, k, msg in messages if name == itf.TOPIC_PLANT_STATUS
            and status_values(msg).get("event") == "safe"}
    assert sorted(set(states)) == list(range(n + 1)), "every instant's state is in the bag"
    gap = sorted(set(range(n)) - plans)
    # The gap: contiguous instants from the kill on, each one a recorded safe-input event
    # with u = 0 applied; plans before and after it (the loop resumed).
    assert gap and gap == list(range(gap[0], gap[-1] + 1)), gap
    assert gap[0] >= k_kill - 1 and gap[-1] < n - 1
    assert set(gap) <= safe and len(safe) == safe_steps
    assert all(applied[k + 1] == 0.0 for k in safe)
    assert min(plans) == 0 and max(plans) >= n - 1
    # The new MPC solved normally (its statuses are in the bag).
    solved_after = [status_values(msg) for name, k, msg in messages
                    if name == itf.TOPIC_MPC_STATUS and k > gap[-1]]
    assert solved_after and all(v["fallback"] == "none" for v in solved_after
                                if "fallback" in v)


def test_killed_supervisor_does_not_block_and_its_restart_resumes_from_the_state_file(
        ros_context, tmp_path):
    tag = f"/pf_sup_{os.getpid()}"
    state_file = tmp_path / "weight_ctrl_state.json"
    # Long enough that the loop is still running when the new supervisor is up.
    scenario = Scenario(duration_s=600.0, horizon_s=10.0, plant="nominal", index=15,
                        adaptive=True, damage_target=1e-3, target_time_s=100.0,
                        eval_every_s=2.5,
                        wave=WaveSpec(record=str(EXCERPT), column="seed_4_Nm"))
    options = RunOptions(topic_prefix=tag, plan_timeout_s=10.0)
    extra = {"weight_ctrl": ["-p", f"state_file:={state_file}"],
             "mpc": ["-p", "weights_timeout_s:=0.5"]}
    with ProcessSystem(ros_context, scenario, options, tmp_path / "logs", extra) as run:
        weight_status = run.status.messages[itf.TOPIC_WEIGHT_STATUS]
        mpc_status = run.status.messages[itf.TOPIC_MPC_STATUS]
        assert run.spin(lambda: any(int(s[2].get("changes", 0)) >= 1 for s in weight_status),
                        180.0), run.logs()
        evaluations = int(weight_status[-1][2]["evaluations"])
        assert run.spin(lambda: int(weight_status[-1][2]["evaluations"]) > evaluations, 60.0)
        run.kill("weight_ctrl")
        saved = json.loads(state_file.read_text())
        assert run.spin(lambda: sum(1 for s in mpc_status
                                    if s[2].get("weights_stale") == "true") >= 4, 60.0), \
            run.logs()
        assert "solving with the last weights" in run.log("mpc")
        stale = [s for s in mpc_status if s[2].get("weights_stale") == "true"]
        assert all(s[0] >= 1 and "stale weights" in s[1] for s in stale)
        assert len({s[2]["w2"] for s in stale}) == 1, "the last weights are kept"
        before_restart = len(weight_status)
        run.restart("weight_ctrl")
        assert run.spin(lambda: len(weight_status) > before_restart + 2, 60.0), run.logs()
        assert run.spin(lambda: run.monitor.plant_finished, 240.0), run.logs()
        restart_log = run.log("weight_ctrl")
        final_plant = run.monitor.node_status["plant"]
    assert _processes_with(tag) == []
    # The restarted supervisor took over the recorded state, not a fresh one.
    assert f"index {saved['index']}" in restart_log and "restored weight controller" in \
        restart_log
    # Its counters go on from the saved ones (its very first status, published before the
    # monitor may have discovered the new process, can be missed: look at all of them).
    after = [s[2] for s in weight_status[before_restart:]]
    assert saved["evaluations"] > 0 and saved["changes"] >= 1
    assert all(int(v["evaluations"]) >= saved["evaluations"] for v in after)
    assert all(int(v["changes"]) >= saved["changes"] for v in after)
    initial = [v for v in after if v["step_index"] == ""]
    assert all(int(v["index"]) == saved["index"] for v in initial)
    assert int(after[-1]["evaluations"]) > saved["evaluations"]
    # Once the supervisor was back, the MPC waited for its weights again.
    later = [s for s in mpc_status[-10:] if "weights_stale" in s[2]]
    assert later and all(s[2]["weights_stale"] == "false" for s in later)
    assert int(final_plant["safe_input_steps"]) == 0
    assert int(final_plant["steps"]) == scenario.n_steps


def _degwec(*args: str) -> list[str]:
    return [sys.executable, "-m", "degwec_bringup.cli", *args]


def _run_args(tag: str, duration: float) -> list[str]:
    return ["run", "--horizon", "10", "--duration", str(duration), "--plant", "nominal",
            "--topic-prefix", tag, "--domain-id", os.environ["ROS_DOMAIN_ID"], "--quiet"]


def test_recorder_killed_during_a_run_the_loop_goes_on_and_repair_recovers_the_bag(
        ros_context, executor, tmp_path):
    tag = f"/pf_rec_{os.getpid()}"
    out = tmp_path / "run"
    probe = Node("recorder_probe", context=ros_context)
    recorder = {}
    probe.create_subscription(DiagnosticArray, itf.topic(tag, "recorder/status"),
                              lambda m: recorder.update(status_values(m)), itf.LATCHED)
    executor.add_node(probe)
    # Long enough that the loop still runs when the first chunks are on disk (the loop
    # steps a 10 s horizon in a few ms: 80 steps were over before the first flush).
    steps = 800
    proc = subprocess.Popen(_degwec(*_run_args(tag, steps * STEP_S), "--out", str(out)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    try:
        assert spin_until(executor, lambda: int(recorder.get("persisted_message_count", 0))
                          >= 150 or proc.poll() is not None, 180.0)
        assert proc.poll() is None, proc.communicate()
        os.kill(_pid_of(tag, "recorder_node"), signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stderr
    assert "recording failed: recorder exited with code -9" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["mpc_steps"] == steps and not summary["error"]
    assert summary["nodes"]["plant"]["safe_input_steps"] == 0
    assert summary["recorder_error"]
    assert _processes_with(tag) == []

    repaired = subprocess.run(_degwec("bag", "repair", str(out / "bag")), capture_output=True,
                              text=True, timeout=120)
    assert repaired.returncode == 0, repaired.stderr + repaired.stdout
    with BagReader(out / "bag") as reader:
        state_topic = itf.topic(tag, itf.TOPIC_STATE)
        stamps = [step_index(deserialize_message(m.data, JointState).header.stamp, 0.0, STEP_S)
                  for m in reader.messages([state_topic])]
        total = sum(1 for _ in reader.messages())
    # Everything up to the last chunk: a prefix of the run with no hole.
    assert total >= 150
    assert stamps == list(range(len(stamps))) and 0 < len(stamps) <= steps + 1


def test_full_disk_stops_the_recorder_with_a_clear_error_and_the_loop_goes_on(tmp_path):
    tiny = tmp_path / "tiny"
    tiny.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(tiny)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {mounted.stderr.strip()}")
    tag = f"/pf_full_{os.getpid()}"
    try:
        proc = subprocess.run(
            _degwec(*_run_args(tag, 30.0), "--bag", str(tiny / "bag"), "--summary",
                    str(tmp_path / "summary.json")),
            capture_output=True, text=True, timeout=300, env=_env())
    finally:
        subprocess.run(["umount", str(tiny)], capture_output=True)
    assert proc.returncode == 1, proc.stderr
    assert "recording failed" in proc.stderr
    assert "No space left on device" in proc.stderr, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] and summary["mpc_steps"] == 60
    assert summary["nodes"]["plant"]["safe_input_steps"] == 0
    assert _processes_with(tag) == []


@pytest.mark.parametrize("network", [False, True])
def test_runner_keeps_dds_discovery_on_this_host_unless_network(tmp_path, network,
                                                                monkeypatch):
    """The children's environment: LOCALHOST discovery by default (checked on the command
    environment the runner builds, without starting ROS)."""
    from degwec_bringup import runner

    seen = {}

    class Stop(Exception):
        pass

    def fake_enter(self):
        seen.update(self.env)
        raise Stop

    # run_system exports its domain and discovery range into this process too: restore them.
    monkeypatch.setenv("ROS_DOMAIN_ID", os.environ["ROS_DOMAIN_ID"])
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    monkeypatch.setattr(runner.SystemRun, "__enter__", fake_enter)
    scenario = Scenario(duration_s=1.0, horizon_s=10.0, plant="nominal")
    with pytest.raises(Stop):
        runner.run_system(scenario, RunOptions(network=network, domain_id=97,
                                               log_dir=str(tmp_path)))
    assert seen["ROS_DOMAIN_ID"] == "97"
    assert seen["ROS_AUTOMATIC_DISCOVERY_RANGE"] == ("SUBNET" if network else "LOCALHOST")
