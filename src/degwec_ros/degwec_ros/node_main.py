"""The entry-point body shared by every node executable (ROS glue).

:func:`run_node` checks the command line (``--help`` from the node's :class:`ParamSpec` table,
any argument that is no ROS argument refused), initialises rclpy, spins the node on the
executor of :func:`degwec_ros.executor.make_executor` and shuts down with the Jazzy idiom
(:func:`spin_node`, also for a node run inside another program).  A node that does more
(the recorder: a bag to close before anything is torn down; the player: it ends when the bag
is played) says so with a :class:`Lifecycle`.

Stopping: SIGINT or SIGTERM only ask for the stop (:class:`StopRequest`), so that the context
stays valid until the node has finished: it then waits until every reliable reader has
acknowledged what it published (:func:`wait_for_acknowledgements`, at most
:data:`DELIVERY_WAIT_S`), so a recorder that is stopped after the nodes, as ``degwec run``
does, has all of it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, ContextManager, Iterable, Sequence

from degwec_ros.params import ParamSpec, command_line_help

__all__ = ["run_node", "spin_node", "Lifecycle", "StopRequest", "check_command_line",
           "non_ros_arguments", "wait_for_acknowledgements", "DELIVERY_WAIT_S", "STOP_POLL_S"]

#: Longest wait of a stopping node for its reliable readers to acknowledge what it published
#: [s]: about one heartbeat period of Fast DDS (3 s), in which a reader asks for what it
#: missed.  A reader whose process was killed stays matched until its lease expires; the
#: wait for it ends here.
DELIVERY_WAIT_S = 4.0

#: Longest time between two checks of a stop request by the spin loop [s].
STOP_POLL_S = 0.1


def non_ros_arguments(args: Sequence[str]) -> list[str]:
    """The command-line arguments after the program name that are no ROS arguments.

    ROS arguments are those after ``--ros-args`` up to the next ``--`` (or the end), as rcl
    reads them; there may be several such sections.
    """
    rest: list[str] = []
    in_ros = False
    for arg in list(args)[1:]:
        if in_ros:
            in_ros = arg != "--"
        elif arg == "--ros-args":
            in_ros = True
        else:
            rest.append(arg)
    return rest


def check_command_line(prog: str, summary: str, specs: Iterable[ParamSpec],
                       args: Sequence[str] | None = None) -> None:
    """Answer ``-h``/``--help`` (help on stdout, exit 0) and refuse any other argument that
    is no ROS argument (one line on stderr, exit 2), before anything starts."""
    rest = non_ros_arguments(sys.argv if args is None else args)
    if "-h" in rest or "--help" in rest:
        sys.stdout.write(command_line_help(prog, summary, specs))
        sys.stdout.flush()
        raise SystemExit(0)
    if rest:
        listed = ", ".join(repr(a) for a in rest)
        print(f"{prog}: error: unrecognized argument{'s' if len(rest) > 1 else ''} {listed}: "
              "expected --help, or ROS arguments after --ros-args (e.g. --ros-args -p "
              "name:=value)", file=sys.stderr, flush=True)
        raise SystemExit(2)


@dataclasses.dataclass(frozen=True)
class Lifecycle:
    """What a node process does beyond "spin until a signal" (:func:`spin_node`).

    The defaults are those of the system's nodes: rclpy's signal handlers (Ctrl-C ends the
    spin), spin until the context is shut down, exit status 0, a fatal reason printed as
    ``[label] FATAL: reason`` on stdout.
    """

    spin: Callable[[Any, Any], int] | None = None
    """``spin(executor, node)`` runs the node and returns the exit status (default:
    ``executor.spin()``, status 0)."""
    before_teardown: Callable[[Any], int] | None = None
    """``before_teardown(node)`` runs after the spin (also after an error), while the
    context is still valid and before the executor, the node and the context are torn down;
    returns an exit status (the process exits with the larger of it and the spin's)."""
    signals: Callable[[], ContextManager] | None = None
    """A context manager that handles SIGINT/SIGTERM itself for the whole run (installed
    before rclpy starts); rclpy then installs no signal handlers.  None: a
    :class:`StopRequest` that the default spin checks, or rclpy's handlers with a ``spin``
    of its own."""
    delivery_wait_s: float = DELIVERY_WAIT_S
    """How long the stopping node waits for its readers to acknowledge what it published
    (:func:`wait_for_acknowledgements`; 0: no wait)."""
    errors: tuple[type[BaseException], ...] = ()
    """Exceptions besides ``ValueError`` and rclpy's ``ParameterException`` that end the
    run with status 1 and a one-line reason instead of a traceback."""
    fatal: Callable[[str], None] | None = None
    """How a fatal reason is told (default: ``[label] FATAL: reason`` on stdout)."""


def run_node(node_class, label: str, args=None, *, prog: str = "", summary: str = "",
             params: Iterable[ParamSpec] = (), lifecycle: Lifecycle | None = None) -> None:
    """Entry point body shared by the node executables: the command line, then
    :func:`spin_node`; exits with its status if that is not 0.

    ``--help`` prints the parameters of ``params`` and exits 0, an argument that is no ROS
    argument exits 2 (:func:`check_command_line`; ``prog`` names the executable).  A bad
    ``--ros-args`` (e.g. a malformed ``--params-file``) or an invalid parameter value ends the
    process with status 1 and a one-line ``FATAL`` reason instead of a traceback.
    """
    check_command_line(prog or label, summary, params, args)
    status = spin_node(node_class, label, args, lifecycle=lifecycle)
    if status:
        raise SystemExit(status)


def spin_node(make_node: Callable[[], Any], label: str, args=None, *,
              lifecycle: Lifecycle | None = None) -> int:
    """Run one node in this process: init rclpy with ``args``, ``make_node()``, spin it on
    the executor of :func:`degwec_ros.executor.make_executor`, shut down with the Jazzy idiom
    (executor, node, context); returns the exit status (see :class:`Lifecycle`).

    No command-line check: also for a node run inside another program (e.g. a ``degwec``
    command with its own options).
    """
    life = lifecycle or Lifecycle()
    fatal = life.fatal or (lambda text: print(f"[{label}] FATAL: {text}", flush=True))
    if life.signals is None and life.spin is None:
        stop = StopRequest()
        life = dataclasses.replace(life, spin=stop.spin, signals=stop.installed)
    with life.signals() if life.signals is not None else contextlib.nullcontext():
        return _spin(make_node, args, life, fatal, label)


class StopRequest:
    """SIGINT/SIGTERM handler of a node process: a signal only asks for the stop.

    The handler notes the first signal's number and nothing else.  Python runs it in the
    main thread between two bytecodes, possibly in the middle of a callback, so it takes no
    lock, raises nothing and makes no middleware call; the spin loop (:meth:`spin`, or a
    node's own, such as the recorder's) checks :attr:`signum` at least every
    :data:`STOP_POLL_S`.  Further signals change nothing: once the stop has begun, the
    teardown finishes (Ctrl-C under ``ros2 launch`` reaches a node twice); SIGKILL still
    ends it.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        #: Number of the first signal received (0: none yet).
        self.signum = 0

    def __call__(self, signum: int, _frame: Any = None) -> None:
        if not self.signum:
            self.signum = signum

    @contextlib.contextmanager
    def installed(self):
        """Handle SIGINT and SIGTERM with this object (main thread only; elsewhere the
        process's handlers stay).  Afterwards the previous handlers come back, unless a stop
        was requested: then both signals are ignored, so that a further one on the way out
        (a second Ctrl-C after the node has finished) cannot kill the process that is
        exiting.  (Ignored, not handled: Python's finalization puts the default action back
        for a signal with a Python handler, not for an ignored one.)"""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {sig: signal.signal(sig, self) for sig in self.SIGNALS}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, signal.SIG_IGN if self.signum else handler)

    def spin(self, executor, node, done: Callable[[], bool] | None = None) -> int:
        """Spin ``node`` until a stop request, until its context is shut down (a node that
        ends itself) or until ``done()``; exit status 0."""
        context = node.context
        while not self.signum and context.ok() and not (done is not None and done()):
            executor.spin_once(timeout_sec=STOP_POLL_S)
        return 0


def wait_for_acknowledgements(publishers: Iterable[Any], timeout_s: float) -> list[Any]:
    """Wait until every reliable reader of each of ``publishers`` has acknowledged all it was
    sent, for at most ``timeout_s``; returns the publishers still waiting (none: all
    delivered; a best-effort publisher never waits).  A publisher whose context is gone
    counts as done: nothing more can be delivered."""
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.duration import Duration

    poll = Duration(nanoseconds=10_000_000)

    def acked(publisher) -> bool:
        try:
            return publisher.wait_for_all_acked(poll)
        except (RCLError, RuntimeError):  # the context or the publisher is gone
            return True

    deadline = time.monotonic() + timeout_s
    pending = list(publishers)
    while pending:
        pending = [pub for pub in pending if not acked(pub)]
        if time.monotonic() >= deadline:
            break
    return pending


def _spin(make_node, args, life: Lifecycle, fatal: Callable[[str], None], label: str) -> int:
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # (None: rclpy's default, its handlers for the default context)
    options = SignalHandlerOptions.NO if life.signals is not None else None
    try:
        rclpy.init(args=args, signal_handler_options=options)
    except Exception as exc:  # noqa: BLE001 - say why, no trace
        fatal(f"cannot start: {exc}")
        return 1
    from degwec_ros.executor import make_executor

    node = None
    executor = None
    status = 0
    profiler = _start_profiler()
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        if life.spin is None:
            executor.spin()
        else:
            status = int(life.spin(executor, node) or 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException, *life.errors) as exc:
        fatal(str(exc))
        status = 1
    except RCLError:
        # Ctrl-C can shut the context down while the executor builds its wait set.
        if rclpy.ok():
            raise
    finally:
        interrupts = _ignore_interrupts() if life.signals is None else None
        try:
            if node is not None and life.before_teardown is not None:
                status = max(status, int(life.before_teardown(node) or 0))
            if node is not None and life.delivery_wait_s > 0 and node.context.ok():
                _wait_delivered(node, life.delivery_wait_s)
        finally:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            _stop_profiler(profiler, label)
            if interrupts is not None:
                signal.signal(signal.SIGINT, interrupts)
    return status


def _wait_delivered(node, timeout_s: float) -> None:
    """Wait for the readers of ``node``'s publishers (:func:`wait_for_acknowledgements`);
    say which topics were not acknowledged in time."""
    pending = wait_for_acknowledgements(node.publishers, timeout_s)
    if pending:
        topics = ", ".join(sorted(pub.topic_name for pub in pending))
        node.get_logger().warning(
            f"stopping: not every reader acknowledged what was sent on {topics} within "
            f"{timeout_s:g} s (a reader whose process died stays matched until its lease "
            "expires)")


def _ignore_interrupts():
    """SIGINT ignored for the teardown; returns the handler to restore after it (None off
    the main thread, where no handler can be set).

    The node is stopping: a second SIGINT (Ctrl-C in a terminal reaches every process of its
    group, and ``ros2 launch`` sends its own as well) must not break the teardown off with a
    ``KeyboardInterrupt``, which ended the process as killed by SIGINT (status -2) with its
    last status or state file unwritten.  SIGTERM still ends a teardown that hangs."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, signal.SIG_IGN)


def _start_profiler():
    """A running cProfile profiler if ``DEGWEC_PROFILE_DIR`` is set (developer option).

    ``DEGWEC_PROFILE_CLOCK=cpu`` measures the main thread's CPU time instead of wall time
    (a wall-clock profile counts time spent blocked in the executor's wait as cost).
    """
    if not os.environ.get("DEGWEC_PROFILE_DIR"):
        return None
    import cProfile

    if os.environ.get("DEGWEC_PROFILE_CLOCK", "wall") == "cpu":
        profiler = cProfile.Profile(time.thread_time)
    else:
        profiler = cProfile.Profile()
    profiler.enable()
    return profiler


def _stop_profiler(profiler, label: str) -> None:
    """Write the profile to ``$DEGWEC_PROFILE_DIR/<label>-<pid>.prof``."""
    if profiler is None:
        return
    profiler.disable()
    out = Path(os.environ["DEGWEC_PROFILE_DIR"])
    out.mkdir(parents=True, exist_ok=True)
    profiler.dump_stats(str(out / f"{label}-{os.getpid()}.prof"))
