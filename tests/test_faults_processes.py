"""Fault injection with the nodes as separate processes (as ``degwec run`` starts them).

- ``degwec run`` supervises its nodes: a wave node, MPC or supervisor killed with SIGKILL in
  the middle of a lockstep and of a real-time run is started again, the run completes on its
  own (exit 0) and its summary and bag cover the whole duration; the restarted supervisor
  resumes from its state file.  The plant's death, and any death with ``--no-respawn``,
  ends the run with an error and the summary of what was gathered.
- The MPC process is killed mid-run without a runner: the plant applies the safe input after
  its timeout, says so (status, log), and uses plans again once a new MPC process is up; the
  recording shows the gap: no plan for those instants, a ``safe`` event for each, u = 0.
- The recorder is killed with SIGKILL during ``degwec run``: the run goes on to the end and
  says so; ``degwec bag repair`` recovers every message up to the last chunk.
- The bag's filesystem fills up: the recorder stops with a clear error, the run goes on.
- The runner keeps DDS discovery on this host unless ``--network``.

No test races the loop's speed: a node is killed while the plant is paused at a known step
(``pause_at_step``; the pause shows in the plant's parameters, which are read through its
parameter service, so no message can be missed), then the plant is released.  Every test
uses its own topic prefix; waits are on conditions, never fixed sleeps.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import degwec_process, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_bag import BagReader
from degwec_ros import topics as itf
from degwec_ros.messages import status_values
from degwec_ros.timegrid import step_index
from degwec_system.monitor import RunMonitor
from degwec_system.node_params import RunOptions, node_commands
from degwec_system.processes import SystemRun
from degwec_system.scenario import Scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STEP_S = 0.5
#: Module of each node process, as it appears on its command line.
MODULES = {"plant": "plant_node", "wave": "wave_node", "mpc": "mpc_node",
           "weight_ctrl": "weight_ctrl_node", "recorder": "recorder_node"}


def _processes_with(tag: str) -> list[str]:
    out = subprocess.run(["ps", "-ww", "-eo", "pid,args"], capture_output=True,
                         text=True).stdout
    return [line for line in out.splitlines() if tag in line and "ps -ww" not in line]


def _pids_of(tag: str, module: str) -> set[int]:
    return {int(line.split()[0]) for line in _processes_with(tag) if module in line}


def _pid_of(tag: str, module: str) -> int:
    pids = _pids_of(tag, module)
    assert len(pids) == 1, _processes_with(tag)
    return pids.pop()


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env["PYTHONFAULTHANDLER"] = "1"  # a crash of a node leaves its Python stack in its log
    return env


class PlantControl:
    """The plant's pause control through its parameter service (as ``ros2 param``)."""

    def __init__(self, node: Node, spin, name: str = "/plant") -> None:
        self.client = AsyncParameterClient(node, name)
        self.spin = spin  # spin(condition, timeout_s) -> bool

    def _call(self, send, timeout_s: float = 60.0):
        """The answer to a request, sent again every 2 s until one comes: a request goes
        only to the servers matched when it is sent (the graph may still hold the service
        of a plant of an earlier run in this domain, e.g. a killed one, whose lease has not
        ended yet; the requests here are idempotent)."""
        futures = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.spin(self.client.services_are_ready, max(0.0, deadline - time.monotonic())):
                futures.append(send())
                if self.spin(lambda: any(f.done() for f in futures), 2.0):
                    return next(f for f in futures if f.done()).result()
        raise AssertionError("the plant's parameter service did not answer")

    def get(self) -> tuple[bool, int] | None:
        """(hold, pause_at_step), or None while the plant's service is not up."""
        if not self.client.services_are_ready():
            return None
        values = self._call(lambda: self.client.get_parameters(
            ["hold", "pause_at_step"])).values
        if len(values) != 2:  # not a plant of this project
            return None
        return values[0].bool_value, values[1].integer_value

    def set(self, **values) -> None:
        """Set parameters in the given order (e.g. the next pause first, then the release)."""
        results = self._call(lambda: self.client.set_parameters(
            [Parameter(k, value=v) for k, v in values.items()])).results
        assert all(r.successful for r in results), [r.reason for r in results]

    def wait_paused(self, timeout_s: float = 120.0, alive=lambda: True) -> bool:
        """Until a ``pause_at_step`` has triggered: hold is true and the request is back at
        -1 (before the release by the runner hold is true with the request still set)."""
        def paused() -> bool:
            return not alive() or self.get() == (True, -1)
        return self.spin(paused, timeout_s) and alive()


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
             itf.TOPIC_MPC_STATUS: DiagnosticArray, itf.TOPIC_WEIGHTS: JointState}
    out = []
    with BagReader(bag) as reader:
        clocks = (itf.TOPIC_CLOCK, itf.topic(prefix, "clock"))  # global, or the run's own
        topics = [itf.topic(prefix, name) for name in types] + list(clocks)
        for m in reader.messages(topics):
            if m.topic in clocks:
                clock = deserialize_message(m.data, Clock)
                out.append(("clock", step_index(clock.clock, 0.0, STEP_S), clock))
                continue
            name = m.topic[len(prefix) + 1:]
            msg = deserialize_message(m.data, types[name])
            out.append((name, step_index(msg.header.stamp, 0.0, STEP_S), msg))
    return out


def test_killed_mpc_gives_safe_input_then_a_new_mpc_resumes_and_the_bag_shows_the_gap(
        ros_context, tmp_path):
    tag = f"/pf_mpc_{os.getpid()}"
    bag = tmp_path / "bag"
    k_kill = 6
    scenario = Scenario(duration_s=30.0, horizon_s=5.0, plant="nominal", w2=0.4)
    # In a namespace of its own: other systems in this domain never answer for its plant.
    options = RunOptions(bag=str(bag), topic_prefix=tag, namespace=tag, plan_timeout_s=0.5)
    n = scenario.n_steps
    extra = {"plant": ["-p", f"pause_at_step:={k_kill}"]}
    with ProcessSystem(ros_context, scenario, options, tmp_path / "logs", extra) as run:
        monitor = run.monitor
        plant = PlantControl(monitor, run.spin, f"{tag}/plant")
        assert plant.wait_paused(), run.logs()
        run.kill("mpc")
        plant.set(hold=False)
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
    # with u = 0 applied; plans before and after it (the loop resumed).  Every instant without
    # a plan is in it; the restarted MPC's first plan may be in the bag for an instant of the
    # gap too, when it came after the plant's plan timeout (the plant had applied u = 0).
    events = sorted(safe)
    assert events and events == list(range(events[0], events[-1] + 1)), events
    assert events[0] in (k_kill, k_kill + 1) and events[-1] < n - 1
    assert gap and set(gap) <= safe and len(safe) == safe_steps, (gap, events)
    assert all(applied[k + 1] == 0.0 for k in safe)
    assert min(plans) == 0 and max(plans) >= n - 1
    # The new MPC solved normally (its statuses are in the bag).
    solved_after = [status_values(msg) for name, k, msg in messages
                    if name == itf.TOPIC_MPC_STATUS and k > events[-1]]
    assert solved_after and all(v["fallback"] == "none" for v in solved_after
                                if "fallback" in v)


def _run_args(tag: str, duration: float, horizon: float = 10.0) -> list[str]:
    return ["run", "--horizon", str(horizon), "--duration", str(duration), "--plant",
            "nominal", "--topic-prefix", tag, "--domain-id", os.environ["ROS_DOMAIN_ID"],
            "--quiet"]


def _isolated_run_args(tag: str, duration: float, horizon: float = 10.0) -> list[str]:
    """A run whose nodes, topics and clock are in the namespace ``tag`` (in this domain, which
    other systems may share, nothing else answers for its plant)."""
    return ["run", "--horizon", str(horizon), "--duration", str(duration), "--plant",
            "nominal", "--namespace", tag, "--quiet"]


class RunProcess:
    """``degwec run`` as a subprocess and a probe node of this process in its domain."""

    def __init__(self, ros_context, executor, command: list[str], namespace: str) -> None:
        self.probe = Node(f"fault_probe_{os.getpid()}", context=ros_context)
        executor.add_node(self.probe)
        self.executor = executor
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=_env())
        self.plant = PlantControl(self.probe, self.spin, f"{namespace}/plant")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def spin(self, condition, timeout_s: float) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def finish(self, timeout_s: float = 240.0) -> tuple[str, str]:
        return self.proc.communicate(timeout=timeout_s)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
        self.probe.destroy_node()

    def failed(self) -> str:
        if self.proc.poll() is None:
            return "the run is still going"
        out, err = self.proc.communicate()
        return f"degwec run exited with {self.proc.returncode}: {err[-3000:]}"


def _logs_of_failed(summary: dict) -> str:
    """The exit codes and the last lines of the log of each process that did not end with 0."""
    texts = [f"exit codes {summary['exit_codes']}"]
    for name, code in summary["exit_codes"].items():
        if code != 0:
            log = Path(summary["log_dir"]) / f"{name}.log"
            tail = log.read_text(errors="replace").splitlines()[-20:] if log.is_file() else []
            texts.append(f"--- {name} ({code}):\n" + "\n".join(tail))
    return "\n".join(texts)


def _subscriber_gids(node: Node, topic: str, node_name: str) -> set[bytes]:
    """Endpoint ids of the subscriptions of ``node_name`` on ``topic`` (as the graph has
    them: a killed process's endpoints stay until their lease ends)."""
    return {bytes(info.endpoint_gid) for info in node.get_subscriptions_info_by_topic(topic)
            if info.node_name == node_name}


#: The scenario of the respawn tests: 60 steps with a short horizon and an adaptive
#: supervisor that evaluates every 5 steps (so that its state file holds decisions).
RESPAWN_SCENARIO = ["--adaptive", "--index", "15", "--damage-target", "0.001",
                    "--target-time", "100", "--eval-every", "2.5"]
RESPAWN_STEPS = 60
#: The node is killed while the plant is paused at K_KILL; the plant pauses again at
#: K_BACK until the new process is up, so that it takes part in the rest of the run.
K_KILL, K_BACK = 12, 16


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("node", ["wave", "mpc", "weight_ctrl"])
def test_a_killed_node_is_respawned_and_the_run_completes_with_all_of_it_recorded(
        ros_context, executor, tmp_path, node, mode):
    tag = f"/pf_re_{node}_{mode}_{os.getpid()}"
    out = tmp_path / "run"
    n = RESPAWN_STEPS
    scenario = [*RESPAWN_SCENARIO, "--horizon", "5", "--duration", str(n * STEP_S),
                "--plant", "nominal"]
    # The domain is the exported ROS_DOMAIN_ID (conftest sets one per test process): no
    # --domain-id here.
    command = degwec_process("run", *scenario, "--namespace", tag, "--out", str(out), "--quiet",
                             "--pause-at-step", str(K_KILL), "--respawn-delay", "1")
    # Lockstep: a plan timeout that no restart reaches, so the outage costs no step.
    command += ["--realtime", "10"] if mode == "realtime" else ["--plan-timeout", "60"]
    run = RunProcess(ros_context, executor, command, tag)
    reader_topic = itf.topic(tag, itf.TOPIC_COSTS if node == "weight_ctrl"
                             else itf.TOPIC_STATE)
    weights_seen = [-1]  # the step of every weights message this probe received
    run.probe.create_subscription(
        JointState, itf.topic(tag, itf.TOPIC_WEIGHTS),
        lambda m: weights_seen.append(round(
            (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec) / STEP_S)), itf.WEIGHTS)
    try:
        assert run.plant.wait_paused(alive=run.alive), run.failed()
        # The node's subscription as this process's graph sees it (known before the kill,
        # so that only the new process's can turn up later).
        assert run.spin(lambda: _subscriber_gids(run.probe, reader_topic, node), 60.0)
        before = _subscriber_gids(run.probe, reader_topic, node)
        pid = _pid_of(tag, MODULES[node])
        os.kill(pid, signal.SIGKILL)
        # Until the runner has reaped it (it notes the death at the step the plant is at).
        assert run.spin(lambda: not Path(f"/proc/{pid}").exists(), 60.0), run.failed()
        # Released while the node is down (in real time the outage shows as deadline
        # misses); paused again at K_BACK until the restarted process has subscribed.
        run.plant.set(pause_at_step=K_BACK, hold=False)
        assert run.plant.wait_paused(alive=run.alive), run.failed()

        def back() -> bool:
            return not run.alive() or bool(_pids_of(tag, MODULES[node]) - {pid}) and bool(
                _subscriber_gids(run.probe, reader_topic, node) - before)
        assert run.spin(back, 120.0) and run.alive(), run.failed()
        if node == "weight_ctrl":
            # The loop does not wait for the supervisor, so the instants that the plant
            # publishes before its costs writer has matched the new reader never reach that
            # one: released only once the new supervisor has sent the weights of the pending
            # instant (the plant republishes it when the new reader matches; the old process
            # sent them up to K_KILL + 1).  This probe's view of the new subscription
            # (above) can come before the plant's.
            assert run.spin(lambda: not run.alive() or max(weights_seen) >= K_BACK,
                            120.0) and run.alive(), run.failed()
        run.plant.set(hold=False)
        stdout, stderr = run.finish()
    finally:
        run.close()
    assert run.proc.returncode == 0, stderr + stdout
    assert f"node '{node}' exited with code -9" in stderr and "starting it again" in stderr
    assert f"restarts: {node} (exit code -9 at step {K_KILL}" in stdout
    assert _processes_with(tag) == []

    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and not summary["error"] and summary["mpc_steps"] == n
    assert all(math.isfinite(v) for v in summary["solve_ms"].values())
    assert summary["restarts"] == {name: int(name == node)
                                   for name in ("wave", "mpc", "weight_ctrl")}
    (event,) = summary["restart_events"]
    assert event["node"] == node and event["exit_code"] == -signal.SIGKILL
    assert event["step"] == K_KILL and K_KILL <= event["restarted_at_step"] <= K_BACK
    # Every process ended with 0 when the runner stopped it, the restarted one included (the
    # killed one's -9 is its restart event's).
    assert set(summary["exit_codes"]) == {"plant", "wave", "mpc", "weight_ctrl", "recorder"}
    assert summary["exit_codes"] == dict.fromkeys(summary["exit_codes"], 0), \
        _logs_of_failed(summary)
    plant = summary["nodes"]["plant"]
    assert plant["steps"] == n and plant["pauses"] == 2
    outage = plant["deadline_misses"] if mode == "realtime" else plant["safe_input_steps"]
    assert summary["outage_steps"] == outage
    # The node's figures of both processes; the new one did its part of the run.
    first, second = summary["node_processes"][node]
    work = {"wave": "forecasts_published", "mpc": "solves", "weight_ctrl": "evaluations"}
    assert second.get(work[node], 0) > 0
    assert len((out / "trace.csv").read_text().splitlines()) == n + 1

    messages = _bag_messages(out / "bag", tag)
    for topic in (itf.TOPIC_STATE, itf.TOPIC_COSTS, "clock"):
        stamps = {k for name, k, _ in messages if name == topic}
        assert stamps == set(range(n + 1)), f"{topic}: every instant is in the bag"
    planned = {k for name, k, _ in messages if name == itf.TOPIC_PLAN}
    if mode == "lockstep":
        # No step fell back: every instant has its plan, in the bag too.
        assert outage == 0 and planned >= set(range(n))
    else:
        # Every instant without a recorded plan was a deadline miss; with the wave node or
        # the MPC down there were some (the plant ran K_KILL..K_BACK without them).
        assert len(set(range(n)) - planned) <= outage
        assert outage >= (1 if node in ("wave", "mpc") else 0)
    if node == "mpc":
        # Nothing of either process is missing from the bag, and the summary sums them.
        plans = sum(1 for name, _, _ in messages if name == itf.TOPIC_PLAN)
        assert summary["nodes"]["mpc"]["plans_published"] == plans \
            == first["plans_published"] + second["plans_published"]
    log = (out / "logs" / f"{node}.log").read_text()
    assert "----- restart 1 (the previous process exited with code -9" in log
    if node == "weight_ctrl":
        # Every instant from the one the restarted supervisor first saw on has its weights
        # in the bag (a recorder that matched the new process late once lost its first).
        weighted = {k for name, k, _ in messages if name == itf.TOPIC_WEIGHTS}
        assert set(range(K_BACK, n)) <= weighted, sorted(weighted)
        # The restarted supervisor took over from the state file in the run's directory,
        # and its counters go on from the saved ones (they are carried over, not summed).
        state_file = out / "logs" / "weight_ctrl_state.json"
        assert f"restored weight controller state from {state_file}" in log
        saved = json.loads(state_file.read_text())
        assert summary["nodes"]["weight_ctrl"]["evaluations"] == second["evaluations"] \
            == saved["evaluations"] > first["evaluations"] > 0
    if node == "wave" and mode == "lockstep":
        # The restarted wave node serves the same forecasts: the result is that of the
        # offline loop, bit for bit.
        sim = subprocess.run(degwec_process("simulate", *scenario, "--quiet", "--trace",
                                            str(tmp_path / "sim.csv")),
                             capture_output=True, text=True, timeout=300)
        assert sim.returncode == 0, sim.stderr
        column = lambda path: [line.split(",")[1]  # noqa: E731
                               for line in path.read_text().splitlines()]
        assert column(out / "trace.csv") == column(tmp_path / "sim.csv")


@pytest.mark.parametrize(("node", "options"), [("plant", []), ("mpc", ["--no-respawn"])])
def test_the_plants_death_and_any_death_without_respawn_end_the_run_with_its_summary(
        ros_context, executor, tmp_path, node, options):
    tag = f"/pf_end_{node}_{os.getpid()}"
    out = tmp_path / "run"
    run = RunProcess(ros_context, executor, degwec_process(
        *_isolated_run_args(tag, 20.0, horizon=5.0), "--out", str(out), "--pause-at-step", "8",
        *options), tag)
    try:
        assert run.plant.wait_paused(alive=run.alive), run.failed()
        os.kill(_pid_of(tag, MODULES[node]), signal.SIGKILL)
        if node != "plant":
            run.plant.set(hold=False)
        stdout, stderr = run.finish()
    finally:
        run.close()
    assert run.proc.returncode == 1, stderr
    assert f"error: node '{node}' exited with code -9 before the scenario ended" in stderr
    assert "starting it again" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["complete"] and summary["error"]
    assert 8 <= summary["mpc_steps"] < 40
    assert summary["restarts"] == {"wave": 0, "mpc": 0, "weight_ctrl": 0}
    assert (out / "bag" / "metadata.yaml").is_file()
    assert _processes_with(tag) == []


def test_recorder_killed_during_a_run_the_loop_goes_on_and_repair_recovers_the_bag(
        ros_context, executor, tmp_path):
    tag = f"/pf_rec_{os.getpid()}"
    out = tmp_path / "run"
    steps = 80
    recorder = {}
    run = RunProcess(ros_context, executor, degwec_process(
        *_isolated_run_args(tag, steps * STEP_S), "--out", str(out), "--pause-at-step", "40"),
        tag)
    run.probe.create_subscription(DiagnosticArray, itf.topic(tag, "recorder/status"),
                                  lambda m: recorder.update(status_values(m)), itf.LATCHED)
    try:
        # Paused halfway: the recorder writes its chunks meanwhile (at least every second).
        assert run.plant.wait_paused(alive=run.alive), run.failed()
        assert run.spin(lambda: int(recorder.get("persisted_message_count", 0)) >= 150
                        or not run.alive(), 120.0) and run.alive(), run.failed()
        os.kill(_pid_of(tag, MODULES["recorder"]), signal.SIGKILL)
        run.plant.set(hold=False)
        stdout, stderr = run.finish()
    finally:
        run.close()
    assert run.proc.returncode == 1, stderr
    assert "recording failed: recorder exited with code -9" in stderr
    assert f"degwec bag repair {out / 'bag'}` recovers it" in stderr  # what to do about it
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["mpc_steps"] == steps and not summary["error"]
    assert summary["nodes"]["plant"]["safe_input_steps"] == 0
    assert summary["recorder_error"] and summary["restarts"] == {
        "wave": 0, "mpc": 0, "weight_ctrl": 0}
    assert _processes_with(tag) == []

    repaired = subprocess.run(degwec_process("bag", "repair", str(out / "bag")),
                              capture_output=True, text=True, timeout=120)
    assert repaired.returncode == 0, repaired.stderr + repaired.stdout
    with BagReader(out / "bag") as reader:
        state_topic = itf.topic(tag, itf.TOPIC_STATE)
        stamps = [step_index(deserialize_message(m.data, JointState).header.stamp, 0.0, STEP_S)
                  for m in reader.messages([state_topic])]
        total = sum(1 for _ in reader.messages())
    # Everything up to the last chunk: a prefix of the run with no hole.
    assert total >= 150
    assert stamps == list(range(len(stamps))) and 0 < len(stamps) <= 41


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
            degwec_process(*_run_args(tag, 30.0), "--bag", str(tiny / "bag"), "--summary",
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
    from degwec_system import processes as runner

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
