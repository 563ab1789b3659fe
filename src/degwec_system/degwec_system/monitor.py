"""Run monitor: a node that collects a closed loop's topics into the summary and trace.

``degwec run`` spins one :class:`RunMonitor` next to the node processes it starts; it turns
``plant/costs``, ``plant/state``, ``mpc/status`` and ``weight_ctrl/status`` into the same
:class:`~degwec_system.closed_loop.TraceRow` list and summary dictionary as the offline loop, and
keeps the latest status of every node for the per-node figures.  When the runner restarts a
node it calls :meth:`RunMonitor.new_process`: the last figures of the old process are kept
(``previous_status``) and the new process's figures start a set of their own.  The plant's
status says whether it is paused (``plant_paused``), so that a stall watchdog can tell a
paused loop from a stuck one.

The loop's topics are polled (:mod:`~degwec_ros.polling`): a steady timer every
``poll_period_s`` takes what is queued instead of one executor wake-up per message, so the
monitor stays off the two cores the control loop needs.

Nothing a node publishes after the first step may be lost for the monitor: the runner
releases the plant only once :meth:`RunMonitor.heard_every_node` holds.  Seeing a node's
publisher in the graph is not enough: discovery is not symmetric, and the publisher may not
have matched the monitor's reader yet when the monitor sees it (a status sent in that gap
never reached the monitor, and the trace lacked the supervisor's index for the first
evaluation interval in about one run of three).  The status topics are therefore transient
local (:data:`~degwec_ros.topics.STATUS`) and read transient local here, and every
node publishes a status when it starts: that status arrives only over a made match, so once
the monitor has it from every node, every later status reaches it too (reliable).  The
plant waits for its own readers (``min_*_subscribers``).

With an estimator (``estimation``) the monitor also keeps every ``estimator/state`` and
``estimator/excitation`` message by step index and the estimator's status, so that the
summary scores the estimates against the truth (``plant/state`` and the sea) as the offline
loop does.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_ros import topics as itf
from degwec_ros.messages import (
    MessageError,
    parse_costs_bytes,
    parse_estimate_bytes,
    parse_state_bytes,
    parse_timed_trajectory_bytes,
    status_values,
    status_values_bytes,
)
from degwec_ros.polling import PolledGroup, never_called, take_all
from degwec_ros.timegrid import NS_PER_S, OffGridError, step_index
from degwec_system.closed_loop import TraceRow

__all__ = ["RunMonitor", "MONITOR_QOS", "MONITOR_STATUS_QOS", "STARTUP_STATUS_TOPICS"]

#: Latched status topic of the recorder node (relative to the prefix).
RECORDER_STATUS_TOPIC = "recorder/status"

#: Deep reliable queue: the monitor must never lose a sample even when it lags the plant.
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: The same for the status topics, transient local: what a node published before the match
#: is delivered when the match is made.
MONITOR_STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The status topics of the nodes that publish a status when they start (the plant, held
#: until the run starts, waits for its status readers itself).
STARTUP_STATUS_TOPICS = (itf.TOPIC_WAVE_STATUS, itf.TOPIC_MPC_STATUS, itf.TOPIC_WEIGHT_STATUS)


@dataclass
class _Step:
    costs: tuple | None = None
    state: tuple | None = None
    mpc: dict | None = None
    weight: dict | None = None


class RunMonitor(Node):
    """Collects the loop's samples by step index.

    Parameters
    ----------
    prefix : str
        Topic prefix of the system.
    t0, step_s : float
        Sim time of step 0 and the sampling period [s].
    expect_recorder : bool
        Whether :meth:`recorder_ready` waits for a recorder's ``ready`` status.
    poll_period_s : float
        Period of the steady timer that takes the queued samples [s].
    namespace : str
        Node namespace (that of the run's nodes).
    estimation : bool
        An estimator runs: keep its estimates and its status too.
    """

    def __init__(self, prefix: str, t0: float, step_s: float, expect_recorder: bool = False,
                 poll_period_s: float = 0.05, namespace: str = "", estimation: bool = False,
                 **kwargs) -> None:
        if namespace:
            kwargs["namespace"] = namespace
        super().__init__("degwec_run_monitor", **kwargs)
        self.prefix, self.t0, self.step_s = prefix, float(t0), float(step_s)
        self.expect_recorder = expect_recorder
        self.recorder_status: dict[str, str] = {}
        self.steps: dict[int, _Step] = {}
        self._completed = 0
        self.node_status: dict[str, dict[str, str]] = {}
        self.previous_status: dict[str, list[dict[str, str]]] = {}  # of restarted processes
        self.status_step: dict[str, int] = {}  # node -> step index of its last status
        self.plant_finished = False
        self.plant_paused = False
        self.plant_step = 0  # the plant's instant in its last status
        #: every change of ``plant_paused`` in order: (paused, the plant's instant then); the
        #: runner takes them (several can arrive between two of its looks)
        self.pause_changes: list[tuple[bool, int]] = []
        self.malformed = 0
        self.estimation = bool(estimation)
        #: step index -> (estimate, standard deviations) of ``estimator/state``
        self.estimates: dict[int, tuple[tuple, tuple]] = {}
        #: step index of the period's start -> (offsets of the samples from t_k [s], d̂,
        #: standard deviations [N m]) of ``estimator/excitation``
        self.excitation: dict[int, tuple] = {}
        #: the status topics whose start-up status the monitor waits for
        self.startup_status_topics = STARTUP_STATUS_TOPICS + (
            (itf.TOPIC_ESTIMATOR_STATUS,) if self.estimation else ())
        t = lambda name: itf.topic(self.prefix, name)  # noqa: E731
        group = PolledGroup()
        self._polled = []  # (subscription, handler), polled in this order

        def polled(msg_type, name: str, handler, qos=MONITOR_QOS, raw: bool = False) -> None:
            subscription = self.create_subscription(msg_type, t(name), never_called,
                                                    qos, callback_group=group, raw=raw)
            self._polled.append((subscription, handler))

        polled(JointState, itf.TOPIC_COSTS, self._on_costs, raw=True)
        polled(JointState, itf.TOPIC_STATE, self._on_state, raw=True)
        status_topics = [itf.TOPIC_MPC_STATUS, itf.TOPIC_WEIGHT_STATUS,
                         itf.TOPIC_PLANT_STATUS, itf.TOPIC_WAVE_STATUS]
        if self.estimation:
            polled(JointState, itf.TOPIC_ESTIMATE, self._on_estimate, raw=True)
            polled(JointTrajectory, itf.TOPIC_ESTIMATED_EXCITATION, self._on_excitation,
                   raw=True)
            status_topics.append(itf.TOPIC_ESTIMATOR_STATUS)
        for name in status_topics:
            polled(DiagnosticArray, name, self._status_callback(name), MONITOR_STATUS_QOS,
                   raw=True)
        self.create_subscription(DiagnosticArray, t(RECORDER_STATUS_TOPIC),
                                 self._on_recorder_status, itf.LATCHED)
        self.create_timer(float(poll_period_s), self.poll,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def poll(self) -> int:
        """Handle every queued sample now (the timer calls this); returns how many."""
        count = 0
        for subscription, handler in self._polled:
            for msg, _info in take_all(subscription, subscription.raw):
                handler(msg)
                count += 1
        return count

    def _status_callback(self, name: str):
        def callback(data: bytes) -> None:
            try:
                stamp_ns, values = status_values_bytes(data)
            except MessageError:
                self.malformed += 1
                return
            self._on_status(name, stamp_ns, values)
        return callback

    def heard_every_node(self) -> bool:
        """True once a status of every node of :data:`STARTUP_STATUS_TOPICS` has been taken:
        their status publishers have matched this monitor."""
        return all(name.split("/")[0] in self.node_status
                   for name in self.startup_status_topics)

    def _on_recorder_status(self, msg: DiagnosticArray) -> None:
        self.recorder_status = status_values(msg)

    def recorder_ready(self) -> bool:
        """True without a recorder, else once the recorder subscribed its expected topics."""
        return not self.expect_recorder or self.recorder_status.get("ready") == "true"

    def _step(self, stamp) -> _Step | None:
        try:
            k = step_index(stamp, self.t0, self.step_s)
        except OffGridError:
            self.malformed += 1
            return None
        return self.steps.setdefault(k, _Step())

    def _on_costs(self, data: bytes) -> None:
        try:
            stamp_ns, values = parse_costs_bytes(data)
        except MessageError:
            self.malformed += 1
            return
        entry = self._step(stamp_ns)
        if entry is not None:
            entry.costs = tuple(values.tolist())

    def _on_state(self, data: bytes) -> None:
        try:
            stamp_ns, values = parse_state_bytes(data)
        except MessageError:
            self.malformed += 1
            return
        entry = self._step(stamp_ns)
        if entry is not None:
            entry.state = tuple(values.tolist())

    def _on_estimate(self, data: bytes) -> None:
        try:
            stamp_ns, values, stds = parse_estimate_bytes(data)
            k = step_index(stamp_ns, self.t0, self.step_s)
        except (MessageError, OffGridError):
            self.malformed += 1
            return
        self.estimates.setdefault(k, (tuple(values.tolist()), tuple(stds.tolist())))

    def _on_excitation(self, data: bytes) -> None:
        try:
            stamp_ns, times_ns, values = parse_timed_trajectory_bytes(
                data, itf.ESTIMATED_EXCITATION_JOINT_NAMES)
            k = step_index(stamp_ns, self.t0, self.step_s)
        except (MessageError, OffGridError):
            self.malformed += 1
            return
        self.excitation.setdefault(k, (times_ns / NS_PER_S, values[:, 0].copy(),
                                       values[:, 1].copy()))

    def _on_status(self, topic_name: str, stamp_ns: int, values: dict[str, str]) -> None:
        node = topic_name.split("/")[0]
        self.node_status[node] = values
        try:
            self.status_step[node] = step_index(stamp_ns, self.t0, self.step_s)
        except OffGridError:
            pass
        if topic_name == itf.TOPIC_PLANT_STATUS:
            if values.get("finished") == "true":
                self.plant_finished = True
            paused = values.get("paused") == "true"
            self.plant_step = int(values.get("step_index", self.plant_step) or 0)
            if paused != self.plant_paused:
                self.pause_changes.append((paused, self.plant_step))
            self.plant_paused = paused
        if topic_name == itf.TOPIC_MPC_STATUS and "step_index" in values \
                and "solve_ms" in values and "reason" not in values:
            self.steps.setdefault(int(values["step_index"]), _Step()).mpc = values
        if topic_name == itf.TOPIC_WEIGHT_STATUS and values.get("step_index"):
            self.steps.setdefault(int(values["step_index"]), _Step()).weight = values

    def new_process(self, node: str) -> None:
        """``node`` runs in a new process from now on: keep the old process's last figures
        apart (call :meth:`poll` first, so that everything it sent is in)."""
        self.previous_status.setdefault(node, []).append(self.node_status.pop(node, {}))

    # -- results -------------------------------------------------------------------------
    def completed_steps(self) -> int:
        """Number of periods k -> k+1 whose end state and costs were received."""
        n = self._completed  # grows monotonically: only the new end is looked at
        while n + 1 in self.steps and self.steps[n + 1].costs is not None:
            n += 1
        self._completed = n
        return n

    def rows(self) -> list[TraceRow]:
        """Trace rows of all completed periods, as the offline loop writes them."""
        rows = []
        weight: dict = {}
        for k in range(self.completed_steps()):
            end = self.steps[k + 1]
            start = self.steps.get(k, _Step())
            mpc = start.mpc or {}
            # The supervisor reports at evaluations, changes and every few steps: its index
            # holds until the next report.
            weight = start.weight or weight
            state = end.state or (float("nan"),) * 6
            rows.append(TraceRow(
                time_s=self.t0 + (k + 1) * self.step_s, u_kV2=end.costs[3],
                theta_rad=state[0], delta_rad_s=state[1], J1_MJ=end.costs[0],
                J2=end.costs[2], weight_index=int(weight.get("index", 0) or 0),
                w2=float(mpc.get("w2", "nan")), solve_ms=float(mpc.get("solve_ms", "nan")),
                iterations=int(mpc.get("iterations", 0) or 0),
                solver_status=mpc.get("status", "no plan"),
                fallback="" if mpc.get("fallback", "none") == "none" else mpc["fallback"]))
        return rows

    def final_costs(self) -> tuple | None:
        n = self.completed_steps()
        entry = self.steps.get(n)
        return entry.costs if entry is not None else None
