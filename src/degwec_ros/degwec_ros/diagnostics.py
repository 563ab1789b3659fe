"""Node health on ``/diagnostics``, where ROS tools look for it (ROS glue).

Every node of the system reports its status once per
:data:`~degwec_ros.topics.DIAGNOSTICS_PERIOD_S` (1 s) of wall time on the global topic
``/diagnostics`` (diagnostic_msgs/DiagnosticArray), as a node using diagnostic_updater
would, so that diagnostic_aggregator, rqt_robot_monitor and ``ros2 topic echo /diagnostics``
show it:

* one status per node, named ``"<node name>: <task>"`` (diagnostic_updater's convention, so
  an aggregator's ``startswith: [plant]`` or ``contains: [': ']`` rule finds it; the per-step
  status topics carry the same name);
* ``hardware_id`` = the device the node serves: the DEG-WEC system, named after the topic
  prefix (``degwec`` for ``/degwec``), so that two systems on one domain stay apart; nodes
  that serve no device say ``none`` (diagnostic_updater's advice for those);
* ``level`` OK / WARN / ERROR as the node's own status says, and STALE when the node's input
  has not advanced for :data:`~degwec_ros.topics.STALE_AFTER_S` (5 s, the aggregator's default
  timeout): the figures are then old (the plant has finished or stopped, or is gone);
* the header stamp is the wall-clock time of the report: the reports are made on a wall
  clock, and the tools judge staleness in wall time, while sim time stands still whenever
  the plant waits (the sim time of the figures is in the values, e.g. ``t_s`` or
  ``step_index``).

The report is built by the node's own function at the timer tick, from what the node keeps
anyway; nothing is done per step for it.  Staleness is judged from a progress counter the
tick compares with the one it saw before, so no clock is read per step either.
"""

from __future__ import annotations

from typing import Callable, Hashable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from degwec_ros import topics as itf
from degwec_ros.messages import STALE, status_bytes
from degwec_ros.timegrid import nanoseconds_from_seconds, seconds_from_nanoseconds

__all__ = ["NodeDiagnostics", "Report", "system_hardware_id", "NO_HARDWARE"]

#: ``(level, message, values)`` of a status.
Report = tuple[object, str, dict[str, object]]

#: Hardware id of a node that serves no device.
NO_HARDWARE = "none"


def system_hardware_id(prefix: str) -> str:
    """Hardware id of the DEG-WEC system whose topics live under ``prefix``.

    >>> system_hardware_id("/degwec")
    'degwec'
    """
    return prefix.strip("/").replace("/", "_") or NO_HARDWARE


class NodeDiagnostics:
    """Publishes a node's status on ``/diagnostics`` every period of wall time.

    Parameters
    ----------
    node
        The node (its name starts the status name).
    task
        What the status is about, e.g. ``"simulation"``.
    hardware_id
        See :func:`system_hardware_id`.
    report
        Called at every tick: the current ``(level, message, values)``.
    progress
        Called at every tick: a value that changes whenever the node's input advances
        (e.g. a message counter); None for a node that cannot go stale.
    waiting_for
        What the node is missing when stale, e.g. ``"plant state"``.
    """

    def __init__(self, node: Node, task: str, hardware_id: str,
                 report: Callable[[], Report],
                 progress: Callable[[], Hashable] | None = None, waiting_for: str = "input",
                 period_s: float | None = None, stale_after_s: float | None = None) -> None:
        self.name = f"{node.get_name()}: {task}"
        self.hardware_id = hardware_id
        self._report = report
        self._progress = progress
        self._waiting_for = waiting_for
        self._stale_after_ns = nanoseconds_from_seconds(
            itf.STALE_AFTER_S if stale_after_s is None else stale_after_s)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall = Clock(clock_type=ClockType.SYSTEM_TIME)
        self._last_progress: Hashable = progress() if progress is not None else None
        self._since_ns = self._steady.now().nanoseconds
        self._context = node.context
        self._publisher = node.create_publisher(DiagnosticArray, itf.TOPIC_DIAGNOSTICS,
                                                itf.DIAGNOSTICS)
        self.timer = node.create_timer(
            itf.DIAGNOSTICS_PERIOD_S if period_s is None else period_s, self.publish,
            clock=self._steady)

    def status(self) -> Report:
        """The ``(level, message, values)`` reported now (STALE if the input stopped)."""
        level, message, values = self._report()
        if self._progress is None:
            return level, message, values
        now = self._steady.now().nanoseconds
        progress = self._progress()
        if progress != self._last_progress:
            self._last_progress, self._since_ns = progress, now
        idle_ns = now - self._since_ns
        if idle_ns >= self._stale_after_ns:
            idle_s = seconds_from_nanoseconds(idle_ns)
            return STALE, f"no {self._waiting_for} for {idle_s:.0f} s; {message}", values
        return level, message, values

    def publish(self) -> None:
        """Publish one report now (the timer calls this)."""
        if not self._context.ok():
            return
        level, message, values = self.status()
        self._publisher.publish(status_bytes(self._wall.now().nanoseconds, self.name,
                                             self.hardware_id, level, message, values))
