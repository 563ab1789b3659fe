"""``plant`` node: integrates the DEG-WEC with the applied input and drives simulated time.

Time model (DESIGN.md section 3):

``lockstep`` (default)
    The plant publishes ``/clock``, the state and the costs of instant ``t_k`` and advances one
    period only when the MPC's plan stamped ``t_k`` has arrived.  If no plan arrives within
    ``plan_timeout_s`` (wall time; simulated time stands still while waiting) it applies the
    safe input u = 0 for that period, says so in its log and status, and goes on; plans that
    come back are used again.  Results are deterministic and the run is as fast as the solver.
``realtime``
    The plant advances every ``step_s / realtime_factor`` seconds of wall time and never waits.
    A plan that is not there in time is a counted deadline miss; the plant then keeps
    applying the last plan it has (interpolated at the new instant) or the safe input when
    that plan has run out.

Whatever a plan says, the applied input is clamped to ``[0, u_max]`` (non-finite -> 0).

Pause: ``hold`` is live.  True pauses the plant before its next step (before the first one
too, which is how a runner that starts every process at once releases it); false resumes.
``pause_at_step`` sets ``hold`` (and itself back to -1) once instant k = ``pause_at_step``
is published, so that a test or a user can stop the loop at a known step
(``ros2 param set /plant hold false`` resumes).  While paused nothing advances: no plan is
used, no timeout runs (the plan timeout and the state resend count from the release), and in
real time the clock stops.

A restarted node: when a new reader of ``plant/state`` or ``plant/costs`` matches while an
instant is pending, the plant republishes that instant's state or costs (a node that comes
back needs the instant the loop waits at), and arms the one state resend again.

Sensors (``sensors``): the plant also measures what a device measures
(:class:`degwec_plant.sensors.SensorModel`: the angle, perhaps the velocity, and the applied
input at ``sensor_rate_hz``) and publishes the samples of each period on
``plant/measurements`` once it has integrated the period, before the next instant's state,
costs and clock (and the sample of the start before the first instant).  The true state and
costs stay on their topics as ground truth.  A new reader of the measurements (a restarted
estimator) gets the last period's samples again.  ``plant_params`` makes the plant's model
differ from the controller's (``capacitance_C0=1.1``: a C0 10 % larger than the MPC and the
estimator believe).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_plant.model import pto_torque
from degwec_plant.nodes.wave_params import WAVE_PARAMS, wave_spec_from
from degwec_plant.params import ModelParams, load_params
from degwec_plant.plant_sim import PLANT_MODES, PlantSimulator
from degwec_plant.sensors import SensorConfig, SensorModel
from degwec_plant.wave_spec import make_wave_source, sea_height_at
from degwec_ros import topics as itf
from degwec_ros.cdr import encode_clock, encode_joint_state
from degwec_ros.diagnostics import NodeDiagnostics, system_hardware_id
from degwec_ros.messages import (
    OK,
    WARN,
    MessageError,
    named_values_bytes,
    parse_trajectory_bytes,
    status_bytes,
    timed_trajectory_bytes,
)
from degwec_ros.node_main import run_node, wait_for_acknowledgements
from degwec_ros.params import ParamSpec, check_change, declare_all
from degwec_ros.timegrid import (
    DEFAULT_STEP_S,
    OffGridError,
    nanoseconds_from_seconds,
    seconds_from_nanoseconds,
    step_index,
)

__all__ = ["PlantNode", "main", "PARAMS", "plant_model_from"]

TIME_MODES = ("lockstep", "realtime")

#: Period of the steady timer that watches timeouts, new readers and pauses [s].
WATCH_PERIOD_S = 0.05

#: The defaults of the sensor parameters.
_SENSORS = SensorConfig()

PARAMS = (
    ParamSpec("topic_prefix", itf.DEFAULT_NAMESPACE, "namespace prefix of all topics",
              read_only=True),
    ParamSpec("step_s", DEFAULT_STEP_S, "sampling period = MPC step [s]", low=1e-3, high=60.0,
              read_only=True),
    ParamSpec("duration_s", 600.0, "simulated time to run [s]; 0 = run until stopped",
              low=0.0, read_only=True),
    ParamSpec("plant_mode", "fine", "integrator: fine (sub-stepped) or nominal (MPC model)",
              choices=PLANT_MODES, read_only=True),
    ParamSpec("substeps", 10, "RK4 sub-steps per period in fine mode", low=1, high=10000,
              read_only=True),
    ParamSpec("params_file", "", "model parameter YAML (empty = packaged parameters)",
              read_only=True),
    ParamSpec("initial_state", [0.0], "[theta, delta, z1, z2, z3]; [0.0] = packaged default",
              read_only=True),
    ParamSpec("plant_params", "", "model parameters of the plant that differ from the "
              "controller's, as name=factor,... (e.g. capacitance_C0=1.1); empty = none",
              read_only=True),
    ParamSpec("sensors", False, "publish what the sensors measure on plant/measurements "
              "(angle, velocity, applied input at sensor_rate_hz) for an estimator",
              read_only=True),
    ParamSpec("sensor_rate_hz", _SENSORS.rate_hz, "sampling rate of the sensors [Hz] (a "
              "whole number of samples per step)", low=1e-3, high=1e5, read_only=True),
    ParamSpec("angle_noise_deg", _SENSORS.angle_noise_deg, "standard deviation of the angle "
              "sensor's noise [deg]", low=0.0, read_only=True),
    ParamSpec("velocity_noise_deg_s", _SENSORS.velocity_noise_deg_s, "standard deviation of "
              "the velocity sensor's noise [deg/s]; negative = no velocity sensor",
              read_only=True),
    ParamSpec("sensor_seed", _SENSORS.seed, "seed of the sensor noise", low=0,
              read_only=True),
    ParamSpec("min_measurements_subscribers", 0, "subscribers of plant/measurements to wait "
              "for before the first step (the estimator)", low=0, high=100, read_only=True),
    *WAVE_PARAMS,
    ParamSpec("time_mode", "lockstep", "lockstep (wait for each plan) or realtime",
              choices=TIME_MODES, read_only=True),
    ParamSpec("realtime_factor", 1.0, "simulated seconds per wall second in realtime mode",
              low=1e-3, high=1e4, read_only=True),
    ParamSpec("plan_timeout_s", 10.0, "lockstep: wall time to wait for a plan before the "
              "safe input u = 0 is applied [s]", low=1e-3, high=3600.0),
    ParamSpec("resend_after_s", 1.0, "lockstep: republish the state once if no plan came "
              "within this wall time [s]", low=1e-3, high=3600.0),
    ParamSpec("min_state_subscribers", 2, "subscribers of plant/state to wait for before "
              "the first step (wave + mpc)", low=0, high=100, read_only=True),
    ParamSpec("min_costs_subscribers", 1, "subscribers of plant/costs to wait for before "
              "the first step (weight_ctrl)", low=0, high=100, read_only=True),
    ParamSpec("min_clock_subscribers", 0, "subscribers of /clock to wait for before the "
              "first step", low=0, high=100, read_only=True),
    ParamSpec("min_status_subscribers", 0, "subscribers of plant/status to wait for before "
              "the first step (e.g. a run monitor, a recorder)", low=0, high=100,
              read_only=True),
    ParamSpec("min_joint_states_subscribers", 0, "subscribers of plant/joint_states to wait "
              "for before the first step (e.g. a recorder)", low=0, high=100, read_only=True),
    ParamSpec("hold", False, "true: pause before the next step (also before the first: a "
              "runner that starts every process at once releases the plant when the other "
              "nodes and its monitor are up); false: go on. While paused no timeout runs, "
              "and in real time the clock stops"),
    ParamSpec("pause_at_step", -1, "once instant k = pause_at_step is published, set hold "
              "to true (the plant then waits before taking that step) and this back to -1; "
              "-1 = no pause to come", low=-1),
    ParamSpec("start_timeout_s", 30.0, "start anyway after this wall time [s] (counted "
              "from the release of hold)", low=0.0,
              read_only=True),
    ParamSpec("status_every_steps", 20, "publish plant/status every this many steps",
              low=1, high=1000000),
    ParamSpec("exit_on_finish", False, "true: end the process when the scenario is "
              "finished, once its readers have the final instant and status (a launch file "
              "ends with the plant); false: keep running until stopped (degwec run stops it)",
              read_only=True),
)

#: Wall time the plant waits at most for its readers to acknowledge the final messages
#: before it exits (``exit_on_finish``) [s].
EXIT_LINGER_S = 5.0


class PlantNode(Node):
    """Simulated DEG-WEC: state, costs and ``/clock`` out; input plans in."""

    def __init__(self, **kwargs) -> None:
        super().__init__("plant", **kwargs)
        self._specs = declare_all(self, PARAMS)
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        prefix = get("topic_prefix")
        params_file = get("params_file")
        self._params = load_params(params_file or None)
        x0 = list(get("initial_state"))
        x0 = None if x0 == [0.0] else np.asarray(x0, dtype=float)
        self._step = float(get("step_s"))
        self._t0 = float(get("t0"))
        source = make_wave_source(wave_spec_from(self), self._params)
        self._sea_hs = functools.partial(sea_height_at, source)
        self._sensors: SensorModel | None = None
        if get("sensors"):
            noise = float(get("velocity_noise_deg_s"))
            self._sensors = SensorModel(SensorConfig(
                rate_hz=float(get("sensor_rate_hz")),
                angle_noise_deg=float(get("angle_noise_deg")),
                velocity_noise_deg_s=noise if noise >= 0 else None,
                seed=int(get("sensor_seed"))), self._step)
        # the plant's own model (its parameters may differ from the controller's); the
        # controller's params stay in self._params (the PTO torque of the joint state)
        self._sim = PlantSimulator(plant_model_from(self._params, get("plant_params")),
                                   self._step, source.excitation,
                                   mode=get("plant_mode"), substeps=int(get("substeps")),
                                   x0=x0, t0=self._t0,
                                   samples=self._sensors.per_step if self._sensors else 0)
        duration = float(get("duration_s"))
        self._n_steps = int(round(duration / self._step)) if duration > 0 else None
        self._time_mode = get("time_mode")
        self._hold = bool(get("hold"))
        self._pause_at = int(get("pause_at_step"))
        self.add_on_set_parameters_callback(lambda ps: check_change(self._specs, ps))
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._pub_clock = self.create_publisher(ClockMsg, itf.TOPIC_CLOCK, itf.CLOCK)
        self._pub_state = self.create_publisher(
            JointState, itf.topic(prefix, itf.TOPIC_STATE), itf.STREAM)
        self._pub_costs = self.create_publisher(
            JointState, itf.topic(prefix, itf.TOPIC_COSTS), itf.STREAM)
        self._pub_joints = self.create_publisher(
            JointState, itf.topic(prefix, itf.TOPIC_JOINT_STATES), itf.STREAM)
        self._pub_status = self.create_publisher(
            DiagnosticArray, itf.topic(prefix, itf.TOPIC_PLANT_STATUS), itf.STATUS)
        self._pub_measurements = self.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_MEASUREMENTS), itf.STREAM) \
            if self._sensors is not None else None
        self._last_measurements: bytes | None = None
        self._measurement_readers = 0
        self.create_subscription(JointTrajectory, itf.topic(prefix, itf.TOPIC_PLAN),
                                 self._on_plan, itf.STREAM, raw=True)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._k = 0
        self._u_sum = 0.0
        self._started = False
        self._finished = False
        self._published_at_ns = 0
        self._resend_from_ns = 0
        self._resent = False
        self._paused = False  # hold took effect after the start
        self._readers = (0, 0)  # matched readers of state and costs at the last look
        self._latest_plan: tuple[int, np.ndarray] | None = None
        self.counters = {"steps": 0, "plans_received": 0, "plans_used": 0, "plans_late": 0,
                         "plans_malformed": 0, "safe_input_steps": 0, "deadline_misses": 0,
                         "state_resends": 0, "costs_resends": 0, "pauses": 0,
                         "messages_published": 0}
        if self._sensors is not None:
            self.counters.update(measurements_published=0, samples_dropped=0,
                                 measurements_resends=0)
        self._start_wall_ns = self._steady.now().nanoseconds
        self._last_event = "waiting"
        self._diagnostics = NodeDiagnostics(self, "simulation", system_hardware_id(prefix),
                                            self._diagnostic_report)
        if self._time_mode == "realtime":
            period = self._step / float(get("realtime_factor"))
            self._timer = self.create_timer(period, self._on_realtime_tick, clock=self._steady)
            # Readers and pauses are looked at on a slow timer of their own in real time, so
            # that the per-step tick does no more than before.
            self._watch_timer = self.create_timer(WATCH_PERIOD_S, self._watch,
                                                  clock=self._steady)
        else:
            self._timer = self.create_timer(WATCH_PERIOD_S, self._on_lockstep_tick,
                                            clock=self._steady)
        self.get_logger().info(
            f"plant ready: {self._time_mode}, {get('plant_mode')} integrator, step "
            f"{self._step} s, duration {duration} s, sea {wave_spec_from(self).label}")

    # -- properties used by tests and the runner -----------------------------------------
    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def step_count(self) -> int:
        return self._k

    @property
    def paused(self) -> bool:
        return self._paused

    # -- helpers -------------------------------------------------------------------------
    def _t(self, k: int) -> float:
        return self._t0 + k * self._step

    def _peers_ready(self) -> bool:
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        return (self._pub_state.get_subscription_count() >= get("min_state_subscribers")
                and self._pub_costs.get_subscription_count() >= get("min_costs_subscribers")
                and self._pub_clock.get_subscription_count() >= get("min_clock_subscribers")
                and self._pub_status.get_subscription_count() >= get("min_status_subscribers")
                and self._pub_joints.get_subscription_count()
                >= get("min_joint_states_subscribers")
                and (self._pub_measurements is None
                     or self._pub_measurements.get_subscription_count()
                     >= get("min_measurements_subscribers")))

    def _publish_measurements(self, k: int, samples) -> None:
        """The sensor samples of period k (stamped t_k; for the start: the sample at t0,
        stamped t0), as :data:`~degwec_ros.topics.MEASUREMENT_JOINT_NAMES` points."""
        t_k = self._t(k)
        stamp_ns = nanoseconds_from_seconds(t_k)
        times_ns = [max(nanoseconds_from_seconds(m.t) - stamp_ns, 0) for m in samples]
        values = np.array([[m.theta, m.delta, m.u] for m in samples]).reshape(-1, 3)
        self._last_measurements = timed_trajectory_bytes(
            stamp_ns, itf.MEASUREMENT_JOINT_NAMES, times_ns, values)
        self._pub_measurements.publish(self._last_measurements)
        self.counters["measurements_published"] += 1
        self.counters["samples_dropped"] = self._sensors.dropped
        self.counters["messages_published"] += 1

    def _publish_instant(self) -> None:
        """Publish state, costs, clock and joint state of the current instant t_k.

        The state goes first: it is what the MPC waits for; the costs (the supervisor's
        input) next; ``/clock`` and the joint state only inform (the joint state is built
        only while it has a reader).
        """
        sim = self._sim
        t_k = self._t(self._k)
        stamp_ns = nanoseconds_from_seconds(t_k)
        self._pub_state.publish(named_values_bytes(
            stamp_ns, itf.STATE_JOINT_NAMES, [*sim.xi[:5], sim.u]))
        self._pub_costs.publish(named_values_bytes(
            stamp_ns, itf.COST_JOINT_NAMES,
            [sim.J1, sim.J1_with_storage, sim.J2, sim.u, self._u_sum, self._sea_hs(t_k)]))
        self._published_at_ns = self._resend_from_ns = self._steady.now().nanoseconds
        self._resent = False
        self._pub_clock.publish(encode_clock(stamp_ns))
        self.counters["messages_published"] += 3
        if self._pub_joints.get_subscription_count():  # only for robot tools and recordings
            self._pub_joints.publish(encode_joint_state(
                stamp_ns, [itf.FLAP_JOINT], [float(sim.xi[0])], [float(sim.xi[1])],
                [float(pto_torque(sim.params, sim.xi[0], sim.u))]))
            self.counters["messages_published"] += 1
        sim.prepare()  # the next period's excitation, while the MPC solves

    def _republish_state(self, rearm: bool = False) -> None:
        """The pending instant's state again: the one timed resend, or (``rearm``) for a new
        reader, after which the timed resend is armed again (counted from now)."""
        sim = self._sim
        self._pub_state.publish(named_values_bytes(
            nanoseconds_from_seconds(self._t(self._k)), itf.STATE_JOINT_NAMES,
            [*sim.xi[:5], sim.u]))
        self.counters["state_resends"] += 1
        self.counters["messages_published"] += 1
        self._resent = not rearm
        if rearm:
            self._resend_from_ns = self._steady.now().nanoseconds

    def _republish_costs(self) -> None:
        sim = self._sim
        self._pub_costs.publish(named_values_bytes(
            nanoseconds_from_seconds(self._t(self._k)), itf.COST_JOINT_NAMES,
            [sim.J1, sim.J1_with_storage, sim.J2, sim.u, self._u_sum,
             self._sea_hs(self._t(self._k))]))
        self.counters["costs_resends"] += 1
        self.counters["messages_published"] += 1

    def _watch_readers(self) -> None:
        """Republish the pending instant to readers that matched since the last look (a
        restarted wave node, MPC or supervisor, a recorder, a tool)."""
        readers = (self._pub_state.get_subscription_count(),
                   self._pub_costs.get_subscription_count())
        new_state, new_costs = (count > before for count, before
                                in zip(readers, self._readers, strict=True))
        self._readers = readers
        new_measurements = False
        if self._pub_measurements is not None:
            count = self._pub_measurements.get_subscription_count()
            new_measurements = count > self._measurement_readers
            self._measurement_readers = count
        if not self._started or self._finished:
            return
        if new_measurements and self._last_measurements is not None:
            # a restarted estimator starts from the last period's samples
            self._pub_measurements.publish(self._last_measurements)
            self.counters["measurements_resends"] += 1
            self.counters["messages_published"] += 1
        if new_state:
            self.get_logger().info(
                f"a new reader of plant/state: republishing the state of t = "
                f"{self._t(self._k)} s")
            self._republish_state(rearm=True)
        if new_costs:
            self._republish_costs()

    def _advance(self, u_next: float, how: str) -> None:
        u_start = self._sim.u
        self._sim.advance(u_next)
        if self._sensors is not None:  # the period's samples, before the next instant
            self._publish_measurements(
                self._k, self._sensors.measure_period(self._k, self._sim, u_start))
        self._u_sum += self._sim.u
        self._k += 1
        self.counters["steps"] = self._k
        if how == "safe":
            self.counters["safe_input_steps"] += 1
        if self._n_steps is not None and self._k >= self._n_steps:
            self._publish_instant()
            self._finish()
            return
        self._publish_instant()
        every = int(self.get_parameter("status_every_steps").value)
        if how != "plan" or self._k % every == 0:
            self._publish_status(how)
        if self._k == self._pause_at:
            self._request_pause()

    def _request_pause(self) -> None:
        """``pause_at_step`` has triggered: it goes back to -1 (a one-shot request, so that
        ``ros2 param get`` tells a pause that has happened from one still to come) and
        ``hold`` becomes true, as ``ros2 param set`` would do it."""
        self.set_parameters([Parameter("pause_at_step", value=-1),
                             Parameter("hold", value=True)])

    def _finish(self) -> None:
        self._finished = True
        self._timer.cancel()
        if self._time_mode == "realtime":
            self._watch_timer.cancel()
        self._publish_status("finished")
        self.get_logger().info(
            f"finished after {self._k} steps: J1 = {self._sim.J1:.6f} MJ, J2 = "
            f"{self._sim.J2:.6g}, safe-input steps {self.counters['safe_input_steps']}, "
            f"deadline misses {self.counters['deadline_misses']}")
        if self.get_parameter("exit_on_finish").value:
            self._exit()

    def _exit(self) -> None:
        """End spinning (and so the process) once the readers have acknowledged the final
        instant and status, or after :data:`EXIT_LINGER_S`."""
        pending = wait_for_acknowledgements(
            [self._pub_status, self._pub_state, self._pub_costs, self._pub_clock,
             self._pub_joints], EXIT_LINGER_S)
        if pending:
            self.get_logger().warning(
                f"not every reader acknowledged the final messages on "
                f"{', '.join(pub.topic_name for pub in pending)} within {EXIT_LINGER_S} s "
                "(a reader that died stays matched until its lease expires)")
        self.get_logger().info("scenario finished: exiting (exit_on_finish)")
        self.context.try_shutdown()

    def _publish_status(self, event: str) -> None:
        level, message, values = self._status_report(event)
        self._last_event = event
        self._pub_status.publish(status_bytes(nanoseconds_from_seconds(self._t(self._k)),
                                              self._diagnostics.name,
                                              self._diagnostics.hardware_id, level, message,
                                              values))
        self.counters["messages_published"] += 1

    def _diagnostic_report(self):
        """The status of now for ``/diagnostics`` (once a second, not per step)."""
        if not self._started:
            event = "held" if self.get_parameter("hold").value else "waiting"
            return self._status_report(event)
        level, message, values = self._status_report(self._last_event)
        waited = seconds_from_nanoseconds(self._steady.now().nanoseconds - self._published_at_ns)
        # Lockstep: a plan that is this late is worth a warning before the safe input comes.
        if not self._finished and not self._paused and self._time_mode == "lockstep" \
                and waited > itf.STALE_AFTER_S:
            level = max(level, WARN)
            message = f"no plan for t = {self._t(self._k)} s for {waited:.0f} s"
        return level, message, values

    def _status_report(self, event: str):
        level = OK
        message = "running"
        if event == "safe":
            level, message = WARN, "no plan in time: applied the safe input u = 0"
        elif event == "finished":
            message = "finished"
        elif event == "waiting":
            message = "waiting for peers"
        elif event == "held":
            message = "held until the parameter hold is set to false"
        elif event == "paused":
            message = "paused (hold); set hold to false to resume"
        values = dict(self.counters)
        values.update({"t_s": self._t(self._k), "finished": self._finished,
                       "paused": self._paused, "step_index": self._k,
                       "J1_MJ": self._sim.J1, "J2": self._sim.J2,
                       "wall_time_s": seconds_from_nanoseconds(
                           self._steady.now().nanoseconds - self._start_wall_ns),
                       "time_mode": self._time_mode, "event": event})
        return level, message, values

    def _start(self) -> None:
        self._started = True
        self._readers = (self._pub_state.get_subscription_count(),
                         self._pub_costs.get_subscription_count())
        if self._pub_measurements is not None:
            self._measurement_readers = self._pub_measurements.get_subscription_count()
        self.get_logger().info(f"starting at t = {self._t(0)} s")
        if self._sensors is not None:
            self._publish_measurements(0, self._sensors.measure_start(self._sim))
        self._publish_instant()
        self._publish_status("started")
        if self._pause_at == 0:
            self._request_pause()

    # -- pause ---------------------------------------------------------------------------
    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        for param in parameters:
            if param.name == "pause_at_step":
                self._pause_at = int(param.value)
            elif param.name == "hold":
                self._hold = bool(param.value)
                if not self._started or self._finished:
                    continue
                if self._hold and not self._paused:
                    self._pause()
                elif not self._hold and self._paused:
                    self._resume()

    def _pause(self) -> None:
        self._paused = True
        self.counters["pauses"] += 1
        self.get_logger().info(
            f"paused at t = {self._t(self._k)} s (step {self._k}): set hold to false to "
            "resume")
        self._publish_status("paused")

    def _resume(self) -> None:
        """Go on from the pending instant; its timeouts count from now."""
        self._paused = False
        now = self._steady.now().nanoseconds
        self._published_at_ns = self._resend_from_ns = now
        self._resent = False
        self.get_logger().info(f"resumed at t = {self._t(self._k)} s (step {self._k})")
        self._publish_status("resumed")
        plan = self._latest_plan
        if self._time_mode == "lockstep" and plan is not None and plan[0] == self._k:
            # The plan of the pending instant came while paused: take the step now.
            self.counters["plans_used"] += 1
            self._advance(float(plan[1][1]), "plan")

    # -- callbacks -----------------------------------------------------------------------
    def _on_plan(self, data: bytes) -> None:
        self.counters["plans_received"] += 1
        try:
            stamp_ns, samples = parse_trajectory_bytes(data, [itf.INPUT_JOINT], self._step,
                                                       min_points=2)
        except MessageError as exc:
            self.counters["plans_malformed"] += 1
            self.get_logger().warning(f"dropped malformed plan: {exc}",
                                      throttle_duration_sec=5.0)
            return
        try:
            k_plan = step_index(stamp_ns, self._t0, self._step)
        except OffGridError as exc:
            self.counters["plans_malformed"] += 1
            self.get_logger().warning(f"dropped plan: {exc}", throttle_duration_sec=5.0)
            return
        self._latest_plan = (k_plan, samples[:, 0])
        if self._time_mode != "lockstep" or self._finished or not self._started:
            return
        if k_plan != self._k:
            self.counters["plans_late"] += 1
            return
        if self._paused:
            return  # kept in _latest_plan: used when the plant resumes
        self.counters["plans_used"] += 1
        self._advance(float(samples[1, 0]), "plan")

    def _maybe_start(self) -> None:
        """Start once released and the expected readers are matched (or timed out)."""
        if self._hold:
            self._start_wall_ns = self._steady.now().nanoseconds
            return
        waited = seconds_from_nanoseconds(self._steady.now().nanoseconds - self._start_wall_ns)
        if self._peers_ready() or waited > self.get_parameter("start_timeout_s").value:
            if not self._peers_ready():
                self.get_logger().warning(
                    f"starting after {waited:.1f} s without all expected subscribers")
            self._start()

    def _on_lockstep_tick(self) -> None:
        if self._finished:
            return
        if not self._started:
            self._maybe_start()
            return
        self._watch_readers()
        if self._paused or self._finished:
            return
        now = self._steady.now().nanoseconds
        waited = seconds_from_nanoseconds(now - self._published_at_ns)
        if waited > self.get_parameter("plan_timeout_s").value:
            self.get_logger().warning(
                f"no plan for t = {self._t(self._k)} s within {waited:.2f} s: applying the "
                "safe input u = 0", throttle_duration_sec=5.0)
            self._advance(0.0, "safe")
        elif not self._resent and seconds_from_nanoseconds(now - self._resend_from_ns) \
                > self.get_parameter("resend_after_s").value:
            self._republish_state()

    def _watch(self) -> None:
        """Real time: the slow timer (new readers; the start is taken by the step tick)."""
        if self._started and not self._finished:
            self._watch_readers()

    def _on_realtime_tick(self) -> None:
        if self._finished:
            return
        if not self._started:
            self._maybe_start()
            return
        if self._paused:
            return  # the clock stands still
        plan = self._latest_plan
        if plan is not None and plan[0] == self._k:
            self.counters["plans_used"] += 1
            self._advance(float(plan[1][1]), "plan")
            return
        self.counters["deadline_misses"] += 1
        if plan is not None:
            j = self._k + 1 - plan[0]
            if 0 <= j < len(plan[1]):
                self._advance(float(plan[1][j]), "stale")
                return
        self._advance(0.0, "safe")


def plant_model_from(params: ModelParams, text: str) -> ModelParams:
    """The plant's parameters: ``params`` with the factors of ``text``
    (``name=factor,...``, the ``plant_params`` parameter; empty: ``params`` itself), each
    parameter multiplied by its factor as the offline loop's scenario does it."""
    factors = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            factor = float(value) if sep else math.nan
        except ValueError:
            factor = math.nan
        current = getattr(params, name, None)
        if not isinstance(current, float) or isinstance(current, bool):
            raise ValueError(f"plant_params item {item!r}: expected NAME=FACTOR with NAME a "
                             "scalar model parameter")
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"plant_params item {item!r}: expected a factor > 0")
        factors.append((name, factor))
    if not factors:
        return params
    return params.replace(**{name: getattr(params, name) * factor for name, factor in factors})


def main(args=None) -> None:
    run_node(PlantNode, "plant", args, prog="degwec-plant", summary=__doc__, params=PARAMS)


if __name__ == "__main__":
    main()
