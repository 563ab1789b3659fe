"""The entry-point body shared by every node executable (ROS glue).

:func:`run_node` checks the command line (``--help`` from the node's :class:`ParamSpec` table,
any argument that is no ROS argument refused), initialises rclpy, spins the node on the
executor of :func:`degwec_ros.executor.make_executor` and shuts down with the Jazzy idiom.
"""

from __future__ import annotations

import sys
from typing import Iterable, Sequence

from degwec_ros.params import ParamSpec, command_line_help

__all__ = ["run_node", "check_command_line", "non_ros_arguments"]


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


def run_node(node_class, label: str, args=None, *, prog: str = "", summary: str = "",
             params: Iterable[ParamSpec] = ()) -> None:
    """Entry point body shared by the nodes: command line, init, spin, the Jazzy shutdown
    idiom.

    ``--help`` prints the parameters of ``params`` and exits 0, an argument that is no ROS
    argument exits 2 (:func:`check_command_line`; ``prog`` names the executable).  A bad
    ``--ros-args`` (e.g. a malformed ``--params-file``) or an invalid parameter value ends the
    process with status 1 and a one-line ``FATAL`` reason instead of a traceback.
    """
    check_command_line(prog or label, summary, params, args)
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - say why, no trace
        print(f"[{label}] FATAL: cannot start: {exc}", flush=True)
        raise SystemExit(1) from None
    from degwec_ros.executor import make_executor

    node = None
    executor = None
    profiler = _start_profiler()
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f"[{label}] FATAL: {exc}", flush=True)
        raise SystemExit(1) from None
    except RCLError:
        # Ctrl-C can shut the context down while the executor builds its wait set.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        _stop_profiler(profiler, label)


def _start_profiler():
    """A running cProfile profiler if ``DEGWEC_PROFILE_DIR`` is set (developer option).

    ``DEGWEC_PROFILE_CLOCK=cpu`` measures the main thread's CPU time instead of wall time
    (a wall-clock profile counts time spent blocked in the executor's wait as cost).
    """
    import os

    if not os.environ.get("DEGWEC_PROFILE_DIR"):
        return None
    import cProfile
    import time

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
    import os
    from pathlib import Path

    profiler.disable()
    out = Path(os.environ["DEGWEC_PROFILE_DIR"])
    out.mkdir(parents=True, exist_ok=True)
    profiler.dump_stats(str(out / f"{label}-{os.getpid()}.prof"))
