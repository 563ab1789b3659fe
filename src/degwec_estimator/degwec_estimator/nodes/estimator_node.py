"""``estimator`` node: the state and excitation estimate from what the sensors measure.

Input: ``plant/measurements`` (trajectory_msgs/JointTrajectory, one message per sampling
period stamped t_k, one point per sensor sample: ``[theta, delta, u]``; the first message,
stamped t0 with its one point at 0 s, is the sample of the start).  For every period the node
runs :meth:`degwec_estimator.estimator.StateEstimator.period` and publishes
``estimator/state`` (JointState stamped t_(k+1): position = ``[theta, delta, z1, z2, z3, u,
d, valid]``, effort = their standard deviations; the first six in the layout of
``plant/state``), which the loop waits for, and then ``estimator/excitation`` (the excitation
estimate at each sample of the period, stamped t_k, positions ``[d, d_std]`` [N m]); on the
sample of the start it publishes the estimate of t0.  The offline loop (``degwec simulate
--estimator kf``) makes the same calls with the same samples, so a lockstep run equals it
bit for bit.

Faults: a message that cannot be read, holds a non-finite angle or input (a NaN velocity
means "not measured"), or is older than the last period processed is dropped with a
throttled warning and counted (``dropped_messages``, ``dropped_old``); a period whose
message was dropped or never came (a gap before a later one) is processed as a period
without samples (``missing_periods``), so the estimate goes on.  A diverged filter (the
innovation test of the core) is started again from the latest sample: the status says ERROR
with the reason until the estimate is valid again, and the MPC holds its fallback plan
meanwhile (``valid = 0``).  A node started in the middle of a run (a respawn) starts its
filter from the last sample of the first period it gets (the plant republishes the last
period to a new reader).

The input at the end of a period (``u_end``) is the one of the period's last sample; when
that sample was lost, the input of the last sample received (the first-order hold's
ramp is then not known).

Status: ``estimator/status`` every ``status_every`` periods and at every restart, and
``/diagnostics`` once a second: periods, samples, missing samples, updates, restarts and the
last restart's reason, the mean normalised innovation squared (NIS) over the divergence
window, dropped messages, and the wall time per period (``cost_ms`` and its median, p95 and
maximum over the run).
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_estimator.estimator import MODELS, EstimatorConfig, StateEstimator
from degwec_plant.params import N_STATE, load_params
from degwec_plant.sensors import Measurement, SensorConfig
from degwec_ros import topics as itf
from degwec_ros.diagnostics import NodeDiagnostics, system_hardware_id
from degwec_ros.messages import (
    ERROR,
    OK,
    MessageError,
    estimate_bytes,
    header_stamp_ns,
    parse_timed_trajectory_bytes,
    status_bytes,
    timed_trajectory_bytes,
)
from degwec_ros.node_main import run_node
from degwec_ros.params import FINAL_STEP, ParamSpec, check_change, declare_all
from degwec_ros.timegrid import (
    DEFAULT_STEP_S,
    NS_PER_S,
    OffGridError,
    nanoseconds_from_seconds,
    step_index,
)

__all__ = ["EstimatorNode", "main", "PARAMS"]

_CONFIG = EstimatorConfig()
_SENSORS = SensorConfig()

#: Longest wait after the start for the estimate's subscribers (``min_state_subscribers``)
#: [s].
READERS_WAIT_S = 10.0

PARAMS = (
    ParamSpec("topic_prefix", itf.DEFAULT_NAMESPACE, "namespace prefix of all topics",
              read_only=True),
    ParamSpec("step_s", DEFAULT_STEP_S, "MPC step = sampling period [s]", low=1e-3,
              high=60.0, read_only=True),
    ParamSpec("t0", 0.0, "sim time of step 0 [s]", read_only=True),
    ParamSpec("params_file", "", "model parameter YAML of the controller's model (empty = "
              "packaged parameters)", read_only=True),
    ParamSpec("model", _CONFIG.model, "excitation model of the filter: ho (bank of "
              "resonators) or rw (random walk)", choices=MODELS, read_only=True),
    ParamSpec("resonators", _CONFIG.resonators, "ho: number of resonators", low=1, high=64,
              read_only=True),
    ParamSpec("damping", _CONFIG.damping, "ho: relative damping of each resonator [-]",
              low=1e-9, read_only=True),
    ParamSpec("omega_low_rad_s", _CONFIG.omega_low_rad_s, "ho: lowest resonator frequency "
              "[rad/s]", low=1e-9, read_only=True),
    ParamSpec("omega_high_rad_s", _CONFIG.omega_high_rad_s, "ho: highest resonator frequency "
              "[rad/s] (above omega_low_rad_s)", low=1e-9, read_only=True),
    ParamSpec("design_Hs_m", _CONFIG.design_Hs_m, "ho: significant wave height of the design "
              "sea state [m]", low=1e-9, read_only=True),
    ParamSpec("design_Tp_s", _CONFIG.design_Tp_s, "ho: peak period of the design sea state "
              "[s]", low=1e-9, read_only=True),
    ParamSpec("rw_sigma", _CONFIG.rw_sigma, "rw: intensity of the random walk [1e5 N m / "
              "sqrt(s)]", low=1e-12, read_only=True),
    ParamSpec("flap_noise", _CONFIG.flap_noise, "intensity of an unmodelled torque on the "
              "flap [(1e5 N m)^2 s]", low=0.0, read_only=True),
    ParamSpec("divergence_window_s", _CONFIG.divergence_window_s, "window of the innovation "
              "test [s]", low=1e-6, read_only=True),
    ParamSpec("divergence_nis", _CONFIG.divergence_nis, "mean NIS per measured value over "
              "the window above which the filter has diverged and is started again",
              low=1e-9, read_only=True),
    ParamSpec("settle_s", _CONFIG.settle_s, "after a start or restart the estimate is not "
              "valid for this long [s]", low=0.0, read_only=True),
    ParamSpec("sensor_rate_hz", _SENSORS.rate_hz, "sampling rate of the sensors [Hz] (a "
              "whole number of samples per step)", low=1e-3, high=1e5, read_only=True),
    ParamSpec("angle_noise_deg", _SENSORS.angle_noise_deg, "standard deviation of the angle "
              "sensor's noise [deg] (the filter's measurement noise)", low=0.0,
              read_only=True),
    ParamSpec("velocity_noise_deg_s", _SENSORS.velocity_noise_deg_s, "standard deviation of "
              "the velocity sensor's noise [deg/s]; negative = no velocity sensor",
              read_only=True),
    ParamSpec("status_every", 20, "publish estimator/status every this many periods", low=1),
    FINAL_STEP,
    ParamSpec("min_state_subscribers", 0, "process measurements only once estimator/state "
              "has this many matched subscribers (the MPC, a wave node with the ar forecast, "
              "a monitor, a recorder; at most 10 s after the start): an estimate sent before "
              "discovery has matched a reader is lost for it", low=0, high=100,
              read_only=True),
)


class EstimatorNode(Node):
    """Measurements in, state and excitation estimates out (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("estimator", **kwargs)
        self._specs = declare_all(self, PARAMS)
        self._final_step = int(self.get_parameter("final_step").value)  # read-only
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        prefix = get("topic_prefix")
        self._step = float(get("step_s"))
        self._t0 = float(get("t0"))
        noise = float(get("velocity_noise_deg_s"))
        sensors = SensorConfig(rate_hz=float(get("sensor_rate_hz")),
                               angle_noise_deg=float(get("angle_noise_deg")),
                               velocity_noise_deg_s=noise if noise >= 0 else None)
        config = EstimatorConfig(**{name: get(name) for name in (
            "model", "resonators", "damping", "omega_low_rad_s", "omega_high_rad_s",
            "design_Hs_m", "design_Tp_s", "rw_sigma", "flap_noise", "divergence_window_s",
            "divergence_nis", "settle_s")})
        self._config = config
        self._estimator = StateEstimator(load_params(get("params_file") or None), config,
                                         sensors, self._step)
        self._m = self._estimator.per_step
        self._h_ns = [nanoseconds_from_seconds(self._step * (j + 1) / self._m)
                      for j in range(self._m)]
        self.add_on_set_parameters_callback(lambda ps: check_change(self._specs, ps))
        self._pub_state = self.create_publisher(
            JointState, itf.topic(prefix, itf.TOPIC_ESTIMATE), itf.STREAM)
        self._pub_excitation = self.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_ESTIMATED_EXCITATION), itf.STREAM)
        self._pub_status = self.create_publisher(
            DiagnosticArray, itf.topic(prefix, itf.TOPIC_ESTIMATOR_STATUS), itf.STATUS)
        self.create_subscription(JointTrajectory, itf.topic(prefix, itf.TOPIC_MEASUREMENTS),
                                 self._on_measurements, itf.STREAM, raw=True)
        self.counters = {"periods": 0, "messages_received": 0, "dropped_messages": 0,
                         "dropped_old": 0, "missing_periods": 0, "estimates_published": 0,
                         "restarts": 0}
        self._next_k: int | None = None  # the period the filter processes next
        self._costs_ms: list[float] = []
        self._restarted_at: float | None = None  # sim time of the last restart
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._min_readers = int(get("min_state_subscribers"))
        self._readers_deadline_ns = (self._steady.now().nanoseconds
                                     + nanoseconds_from_seconds(READERS_WAIT_S))
        self._held: list[bytes] = []  # measurements held back until the readers match
        if self._min_readers:
            self._readers_timer = self.create_timer(0.02, self._on_readers_tick,
                                                    clock=self._steady)
        self._diagnostics = NodeDiagnostics(
            self, "estimation", system_hardware_id(prefix), self._status_report,
            progress=lambda: self.counters["messages_received"], waiting_for="measurements")
        # A status at the start: a reader of estimator/status (transient local) that has it
        # knows that the status publisher has matched it.
        self._publish_status(nanoseconds_from_seconds(self._t0))
        self.get_logger().info(
            f"estimator ready: {config.label()}, sensors {sensors.label()}, "
            f"{self._m} samples per step of {self._step} s")

    # -- properties used by tests ----------------------------------------------------------
    @property
    def estimator(self) -> StateEstimator:
        return self._estimator

    # -- input -----------------------------------------------------------------------------
    def _readers_matched(self) -> bool:
        """True once estimator/state has ``min_state_subscribers`` (or the wait is over)."""
        if not self._min_readers:
            return True
        count = self._pub_state.get_subscription_count()
        if count >= self._min_readers or \
                self._steady.now().nanoseconds >= self._readers_deadline_ns:
            if count < self._min_readers:
                self.get_logger().warning(
                    f"estimating with {count} of {self._min_readers} expected estimate "
                    f"subscribers after {READERS_WAIT_S:g} s")
            self._min_readers = 0  # once: a reader that goes away later never holds it
            return True
        return False

    def _on_readers_tick(self) -> None:
        if self._readers_matched():
            held, self._held = self._held, []
            for data in held:
                self._handle(data)
            self._readers_timer.cancel()

    def _on_measurements(self, data: bytes) -> None:
        self.counters["messages_received"] += 1
        if self._held or not self._readers_matched():
            self._held.append(bytes(data))
            return
        self._handle(data)

    def _drop(self, counter: str, text: str) -> None:
        self.counters[counter] += 1
        self.get_logger().warning(f"dropped measurements: {text}", throttle_duration_sec=5.0)

    def _handle(self, data: bytes) -> None:
        try:
            k = step_index(header_stamp_ns(data, JointTrajectory), self._t0, self._step)
        except (MessageError, OffGridError) as exc:
            self._drop("dropped_messages", str(exc))
            return
        try:
            _stamp, times_ns, values = parse_timed_trajectory_bytes(
                data, itf.MEASUREMENT_JOINT_NAMES, nan_allowed=(1,))
        except MessageError as exc:
            # the period is known: it goes on without its samples (below)
            self._drop("dropped_messages", f"period k = {k}: {exc}")
            times_ns, values = None, None
        if times_ns is not None and len(times_ns) and times_ns[-1] > self._h_ns[-1] \
                + self._h_ns[0] // 2:
            self._drop("dropped_messages", f"period k = {k}: a sample "
                       f"{times_ns[-1] / NS_PER_S!r} s after the stamp, beyond the period")
            times_ns, values = None, None
        if self._next_k is None:
            # the sample of the start: stamped t0, its one point at 0 s (or unreadable)
            self._start(k, times_ns, values,
                        initial=k == 0 and (values is None or not np.any(times_ns)))
            return
        repeated_start = k == 0 and values is not None and len(times_ns) \
            and not np.any(times_ns)
        if k < self._next_k or repeated_start:
            self._drop("dropped_old", f"period k = {k} is older than the next one to "
                       f"process (k = {self._next_k})")
            return
        while self._next_k < k:  # a gap: the periods whose message never came
            self.counters["missing_periods"] += 1
            self.get_logger().warning(f"no measurements of period k = {self._next_k}: "
                                      "processed without samples", throttle_duration_sec=5.0)
            self._period(self._next_k, [])
        if values is None:
            self.counters["missing_periods"] += 1
        self._period(k, self._samples(times_ns, values))

    def _samples(self, times_ns, values) -> list[Measurement]:
        """The messages' points as measurements at the filter's own time of the period's
        start plus their offsets (the filter places them on its sample slots)."""
        if values is None:
            return []
        t_start = self._estimator.t
        return [Measurement(t_start + int(dt) / NS_PER_S, float(v[0]), float(v[1]),
                            float(v[2])) for dt, v in zip(times_ns, values, strict=True)]

    # -- the filter ------------------------------------------------------------------------
    def _start(self, k: int, times_ns, values, initial: bool) -> None:
        """Start the filter: from the sample of the start (t0), or in the middle of a run
        from the last sample of period k (at t_(k+1)) if it is at the period's end."""
        first = None
        if initial:
            t = self._t0
            if values is not None and len(values):
                first = Measurement(t, float(values[0, 0]), float(values[0, 1]),
                                    float(values[0, 2]))
            self._next_k = 0
        else:
            k_start = k + 1
            t = self._t0 + k_start * self._step
            if values is not None and len(values) \
                    and abs(int(times_ns[-1]) - self._h_ns[-1]) <= self._h_ns[0] // 2:
                first = Measurement(t, float(values[-1, 0]), float(values[-1, 1]),
                                    float(values[-1, 2]))
            self._next_k = k_start
            self.get_logger().info(f"starting in the middle of the run, at t = {t} s "
                                   f"(step {k_start})")
        estimate = self._estimator.start(t, first, first.u if first is not None else 0.0)
        self._publish_estimate(self._next_k, estimate)

    def _period(self, k: int, samples: list[Measurement]) -> None:
        estimator = self._estimator
        u_end = samples[-1].u if samples else estimator.u
        restarts = estimator.counters["restarts"]
        began = time.perf_counter()
        estimate = estimator.period(k, samples, u_end)
        self._costs_ms.append((time.perf_counter() - began) * 1e3)
        self._next_k = k + 1
        self.counters["periods"] += 1
        # The estimate first: the MPC (and the AR forecast) wait for it; the excitation at
        # the sensor rate only informs (the recording, the monitor's score).
        self._publish_estimate(k + 1, estimate)
        history = estimator.history[:, -self._m:]
        stamp_ns = nanoseconds_from_seconds(self._t0 + k * self._step)
        if self.context.ok():
            self._pub_excitation.publish(timed_trajectory_bytes(
                stamp_ns, itf.ESTIMATED_EXCITATION_JOINT_NAMES, self._h_ns,
                np.column_stack([history[1], np.sqrt(np.maximum(history[2], 0.0))])))
        restarted = estimator.counters["restarts"] > restarts
        if restarted:
            self.counters["restarts"] = estimator.counters["restarts"]
            self._restarted_at = estimate.t
            self.get_logger().error(f"filter restarted: {estimator.last_restart}",
                                    throttle_duration_sec=5.0)
        if restarted or (k + 1) % int(self.get_parameter("status_every").value) == 0 \
                or k + 1 == self._final_step:
            self._publish_status(nanoseconds_from_seconds(self._t0 + (k + 1) * self._step))

    def _publish_estimate(self, k: int, estimate) -> None:
        """``estimator/state`` of instant k."""
        if not self.context.ok():
            return
        values = [*estimate.x[:N_STATE], self._estimator.u, estimate.d,
                  1.0 if estimate.valid else 0.0]
        stds = [*estimate.x_std[:N_STATE], 0.0, estimate.d_std, 0.0]
        self._pub_state.publish(estimate_bytes(
            nanoseconds_from_seconds(self._t0 + k * self._step), values, stds))
        self.counters["estimates_published"] += 1

    # -- status ----------------------------------------------------------------------------
    def _status_report(self):
        estimator = self._estimator
        estimate = estimator.estimate
        costs = np.asarray(self._costs_ms)
        values: dict[str, object] = dict(self.counters)
        values.update({
            "model": self._config.model,
            "step_index": self._next_k if self._next_k is not None else 0,
            "samples": estimator.counters["samples"],
            "missing_samples": estimator.counters["missing"],
            "updates": estimator.counters["updates"],
            "mean_nis": estimator.mean_nis,
            "last_restart": estimator.last_restart or "none",
            "cost_ms": float(costs[-1]) if costs.size else math.nan,
            "cost_ms_median": float(np.median(costs)) if costs.size else math.nan,
            "cost_ms_p95": float(np.percentile(costs, 95)) if costs.size else math.nan,
            "cost_ms_max": float(costs.max()) if costs.size else math.nan})
        if estimate is None:
            return OK, "waiting for the first measurements", values
        values.update({"t_s": estimate.t, "valid": estimate.valid, "d_Nm": estimate.d,
                       "d_std_Nm": estimate.d_std})
        if self._restarted_at is not None and not estimate.valid:
            return ERROR, f"diverged and restarted: {estimator.last_restart}", values
        if not estimate.valid:
            return OK, "settling", values
        return OK, "running", values

    def _publish_status(self, stamp_ns: int) -> None:
        if not self.context.ok():
            return
        self._pub_status.publish(status_bytes(stamp_ns, self._diagnostics.name,
                                              self._diagnostics.hardware_id,
                                              *self._status_report()))


def main(args=None) -> None:
    run_node(EstimatorNode, "estimator", args, prog="degwec-estimator", summary=__doc__,
             params=PARAMS)


if __name__ == "__main__":
    main()
