"""``degwec run``: the whole ROS 2 system as separate processes, like a launch file would.

The runner starts ``wave``, ``plant``, ``mpc``, ``weight_ctrl`` (and with a bag the recorder)
as child processes with parameters derived from one :class:`~degwec_plant.scenario.Scenario`,
spins a :class:`~degwec_bringup.monitor.RunMonitor` in its own process, waits for the plant to
report that the scenario has ended, stops everything cleanly and returns the summary (the same
keys as ``degwec simulate`` plus per-node figures).

Process hygiene: every child runs in its own process group and is asked to die with the
runner (``PR_SET_PDEATHSIG`` on Linux); on any exit path (end of scenario, Ctrl-C, SIGTERM,
an exception, a child that dies) the runner sends SIGINT, then SIGTERM, then SIGKILL to each
group, so no child outlives it.  A recorder that dies (killed, disk full) does not stop the
control loop: the run goes on and the summary's ``recorder_error`` says what happened.
DDS discovery stays on this host unless ``network`` is set, and the run uses its own
``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

from degwec_plant.scenario import Scenario

from .node_params import (
    NODE_MODULES,
    PEER_TOPICS,
    STATUS_EVERY,
    RunOptions,
    node_parameters,
    peer_topic,
    solve_time_limit,
)

__all__ = ["RunOptions", "SystemRun", "run_system", "node_commands", "RunError"]

STOP_ORDER = ("plant", "wave", "mpc", "weight_ctrl", "recorder")


class RunError(RuntimeError):
    """The system could not be run (a node failed to start or died)."""


def _domain_id(options: RunOptions) -> int:
    if options.domain_id is not None:
        if not 0 <= options.domain_id <= 232:
            raise ValueError(f"domain id = {options.domain_id!r}: expected 0..232")
        return options.domain_id
    return 1 + os.getpid() % 100


def _ros_args(params: dict[str, object]) -> list[str]:
    args = ["--ros-args"]
    for name, value in params.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, float):
            text = repr(value)
        elif isinstance(value, (list, tuple)):
            text = "[" + ",".join(_quoted(v) if isinstance(v, str) else repr(float(v))
                                  for v in value) + "]"
        elif isinstance(value, str):
            text = _quoted(value)
        else:
            text = str(value)
        args += ["-p", f"{name}:={text}"]
    return args


def _quoted(text: str) -> str:
    """A string as a YAML value that stays a string ('' and '4' too)."""
    return "'" + text.replace("'", "''") + "'"


def node_commands(scenario: Scenario, options: RunOptions) -> dict[str, list[str]]:
    """Command line of every node process of a run (parameters: :func:`node_parameters`)."""
    return {name: [sys.executable, "-m", NODE_MODULES[name]] + _ros_args(params)
            for name, params in node_parameters(scenario, options).items()}


#: Fast DDS participant profile the runner gives every process of a run (unless a profile
#: file is set already): ten initial announcements 50 ms apart and a participant
#: announcement every 0.5 s instead of every 3 s.  Nodes that start at the same time then
#: find each other in well under a second; with the defaults, discovery took 2-3 s of the
#: ~5 s start-up of a run on a 2-core machine.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="degwec_quick_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def _discovery_profile(env: dict[str, str], log_dir: Path) -> str:
    """Write :data:`FASTDDS_PROFILE` to the log directory and point ``env`` at it.

    Nothing is changed when a profile file is set already or another middleware than Fast
    DDS (the Jazzy default) is selected.  Returns the path used ("" if none).
    """
    if any(env.get(name) for name in _PROFILE_VARIABLES):
        return ""
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return ""
    path = log_dir / "fastdds_discovery.xml"
    path.write_text(FASTDDS_PROFILE)
    for name in _PROFILE_VARIABLES:
        env[name] = str(path)
    return str(path)


#: Scheduling niceness of the children.  The loop's critical path is plant -> mpc -> plant
#: (forecast and weights arrive ahead of time); on a machine with few cores the other nodes
#: yield the CPU to it.  The recorder keeps the default so that it never falls behind.
NICENESS = {"wave": 5, "weight_ctrl": 5}
def _child_setup(niceness: int = 0):
    """Pre-exec hook of a child: own process group, SIGTERM when the runner dies, nice."""
    def setup() -> None:
        _die_with_parent()
        if niceness:
            try:
                os.nice(niceness)
            except OSError:  # pragma: no cover - not permitted: run at the default priority
                pass
    return setup


def _die_with_parent() -> None:
    """Own process group, SIGTERM when the runner dies."""
    os.setpgid(0, 0)
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:  # pragma: no cover - not Linux
        pass


class SystemRun:
    """The child processes of one run; a context manager that always cleans up."""

    def __init__(self, commands: dict[str, list[str]], env: dict[str, str], log_dir: Path):
        self.commands = commands
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: list = []

    def __enter__(self) -> SystemRun:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        return self

    def start(self, names) -> None:
        """Start the named children (each once)."""
        try:
            for name in names:
                if name in self.procs:
                    continue
                log = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115
                self._logs.append(log)
                self.procs[name] = subprocess.Popen(
                    self.commands[name], env=self.env, stdout=log, stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    preexec_fn=_child_setup(NICENESS.get(name, 0)))
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc) -> None:
        self.stop()

    def dead(self) -> dict[str, int]:
        """Children that have exited, with their exit codes."""
        return {name: p.returncode for name, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, name: str, lines: int = 15) -> str:
        path = self.log_dir / f"{name}.log"
        try:
            return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def stop(self, grace_s: float = 10.0) -> dict[str, int | None]:
        """SIGINT every child (recorder last), then SIGTERM, then SIGKILL; wait for all."""
        order = [n for n in STOP_ORDER if n in self.procs] + \
            [n for n in self.procs if n not in STOP_ORDER]
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 3.0),
                            (signal.SIGKILL, 3.0)):
            alive = [n for n in order if self.procs[n].poll() is None]
            if not alive:
                break
            # The recorder gets its SIGINT after the others have stopped, so it sees all.
            signalled = [n for n in alive
                         if not (n == "recorder" and sig == signal.SIGINT and len(alive) > 1)]
            for name in signalled:
                _signal_group(self.procs[name], sig)
            deadline = time.monotonic() + wait_s
            for name in signalled:
                proc = self.procs[name]
                try:
                    proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
            if sig == signal.SIGINT and "recorder" in alive:
                rec = self.procs["recorder"]
                if rec.poll() is None:
                    _signal_group(rec, signal.SIGINT)
                    try:
                        rec.wait(timeout=grace_s)
                    except subprocess.TimeoutExpired:
                        pass
        for log in self._logs:
            log.close()
        self._logs = []
        return {name: p.returncode for name, p in self.procs.items()}


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def run_system(scenario: Scenario, options: RunOptions,
               progress: Callable[[int, int], None] | None = None) -> dict:
    """Run ``scenario`` through the node processes and return the summary dictionary."""
    from degwec_plant.params import default_params
    from degwec_plant.scenario import make_wave_source
    from degwec_plant.waves import check_forecast_window

    # Refuse bad options and a scenario the sea cannot serve before any process starts.
    solve_time_limit(options)
    source = make_wave_source(scenario.wave, default_params())
    check_forecast_window(source, scenario.t0, scenario.step_s,
                          scenario.n_steps - 1 + int(round(scenario.horizon_s
                                                           / scenario.step_s)))
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_domain_id(options))
    if not options.network:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("PYTHONUNBUFFERED", "1")
    log_dir = Path(options.log_dir or tempfile.mkdtemp(prefix="degwec_run_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    profile = _discovery_profile(env, log_dir)
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    if not options.network:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

    wall_start = time.perf_counter()
    commands = node_commands(scenario, options)
    system = SystemRun(commands, env, log_dir)
    # The runner handles Ctrl-C/SIGTERM itself (stop the children, write the summary).
    # Ctrl-C and SIGTERM only set a flag: an exception raised asynchronously inside rclpy's
    # C++ calls can surface as an unrelated error, so the loops poll the flag instead.
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with system:
            # Every process at once (their start-up overlaps, and this process sets up its
            # monitor meanwhile); the plant (the clock) holds its first step until the
            # monitor sees the other nodes and releases it, and then waits until its own
            # readers match.
            system.start(list(commands))
            return _run_started(scenario, options, system, env, log_dir, profile, stop,
                                wall_start, progress)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run_started(scenario: Scenario, options: RunOptions, system: SystemRun,
                 env: dict[str, str], log_dir: Path, profile: str, stop: threading.Event,
                 wall_start: float, progress: Callable[[int, int], None] | None) -> dict:
    """The part of :func:`run_system` after the children were started."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from degwec_mpc.closed_loop import summarize
    from degwec_plant.executor import LeanExecutor

    from .monitor import RunMonitor

    context = Context()
    # The monitor's participant gets the discovery profile too (only while it is created, so
    # that nothing later in this process refers to the run's log directory).  Fast DDS reads
    # the profile file once per process: in a process that has made participants before,
    # the monitor keeps the defaults (the children still get the profile).
    saved = {name: os.environ.get(name) for name in _PROFILE_VARIABLES}
    if profile and not any(saved.values()):
        os.environ.update({name: profile for name in _PROFILE_VARIABLES})
    # rclpy must not install its own signal handlers that would shut the context down under
    # the runner.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    interrupted = False
    error = ""
    recorder_error = ""
    try:
        try:  # the participant comes with the first node
            monitor = RunMonitor(options.topic_prefix, scenario.t0, scenario.step_s,
                                 expect_recorder=bool(options.bag), context=context)
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
        executor = LeanExecutor(context=context)
        executor.add_node(monitor)
        try:
            error = _wait_for_peers(monitor, executor, system, options, stop)
            if not error and not stop.is_set():
                error = _release_plant(monitor, executor, system, options, stop)
            last_progress = last_done = -1
            last_change = time.monotonic()
            while not error and not stop.is_set() and not monitor.plant_finished \
                    and monitor.completed_steps() < scenario.n_steps:
                executor.spin_once(timeout_sec=0.05)
                done = monitor.completed_steps()
                if progress is not None and done != last_progress:
                    progress(done, scenario.n_steps)
                    last_progress = done
                dead = system.dead()
                if "recorder" in dead and not recorder_error:
                    # Losing the recording must not stop the control loop.
                    recorder_error = (
                        f"recorder exited with code {dead['recorder']} at step {done}; "
                        f"the control loop went on; last lines of its log:\n"
                        f"{system.log_tail('recorder')}")
                dead.pop("recorder", None)
                if dead:
                    name, code = next(iter(dead.items()))
                    error = (f"node '{name}' exited with code {code} before the scenario "
                             f"ended; last lines of its log:\n{system.log_tail(name)}")
                    break
                if done != last_done:
                    last_done, last_change = done, time.monotonic()
                limit = options.startup_timeout_s if done == 0 else \
                    max(60.0, 3.0 * options.plan_timeout_s)
                if time.monotonic() - last_change > limit:
                    error = (f"no step completed for {limit:g} s (after step {done}); "
                             f"node logs in {log_dir}")
                    break
            # Collect what is still in flight (final costs and statuses) before the
            # publishers go away: on a busy machine the monitor may lag the plant by
            # many steps, so wait as long as it catches up (2 s without progress ends).
            last, deadline = -1, time.monotonic() + 2.0
            while not error and not stop.is_set() and time.monotonic() < deadline:
                done = monitor.completed_steps()
                if done >= scenario.n_steps and _final_statuses_in(monitor, done):
                    break
                if done > last:
                    last, deadline = done, time.monotonic() + 2.0
                executor.spin_once(timeout_sec=0.05)
        except KeyboardInterrupt:
            stop.set()
        finally:
            interrupted = stop.is_set()
            exit_codes = system.stop()
            if exit_codes.get("recorder") not in (None, 0) and not recorder_error:
                # e.g. the disk filled up with the last chunk, or closing the bag failed
                recorder_error = (
                    f"recorder exited with code {exit_codes['recorder']} when stopped; "
                    f"last lines of its log:\n{system.log_tail('recorder')}")
        monitor.poll()  # what is still queued after the nodes stopped
        rows = monitor.rows()
        node_status = monitor.node_status
        executor.shutdown(timeout_sec=1.0)
        monitor.destroy_node()
    finally:
        context.try_shutdown()

    final = rows[-1] if rows else None
    plant = node_status.get("plant", {})
    mpc = node_status.get("mpc", {})
    j1ws = float(plant.get("J1_MJ", "nan"))
    summary = summarize(
        scenario,
        J1=final.J1_MJ if final else float("nan"),
        J1_with_storage=_final_with_storage(monitor, j1ws),
        J2=final.J2 if final else float("nan"),
        steps=len(rows),
        solve_ms=[r.solve_ms for r in rows],
        failures=int(mpc.get("failures", 0) or 0),
        fallbacks=int(mpc.get("fallbacks", 0) or 0),
        index_history=[r.weight_index for r in rows],
        wall_time_s=time.perf_counter() - wall_start,
        extra={
            "mode": "realtime" if options.realtime_factor > 0 else "lockstep",
            "realtime_factor": options.realtime_factor,
            "interrupted": interrupted,
            "error": error,
            "recorder_error": recorder_error,
            "complete": len(rows) == scenario.n_steps and not error and not interrupted,
            "bag": options.bag,
            "domain_id": int(env["ROS_DOMAIN_ID"]),
            "log_dir": str(log_dir),
            "exit_codes": exit_codes,
            "nodes": _node_figures(node_status),
            "wave": scenario.wave.label,
        })
    summary["rows"] = rows
    return summary


def _died_during_startup(system: SystemRun) -> str:
    """The error text for the first child that has exited, or ""."""
    dead = system.dead()
    if not dead:
        return ""
    name, code = next(iter(dead.items()))
    return (f"node '{name}' exited with code {code} during start-up; last lines of its "
            f"log:\n{system.log_tail(name)}")


def _wait_for_peers(monitor, executor, system: SystemRun, options: RunOptions,
                    stop: threading.Event) -> str:
    """Spin until the other nodes' topics are discovered and their start-up statuses have
    reached the monitor (so their publishers have matched it); an error text or ""."""
    deadline = time.monotonic() + options.startup_timeout_s
    topics = [peer_topic(options.topic_prefix, name) for name in PEER_TOPICS]
    while time.monotonic() < deadline and not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
        died = _died_during_startup(system)
        if died:
            return died
        if all(monitor.count_publishers(t) > 0 for t in topics) and monitor.recorder_ready() \
                and monitor.heard_every_node():
            return ""
    return f"the nodes did not come up within {options.startup_timeout_s} s; logs in " \
        f"{system.log_dir}"


def _release_plant(monitor, executor, system: SystemRun, options: RunOptions,
                   stop: threading.Event) -> str:
    """Set the plant's ``hold`` parameter to false (as ``ros2 param set``); "" or an error."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    deadline = time.monotonic() + options.startup_timeout_s
    client = AsyncParameterClient(monitor, "/plant")  # lives as long as the monitor
    future = None
    while time.monotonic() < deadline and not stop.is_set():
        executor.spin_once(timeout_sec=0.02)
        died = _died_during_startup(system)
        if died:
            return died
        if future is None and client.services_are_ready():
            future = client.set_parameters([Parameter("hold", value=False)])
        if future is not None and future.done():
            result = future.result().results[0]
            return "" if result.successful else f"the plant refused to start: {result.reason}"
    if stop.is_set():
        return ""
    return f"the plant's parameter service did not answer within " \
        f"{options.startup_timeout_s} s; logs in {system.log_dir}"


def _final_statuses_in(monitor, n: int) -> bool:
    """Whether the last period's solve status and end state reached the monitor, and the
    plant's final status and the last status the wave node and the supervisor send (so that
    the figures of every node are final)."""
    start, end = monitor.steps.get(n - 1), monitor.steps.get(n)
    if n > 0 and (start is None or start.mpc is None or end is None or end.state is None):
        return False
    if not monitor.plant_finished:  # the plant's final figures
        return False
    return all(monitor.status_step.get(node, -1) >= n - n % every
               for node, every in STATUS_EVERY.items())


def _final_with_storage(monitor, fallback: float) -> float:
    """J1 including the storage change at the last completed step [MJ]."""
    n = monitor.completed_steps()
    entry = monitor.steps.get(n)
    if entry is None or entry.costs is None:
        return fallback
    return float(entry.costs[1])


def _node_figures(node_status: dict[str, dict[str, str]]) -> dict[str, dict]:
    """The counters each node reported last (messages, deadline misses, fallbacks ...)."""
    keep = {
        "plant": ("steps", "messages_published", "plans_received", "plans_used", "plans_late",
                  "plans_malformed", "safe_input_steps", "deadline_misses", "state_resends"),
        "mpc": ("solves", "failures", "fallbacks", "plans_published", "dropped_states",
                "dropped_forecasts", "dropped_weights", "repeated_states", "time_limit_hits"),
        "weight_ctrl": ("index", "evaluations", "changes", "dropped_messages"),
        "wave": ("forecasts_published", "excitations_published", "states_received",
                 "states_dropped", "out_of_record"),
    }
    out: dict[str, dict] = {}
    for node, keys in keep.items():
        values = node_status.get(node, {})
        out[node] = {k: _number(values[k]) for k in keys if k in values}
    return out


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text
