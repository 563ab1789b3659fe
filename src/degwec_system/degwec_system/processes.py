"""``degwec run``: the whole ROS 2 system as separate processes, like a launch file would.

The runner starts ``wave``, ``plant``, ``mpc``, ``weight_ctrl`` (with an estimator
``estimator``, and with a bag the recorder) as child processes with parameters derived from
one :class:`~degwec_system.scenario.Scenario`, spins a
:class:`~degwec_system.monitor.RunMonitor` in its own process, waits for the plant to report
that the scenario has ended, stops everything cleanly and returns the summary
(:mod:`.summary`: the same keys as ``degwec simulate`` plus per-node figures).  The node
parameters and command lines come from :mod:`.node_params`.

Supervision, like a launch file with respawn: a wave node, MPC, estimator or supervisor
process that dies after the start is started again after ``respawn_delay_s`` (at most
``max_restarts`` times per node; its log goes on in the same file); the plant is the clock,
and its death ends the run with an error and the summary of what was gathered.  A restarted
supervisor resumes from its state file in the run's log directory.  The summary counts the
restarts per node and the steps without a plan in time (``outage_steps``); a node's counters
are summed over its processes.  ``respawn=False`` keeps the fail-fast behaviour: any death
ends the run.  A node that dies during the start-up always ends the run (a restart would not
mend a bad configuration).  The plant's ``hold``/``pause_at_step`` pause the loop at a known
step; the stall watchdog does not count a paused plant.

Process hygiene: every child runs in its own process group and is asked to die with the
runner (``PR_SET_PDEATHSIG`` on Linux); on any exit path (end of scenario, Ctrl-C, SIGTERM,
an exception, a node that dies for good) the runner sends SIGINT, then SIGTERM, then SIGKILL
to each group, so no child outlives it.  A recorder that dies (killed, disk full) does not
stop the control loop: the run goes on and the summary's ``recorder_error`` says what
happened.  DDS discovery stays on this host unless ``network`` is set.  The domain is
``domain_id``, else the exported ``ROS_DOMAIN_ID``, else the ROS default (0), as for every
ROS tool; several runs can share a domain when each has a ``namespace`` of its own.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

from degwec_foxglove.layouts import layout_path
from degwec_system.node_params import (
    RESPAWNED,
    STATUS_EVERY,
    SUPERVISOR_STATE_FILE,
    RunOptions,
    check_run,
    node_commands,
    peer_topic,
    peer_topics,
)
from degwec_system.ros_env import (
    PROFILE_VARIABLES,
    discovery_profile,
    discovery_range,
    domain_id,
    inspect_command,
)
from degwec_system.scenario import Scenario
from degwec_system.shm import clean_dead_segments
from degwec_system.summary import RunOutcome, run_summary

__all__ = ["SystemRun", "run_system", "RunError"]

STOP_ORDER = ("plant", "wave", "estimator", "mpc", "weight_ctrl", "recorder")

#: How the Foxglove bridge names its address in its log, and how long the runner looks for it.
FOXGLOVE_ADDRESS = re.compile(r"Foxglove: (ws://\S+:\d+)")
FOXGLOVE_WAIT_S = 20.0

#: Wall time after which the release of the plant is requested again [s].
RELEASE_RETRY_S = 1.0

class RunError(RuntimeError):
    """The system could not be run (a node failed to start or died)."""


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
        self.previous_exit_codes: dict[str, list[int]] = {}  # of restarted children
        self._logs: list = []

    def __enter__(self) -> SystemRun:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        return self

    def start(self, names) -> None:
        """Start the named children (each once)."""
        try:
            for name in names:
                if name not in self.procs:
                    self._spawn(name, "wb", b"")
        except BaseException:
            self.stop()
            raise

    def restart(self, name: str, note: str) -> None:
        """Start an exited child again; its log goes on in the same file after ``note``."""
        old = self.procs.pop(name)
        if old.poll() is None:
            raise RunError(f"node '{name}' is still running: expected an exited process")
        self.previous_exit_codes.setdefault(name, []).append(old.returncode)
        try:
            self._spawn(name, "ab", f"\n----- {note} -----\n".encode())
        except BaseException:
            self.stop()
            raise

    def _spawn(self, name: str, mode: str, header: bytes) -> None:
        log = open(self.log_dir / f"{name}.log", mode)  # noqa: SIM115
        self._logs.append(log)
        if header:
            log.write(header)
            log.flush()
        self.procs[name] = subprocess.Popen(
            self.commands[name], env=self.env, stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, preexec_fn=_child_setup(NICENESS.get(name, 0)))

    def __exit__(self, *exc) -> None:
        self.stop()

    def dead(self) -> dict[str, int]:
        """Children that have exited, with their exit codes."""
        return {name: p.returncode for name, p in self.procs.items() if p.poll() is not None}

    def log_text(self, name: str) -> str:
        """What a child has written to its log so far ("" before it has written)."""
        try:
            return (self.log_dir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""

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
               progress: Callable[[int, int], None] | None = None,
               notify: Callable[[str, str], None] | None = None) -> dict:
    """Run ``scenario`` through the node processes and return the summary dictionary.

    ``progress(done, total)`` is called when steps complete; ``notify(kind, text)`` with one
    line for each thing a user should hear of: ``"start"`` (the domain, the discovery range
    and the command that inspects the running system), ``"restart"`` (a node died and is
    started again), ``"pause"`` (the plant paused or resumed).
    """
    check_run(scenario, options)
    domain = domain_id(options)
    range_ = discovery_range(options)
    env = dict(os.environ)
    if domain is None:
        env.pop("ROS_DOMAIN_ID", None)
    else:
        env["ROS_DOMAIN_ID"] = str(domain)
    if range_:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = range_
    env.setdefault("PYTHONUNBUFFERED", "1")
    log_dir = Path(options.log_dir or tempfile.mkdtemp(prefix="degwec_run_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    profile = discovery_profile(env, log_dir)
    if options.respawn:
        state_file = log_dir / SUPERVISOR_STATE_FILE
        for path in (state_file, state_file.with_name(state_file.name + ".tmp")):
            path.unlink(missing_ok=True)  # a run never starts from an earlier run's state
        options = dataclasses.replace(options, supervisor_state_file=str(state_file))
    if notify is not None:
        source = "" if options.domain_id is not None else \
            " (ROS_DOMAIN_ID)" if domain is not None else " (the ROS default)"
        where = f", namespace {options.namespace}" if options.namespace else ""
        notify("start", f"ROS domain {domain if domain is not None else 0}{source}, "
               f"discovery {range_ or 'SUBNET (the ROS default)'}{where}; inspect the "
               f"running system with: {inspect_command(domain, range_)}"
               + ("" if shutil.which("ros2") else
                  " (no ros2 command here: ./tools/bootstrap.sh --ros2cli adds it; "
                  "--foxglove serves the system to Foxglove)"))

    wall_start = time.perf_counter()
    commands = node_commands(scenario, options)
    system = SystemRun(commands, env, log_dir)
    # The runner handles Ctrl-C/SIGTERM itself (stop the children, write the summary).
    # Ctrl-C and SIGTERM only set a flag: an exception raised asynchronously inside rclpy's
    # C++ calls can surface as an unrelated error, so the loops poll the flag instead.
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    # A paused plant is resumed from here too, without the ros2 command: SIGUSR1, or Enter on
    # the terminal the run was started from.
    resume = threading.Event()
    previous[signal.SIGUSR1] = signal.signal(signal.SIGUSR1, lambda *_: resume.set())
    try:
        with system:
            # Every process at once (their start-up overlaps, and this process sets up its
            # monitor meanwhile); the plant (the clock) holds its first step until the
            # monitor sees the other nodes and releases it, and then waits until its own
            # readers match.
            system.start(list(commands))
            run = _Run(scenario, options, system, stop, progress, notify,
                       domain=domain, range_=range_, profile=profile, resume=resume)
            return run.execute(wall_start)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class _Run:
    """The part of :func:`run_system` after the children were started: the monitor, the
    supervision of the children, then their outcome for the summary."""

    def __init__(self, scenario: Scenario, options: RunOptions, system: SystemRun,
                 stop: threading.Event, progress, notify, *, domain: int | None,
                 range_: str, profile: str, resume: threading.Event | None = None) -> None:
        self.scenario, self.options, self.system, self.stop = scenario, options, system, stop
        self.resume = resume or threading.Event()
        self._resume_client = None
        self.progress, self.notify = progress, notify or (lambda kind, text: None)
        self.domain, self.range, self.profile = domain, range_, profile
        self.restarts = {name: 0 for name in RESPAWNED if name in system.procs}
        self.events: list[dict] = []
        self.due: dict[str, float] = {}  # node -> monotonic time of its restart
        self.error = ""
        self.recorder_error = ""
        self.recorder_note = ""
        self.foxglove_error = ""
        self.foxglove_url = ""

    def execute(self, wall_start: float) -> dict:
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        from degwec_ros.executor import make_executor
        from degwec_system.monitor import RunMonitor

        scenario, options, system = self.scenario, self.options, self.system
        context = Context()
        # The monitor's participant gets the run's discovery range and profile too (only
        # while it is created: nothing later in this process refers to the run's log
        # directory, and the caller's environment is left as it was).  Fast DDS reads the
        # profile file once per process: in a process that has made participants before, the
        # monitor keeps the defaults (the children still get the profile).
        names = (*PROFILE_VARIABLES, "ROS_AUTOMATIC_DISCOVERY_RANGE")
        saved = {name: os.environ.get(name) for name in names}
        if self.profile and not any(saved[name] for name in PROFILE_VARIABLES):
            os.environ.update({name: self.profile for name in PROFILE_VARIABLES})
        if self.range:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = self.range
        interrupted = False
        try:
            try:
                # rclpy must not install its own signal handlers that would shut the context
                # down under the runner.  The participant comes with the first node.
                rclpy.init(context=context, domain_id=self.domain,
                           signal_handler_options=SignalHandlerOptions.NO)
                monitor = RunMonitor(options.topic_prefix, scenario.t0, scenario.step_s,
                                     expect_recorder=bool(options.bag), context=context,
                                     namespace=options.namespace,
                                     estimation=scenario.estimator != "none")
            finally:
                for name, value in saved.items():
                    if value is None:
                        os.environ.pop(name, None)
                    else:
                        os.environ[name] = value
            executor = make_executor(context)
            executor.add_node(monitor)
            try:
                self.error = _wait_for_peers(monitor, executor, system, options, self.stop,
                                             peer_topics(scenario))
                if not self.error and options.foxglove_port is not None:
                    self._say_foxglove(executor)
                if not self.error and not self.stop.is_set():
                    self.error = _release_plant(monitor, executor, system, options,
                                                self.stop)
                if not self.error:
                    self._supervise(monitor, executor)
                    self._collect_last(monitor, executor)
                    self._say_pause_changes(monitor)  # a resume seen with the run's end
            except KeyboardInterrupt:
                self.stop.set()
            finally:
                interrupted = self.stop.is_set()
                exit_codes = system.stop()
                if any(code is not None and code < 0 for code in exit_codes.values()) \
                        or self.events:
                    # a killed participant cannot remove its shared memory: what it left
                    # (and nobody holds) goes
                    clean_dead_segments()
                code = exit_codes.get("recorder")
                if code not in (None, 0) and not self.recorder_error:
                    if code < 0 and options.bag \
                            and (Path(options.bag) / "metadata.yaml").is_file():
                        # It closed the bag first (the middleware's teardown has been seen
                        # to crash after a peer had been killed): the recording is whole.
                        self.recorder_note = (
                            f"the recorder ended with code {code} after it had closed the "
                            f"bag; the recording is complete")
                    else:
                        # e.g. the disk filled up with the last chunk, or closing the bag
                        # failed
                        self.recorder_error = (
                            f"recorder exited with code {code} when stopped"
                            f"{_repair_hint(options.bag)}; last lines of its log:\n"
                            f"{system.log_tail('recorder')}")
            monitor.poll()  # what is still queued after the nodes stopped
            executor.shutdown(timeout_sec=1.0)
            monitor.destroy_node()
        finally:
            context.try_shutdown()
        return run_summary(scenario, options, monitor, RunOutcome(
            wall_time_s=time.perf_counter() - wall_start, interrupted=interrupted,
            error=self.error, recorder_error=self.recorder_error,
            recorder_note=self.recorder_note, domain_id=self.domain,
            log_dir=str(system.log_dir), exit_codes=exit_codes, restarts=self.restarts,
            restart_events=self.events, foxglove_url=self.foxglove_url,
            foxglove_error=self.foxglove_error))

    # -- the loop ------------------------------------------------------------------------
    def _supervise(self, monitor, executor) -> None:
        """Spin the monitor until the scenario ends; restart nodes that die."""
        scenario, options, system = self.scenario, self.options, self.system
        last_progress = last_done = -1
        last_change = time.monotonic()
        while not self.stop.is_set() and not monitor.plant_finished \
                and monitor.completed_steps() < scenario.n_steps:
            executor.spin_once(timeout_sec=0.05)
            done = monitor.completed_steps()
            if self.progress is not None and done != last_progress:
                self.progress(done, scenario.n_steps)
                last_progress = done
            self.error = self._handle_exits(monitor, done)
            if self.error:
                return
            if self.resume.is_set():
                self.resume.clear()
                if monitor.plant_paused:
                    self._resume_plant(monitor)
            self._say_pause_changes(monitor)
            now = time.monotonic()
            if done != last_done or monitor.plant_paused:  # a paused plant is not stuck
                last_done, last_change = done, now
            limit = options.startup_timeout_s if done == 0 else \
                max(60.0, 3.0 * options.plan_timeout_s)
            if now - last_change > limit:
                self.error = (f"no step completed for {limit:g} s (after step {done}); "
                              f"node logs in {system.log_dir}")
                return

    def _say_foxglove(self, executor) -> None:
        """The address the Foxglove bridge serves on, from its log (it names it on its first
        lines once its port is bound)."""
        deadline = time.monotonic() + FOXGLOVE_WAIT_S
        while time.monotonic() < deadline and not self.stop.is_set():
            match = FOXGLOVE_ADDRESS.search(self.system.log_text("foxglove"))
            if match:
                self.foxglove_url = match.group(1)
                try:
                    layout = f"; layout {layout_path()}"
                except FileNotFoundError:
                    layout = ""
                self.notify("start", f"Foxglove: {self.foxglove_url} (in Foxglove: Open "
                            f"connection, Foxglove WebSocket{layout})")
                return
            if "foxglove" in self.system.dead():
                break
            executor.spin_once(timeout_sec=0.05)
        self.foxglove_error = ("the Foxglove bridge did not start (no address in its log); "
                               "the control loop goes on; last lines of its log:\n"
                               f"{self.system.log_tail('foxglove')}")
        self.notify("start", self.foxglove_error)

    def _handle_exits(self, monitor, done: int) -> str:
        """Note dead children, restart those that are due; an error text or ""."""
        options, system = self.options, self.system
        dead = system.dead()
        if "foxglove" in dead and not self.foxglove_error:
            # The live view is not the run: losing it is reported, the loop goes on.
            self.foxglove_error = (f"the Foxglove bridge exited with code {dead['foxglove']} "
                                   f"at step {done}; the control loop went on; last lines of "
                                   f"its log:\n{system.log_tail('foxglove')}")
        dead.pop("foxglove", None)
        if "recorder" in dead and not self.recorder_error:
            # Losing the recording must not stop the control loop.
            self.recorder_error = (
                f"recorder exited with code {dead['recorder']} at step {done}"
                f"{_repair_hint(self.options.bag)}; the control loop went on; last lines of "
                f"its log:\n"
                f"{system.log_tail('recorder')}")
        dead.pop("recorder", None)
        for name, code in dead.items():
            if name in self.due:
                continue
            monitor.poll()  # the step it died at: what reached the monitor until now
            done = monitor.completed_steps()
            text = f"node '{name}' exited with code {code} before the scenario ended"
            if name not in self.restarts or not options.respawn:
                return f"{text}; last lines of its log:\n{system.log_tail(name)}"
            if self.restarts[name] >= options.max_restarts:
                return (f"{text}, after {self.restarts[name]} restart(s) (the limit, "
                        f"--max-restarts {options.max_restarts}); last lines of its log:\n"
                        f"{system.log_tail(name)}")
            self.due[name] = time.monotonic() + options.respawn_delay_s
            self.events.append({"node": name, "exit_code": code, "step": done,
                                "restarted_at_step": None})
            self.notify("restart", f"{text} (at step {done}); starting it again in "
                        f"{options.respawn_delay_s:g} s (restart {self.restarts[name] + 1} "
                        f"of at most {options.max_restarts})")
        for name, when in list(self.due.items()):
            if time.monotonic() < when:
                continue
            del self.due[name]
            monitor.poll()  # everything the old process said is its own
            monitor.new_process(name)
            self.restarts[name] += 1
            event = [e for e in self.events if e["node"] == name][-1]
            event["restarted_at_step"] = monitor.completed_steps()
            system.restart(name, f"restart {self.restarts[name]} (the previous process "
                                 f"exited with code {event['exit_code']} at step "
                                 f"{event['step']})")
        return ""

    def _say_pause_changes(self, monitor) -> None:
        """Say each pause and resume of the plant that the monitor has seen since the last
        call, at the plant's instant of that change (a resume and the rest of the run can
        reach the monitor between two looks)."""
        changes, monitor.pause_changes = monitor.pause_changes, []
        for i, (paused, step) in enumerate(changes):
            self._say_paused(paused, step, still=i == len(changes) - 1)

    def _say_paused(self, paused: bool, step: int, still: bool = True) -> None:
        """Say a pause (with how to resume it; ``still``: it still holds, so Enter on an
        interactive terminal resumes it) or a resume."""
        plant = f"{self.options.namespace}/plant"
        if paused:
            here = ("press Enter here, or " if _interactive() else "") + \
                f"kill -USR1 {os.getpid()}"
            if shutil.which("ros2"):
                how = inspect_command(self.domain, self.range,
                                      f"ros2 param set {plant} hold false") + f"; or {here}"
            else:
                how = f"{here} (no ros2 command here: ./tools/bootstrap.sh --ros2cli adds it)"
            if _interactive() and still:
                _read_enter(self.resume)
            self.notify("pause", f"the plant paused at step {step}; resume with: {how}")
        else:
            self.notify("pause", f"the plant resumed at step {step}")

    def _resume_plant(self, monitor) -> None:
        """Set the paused plant's ``hold`` to false, as ``ros2 param set`` would."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        if self._resume_client is None:
            self._resume_client = AsyncParameterClient(monitor, f"{self.options.namespace}/plant")
        self._resume_client.set_parameters([Parameter("hold", value=False)])

    def _collect_last(self, monitor, executor) -> None:
        """Collect what is still in flight (final costs and statuses) before the publishers
        go away: on a busy machine the monitor may lag the plant by many steps, so wait as
        long as it catches up (FINAL_WAIT_S without progress ends; in a run without a fault
        everything is in at once, but the last status of a restarted node can only come once
        the monitor has discovered its new process, which takes seconds on a loaded machine)."""
        last, deadline = -1, time.monotonic() + FINAL_WAIT_S
        while not self.stop.is_set() and time.monotonic() < deadline:
            done = monitor.completed_steps()
            if done >= self.scenario.n_steps and _final_statuses_in(monitor, done):
                break
            if done > last:
                last, deadline = done, time.monotonic() + FINAL_WAIT_S
            executor.spin_once(timeout_sec=0.05)


def _died_during_startup(system: SystemRun) -> str:
    """The error text for the first child that has exited, or ""."""
    dead = system.dead()
    if not dead:
        return ""
    name, code = next(iter(dead.items()))
    return (f"node '{name}' exited with code {code} during start-up; last lines of its "
            f"log:\n{system.log_tail(name)}")


def _wait_for_peers(monitor, executor, system: SystemRun, options: RunOptions,
                    stop: threading.Event, names) -> str:
    """Spin until the other nodes' topics are discovered and their start-up statuses have
    reached the monitor (so their publishers have matched it); an error text or ""."""
    deadline = time.monotonic() + options.startup_timeout_s
    topics = [peer_topic(options.topic_prefix, name) for name in names]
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
    # lives as long as the monitor
    client = AsyncParameterClient(monitor, f"{options.namespace}/plant")
    futures: list = []
    sent_at = 0.0
    while time.monotonic() < deadline and not stop.is_set():
        executor.spin_once(timeout_sec=0.02)
        died = _died_during_startup(system)
        if died:
            return died
        # A request reaches only the servers matched when it is sent: the graph may still
        # hold the service of a plant of an earlier run in this domain (killed, its lease
        # not over yet), so the (idempotent) request goes again until this plant answers.
        if time.monotonic() - sent_at > RELEASE_RETRY_S and client.services_are_ready():
            futures.append(client.set_parameters([Parameter("hold", value=False)]))
            sent_at = time.monotonic()
        done = [f for f in futures if f.done()]
        if done:
            result = done[0].result().results[0]
            return "" if result.successful else f"the plant refused to start: {result.reason}"
    if stop.is_set():
        return ""
    return f"the plant's parameter service did not answer within " \
        f"{options.startup_timeout_s} s; logs in {system.log_dir}"


def _interactive() -> bool:
    """Standard input is a terminal (Enter can resume a paused plant)."""
    try:
        return sys.stdin is not None and sys.stdin.isatty()
    except (AttributeError, ValueError):
        return False


def _read_enter(resume: threading.Event) -> None:
    """Set ``resume`` when a line is entered on the terminal (a daemon thread, once)."""
    def wait() -> None:
        try:
            sys.stdin.readline()
        except (OSError, ValueError):
            return
        resume.set()

    threading.Thread(target=wait, name="degwec-resume", daemon=True).start()


def _repair_hint(bag: str) -> str:
    """What to do with a bag its recorder did not close ("" when it did)."""
    if not bag or (Path(bag) / "metadata.yaml").is_file():
        return ""
    return f" without closing the bag: `degwec bag repair {bag}` recovers it up to its last chunk"


#: Wall time the runner waits without progress for the last figures of a finished run [s].
FINAL_WAIT_S = 10.0


def _final_statuses_in(monitor, n: int) -> bool:
    """Whether the last period's solve status and end state reached the monitor, and the
    plant's final status and the status of the final instant from the wave node, the
    supervisor and the estimator (so that the figures of every node are final)."""
    start, end = monitor.steps.get(n - 1), monitor.steps.get(n)
    if n > 0 and (start is None or start.mpc is None or end is None or end.state is None):
        return False
    if not monitor.plant_finished:  # the plant's final figures
        return False
    return all(monitor.status_step.get(node, -1) >= n for node in STATUS_EVERY
               if node != "estimator" or monitor.estimation)

