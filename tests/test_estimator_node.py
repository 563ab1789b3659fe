"""In-process tests of the system running from measurements (own Context + executor per test).

The plant's sensors, the estimator node and the MPC and wave nodes reading the estimates
must give exactly the offline loop's ``--estimator kf`` result; the estimator node drops bad
measurement messages (counted), processes a missing period without samples, and reports a
diverged filter as ERROR and starts it again.
"""

from __future__ import annotations

import itertools
import math
import os

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_estimator.estimator import StateEstimator
from degwec_estimator.nodes.estimator_node import EstimatorNode
from degwec_mpc.nodes.mpc_node import MpcNode
from degwec_plant.nodes.plant_node import PlantNode, plant_model_from
from degwec_plant.nodes.wave_node import ReceivedExcitation, WaveNode
from degwec_plant.params import default_params
from degwec_plant.sensors import SensorConfig
from degwec_plant.wave_spec import WaveSpec
from degwec_ros import topics as itf
from degwec_ros.cdr import read_timed_trajectory, read_values_with_std
from degwec_ros.messages import (
    ERROR,
    MessageError,
    estimate_bytes,
    parse_estimate_bytes,
    parse_timed_trajectory_bytes,
    status_values,
    timed_trajectory_bytes,
)
from degwec_ros.timegrid import nanoseconds_from_seconds
from degwec_system.closed_loop import run_closed_loop
from degwec_system.monitor import RunMonitor
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

pytestmark = pytest.mark.ros

HORIZON_S = 10.0
STEP_S = 0.5
_SYSTEMS = itertools.count()


def _params(**values) -> list[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


def _prefix() -> str:
    return f"/te_{os.getpid()}_{next(_SYSTEMS)}"


def _sensor_params(scenario: Scenario) -> dict:
    noise = scenario.velocity_noise_deg_s
    return {"sensor_rate_hz": scenario.sensor_rate_hz,
            "angle_noise_deg": scenario.angle_noise_deg,
            "velocity_noise_deg_s": -1.0 if noise is None else noise}


def _system(context, executor, scenario: Scenario, wave_extra=None):
    """Plant with sensors, estimator, wave, MPC, supervisor and a monitor for ``scenario``."""
    prefix = _prefix()
    ar = scenario.wave.forecast == "ar"
    sea = {"wave_seed": scenario.wave.seed, "wave_record": scenario.wave.record,
           "wave_column": scenario.wave.column, "topic_prefix": prefix}
    plant = PlantNode(context=context, parameter_overrides=_params(
        duration_s=scenario.duration_s, plant_mode=scenario.plant, step_s=scenario.step_s,
        substeps=scenario.substeps, sensors=True, sensor_seed=scenario.wave.seed,
        plant_params=",".join(f"{n}={f!r}" for n, f in scenario.plant_params),
        min_state_subscribers=2, min_costs_subscribers=2, min_clock_subscribers=3,
        min_status_subscribers=1, min_measurements_subscribers=1,
        **_sensor_params(scenario), **sea))
    estimator = EstimatorNode(context=context, parameter_overrides=_params(
        step_s=scenario.step_s, model=scenario.estimator_model, topic_prefix=prefix,
        min_state_subscribers=2 + int(ar), status_every=10, **_sensor_params(scenario)))
    wave = WaveNode(context=context, parameter_overrides=_params(
        horizon_s=scenario.horizon_s, step_s=scenario.step_s, use_sim_time=True,
        state_topic=itf.TOPIC_ESTIMATE if ar else itf.TOPIC_STATE, **sea,
        **(wave_extra or {})))
    mpc = MpcNode(context=context, parameter_overrides=_params(
        horizon_s=scenario.horizon_s, step_s=scenario.step_s, use_sim_time=True,
        state_topic=itf.TOPIC_ESTIMATE, topic_prefix=prefix))
    weight = WeightCtrlNode(context=context, parameter_overrides=_params(
        initial_index=max(scenario.index, 1), adaptive=scenario.adaptive,
        step_s=scenario.step_s, fixed_w2=scenario.w2 if scenario.index == 0 else -1.0,
        use_sim_time=True, topic_prefix=prefix))
    monitor = RunMonitor(prefix, 0.0, scenario.step_s, context=context, estimation=True)
    nodes = {"plant": plant, "estimator": estimator, "wave": wave, "mpc": mpc,
             "weight_ctrl": weight, "monitor": monitor}
    for node in nodes.values():
        executor.add_node(node)
    return nodes


def _run(nodes, executor, timeout_s=180.0):
    assert spin_until(executor, lambda: nodes["plant"].finished, timeout_s)
    n = nodes["plant"].step_count
    spin_until(executor, lambda: nodes["monitor"].completed_steps() >= n, 5.0)
    return nodes["monitor"].rows()


def _same_trace(rows, offline) -> None:
    assert len(rows) == len(offline.rows)
    for got, want in zip(rows, offline.rows, strict=True):
        assert (got.u_kV2, got.theta_rad, got.delta_rad_s, got.J1_MJ, got.J2,
                got.solver_status, got.fallback) == \
            (want.u_kV2, want.theta_rad, want.delta_rad_s, want.J1_MJ, want.J2,
             want.solver_status, want.fallback)


def test_loop_from_measurements_through_the_nodes_equals_the_offline_loop(ros_context,
                                                                           executor):
    # 12 s: the estimate settles for 5 s (the MPC holds its fallback plan), then it solves
    scenario = Scenario(duration_s=12.0, horizon_s=HORIZON_S, estimator="kf",
                        plant_params=(("capacitance_C0", 1.1),))
    nodes = _system(ros_context, executor, scenario)
    rows = _run(nodes, executor)
    offline = run_closed_loop(scenario)
    _same_trace(rows, offline)
    statuses = [r.solver_status for r in rows]
    assert statuses[0] == "Estimate_Invalid" and statuses[-1] != "Estimate_Invalid"
    counters = nodes["estimator"].counters
    assert counters["periods"] == scenario.n_steps and counters["dropped_messages"] == 0
    assert nodes["mpc"].counters["estimate_invalid"] == statuses.count("Estimate_Invalid")
    # the monitor has every period's estimates; the plant's samples are all in
    monitor = nodes["monitor"]
    assert spin_until(executor, lambda: len(monitor.estimates) == scenario.n_steps + 1, 5.0)
    assert sorted(monitor.estimates) == list(range(scenario.n_steps + 1))
    assert sorted(monitor.excitation) == list(range(scenario.n_steps))


def test_ar_loop_on_estimates_through_the_nodes_equals_the_offline_loop(ros_context,
                                                                        executor):
    # order 4 with a 10 s refit: fitted on the estimated excitation from 10 s on
    wave = WaveSpec(forecast="ar", ar_order=4, ar_refit_interval_s=10.0, ar_window_s=30.0)
    scenario = Scenario(duration_s=25.0, horizon_s=HORIZON_S, estimator="kf", wave=wave,
                        estimator_model="rw")
    nodes = _system(ros_context, executor, scenario, wave_extra={
        "forecast": "ar", "ar_order": 4, "ar_refit_interval_s": 10.0, "ar_window_s": 30.0})
    rows = _run(nodes, executor)
    offline = run_closed_loop(scenario)
    _same_trace(rows, offline)
    assert nodes["wave"].counters["states_received"] >= scenario.n_steps


def _injector(context, executor, prefix):
    node = Node("measurement_injector", context=context)
    executor.add_node(node)
    pub = node.create_publisher(JointTrajectory, itf.topic(prefix, itf.TOPIC_MEASUREMENTS),
                                itf.STREAM)
    estimates, statuses = [], []
    node.create_subscription(JointState, itf.topic(prefix, itf.TOPIC_ESTIMATE),
                             estimates.append, itf.STREAM, raw=True)
    node.create_subscription(DiagnosticArray, itf.topic(prefix, itf.TOPIC_ESTIMATOR_STATUS),
                             statuses.append, itf.STATUS)
    return node, pub, estimates, statuses


def _period_bytes(k: int, values, per_step: int = 10, stamp_s: float | None = None) -> bytes:
    """Measurements of period k: ``values`` rows [theta, delta, u] at the sample slots."""
    stamp_ns = nanoseconds_from_seconds(k * STEP_S if stamp_s is None else stamp_s)
    times = [nanoseconds_from_seconds(STEP_S * (j + 1) / per_step) for j in range(len(values))]
    return timed_trajectory_bytes(stamp_ns, itf.MEASUREMENT_JOINT_NAMES, times,
                                  np.asarray(values, dtype=float))


def test_estimator_node_drops_bad_messages_and_processes_a_gap(ros_context, executor):
    prefix = _prefix()
    estimator = EstimatorNode(context=ros_context, parameter_overrides=_params(
        topic_prefix=prefix, status_every=1))
    executor.add_node(estimator)
    _node, pub, estimates, _statuses = _injector(ros_context, executor, prefix)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                      and len(_node.get_publishers_info_by_topic(
                          itf.topic(prefix, itf.TOPIC_ESTIMATE))) > 0, 10.0)
    spin_until(executor, lambda: False, 0.3)
    rest = [[0.0, 0.0, 0.0]] * 10
    # the start: one sample at t0
    pub.publish(timed_trajectory_bytes(0, itf.MEASUREMENT_JOINT_NAMES, [0], [[0.0, 0.0, 0.0]]))
    pub.publish(_period_bytes(0, rest))
    assert spin_until(executor, lambda: len(estimates) == 2, 10.0)
    counters = estimator.counters
    # malformed bytes, a NaN angle (its period goes on without samples), an old period
    pub.publish(b"\x00\x01\x00\x00garbage")
    nan = [list(r) for r in rest]
    nan[3][0] = math.nan
    pub.publish(_period_bytes(1, nan))
    assert spin_until(executor, lambda: len(estimates) == 3, 10.0), counters
    pub.publish(_period_bytes(0, rest))
    assert spin_until(executor, lambda: counters["dropped_old"] == 1, 10.0), counters
    assert counters["dropped_messages"] == 2 and counters["missing_periods"] == 1
    # a NaN velocity means "not measured": accepted
    no_velocity = [[0.0, math.nan, 0.0]] * 10
    # a gap: period 3 comes after period 2's message was lost
    pub.publish(_period_bytes(3, no_velocity))
    assert spin_until(executor, lambda: len(estimates) == 5, 10.0), counters
    assert counters["missing_periods"] == 2 and counters["periods"] == 4
    stamps = [parse_estimate_bytes(bytes(d))[0] for d in estimates]
    assert stamps == [nanoseconds_from_seconds(k * STEP_S) for k in range(5)]
    # the samples of k = 1 (its message dropped) and k = 2 (never came) are missing
    assert estimator.estimator.counters["missing"] == 20


def test_a_diverged_filter_is_reported_as_error_and_started_again(ros_context, executor):
    prefix = _prefix()
    estimator = EstimatorNode(context=ros_context, parameter_overrides=_params(
        topic_prefix=prefix, status_every=1000))
    executor.add_node(estimator)
    node, pub, estimates, statuses = _injector(ros_context, executor, prefix)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                      and len(node.get_publishers_info_by_topic(
                          itf.topic(prefix, itf.TOPIC_ESTIMATE))) > 0, 10.0)
    spin_until(executor, lambda: False, 0.3)
    pub.publish(timed_trajectory_bytes(0, itf.MEASUREMENT_JOINT_NAMES, [0], [[0.0, 0.0, 0.0]]))
    # the flap at rest, then the angle jumps by a radian: no torque of the model does that
    for k in range(3):
        pub.publish(_period_bytes(k, [[0.0, 0.0, 0.0]] * 10))
    pub.publish(_period_bytes(3, [[1.0, 0.0, 0.0]] * 10))
    assert spin_until(executor, lambda: estimator.counters["restarts"] == 1, 10.0), \
        estimator.counters
    assert spin_until(executor, lambda: any(s.status[0].level == ERROR
                                            for s in statuses), 10.0)
    error = next(s.status[0] for s in statuses if s.status[0].level == ERROR)
    assert error.message.startswith("diverged and restarted: diverged at t = 2 s")
    values = status_values(next(s for s in statuses if s.status[0] is error))
    assert values["restarts"] == "1" and values["valid"] == "false"
    assert spin_until(executor, lambda: len(estimates) == 5, 10.0)
    _stamp, last, _std = parse_estimate_bytes(bytes(estimates[-1]))
    assert last[-1] == 0.0  # not valid while it settles: the MPC holds its fallback plan
    assert last[0] == 1.0  # started again from the latest sample


def test_estimate_and_measurement_bytes_are_standard_messages():
    values = [0.1, 0.2, 3.0, 4.0, 5.0, 6.0, 7e5, 1.0]
    stds = [0.01, 0.02, 0.3, 0.4, 0.5, 0.0, 1e4, 0.0]
    data = estimate_bytes(2_500_000_000, values, stds)
    msg = deserialize_message(data, JointState)
    assert list(msg.name) == list(itf.ESTIMATE_JOINT_NAMES)
    assert list(msg.position) == values and list(msg.effort) == stds and not msg.velocity
    assert msg.header.stamp.sec == 2 and msg.header.stamp.nanosec == 500_000_000
    # the middleware's bytes are read by the fast path too; another layout by the classes
    assert read_values_with_std(serialize_message(msg), itf.ESTIMATE_JOINT_NAMES) is not None
    msg.header.frame_id = "x"
    assert parse_estimate_bytes(serialize_message(msg))[1].tolist() == values
    msg.position[7] = 0.5
    with pytest.raises(MessageError, match="valid"):
        parse_estimate_bytes(serialize_message(msg))
    samples = [[0.1, math.nan, 10.0], [0.2, math.nan, 20.0]]
    data = timed_trajectory_bytes(1_000_000_000, itf.MEASUREMENT_JOINT_NAMES,
                                  [50_000_000, 150_000_000], samples)
    traj = deserialize_message(data, JointTrajectory)
    assert [p.time_from_start.nanosec for p in traj.points] == [50_000_000, 150_000_000]
    assert read_timed_trajectory(serialize_message(traj), itf.MEASUREMENT_JOINT_NAMES,
                                 "positions") is not None
    stamp, times, got = parse_timed_trajectory_bytes(data, itf.MEASUREMENT_JOINT_NAMES,
                                                     nan_allowed=(1,))
    assert stamp == 1_000_000_000 and times.tolist() == [50_000_000, 150_000_000]
    assert np.array_equal(got, samples, equal_nan=True)
    with pytest.raises(MessageError, match="non-finite"):
        parse_timed_trajectory_bytes(data, itf.MEASUREMENT_JOINT_NAMES)
    traj.points[1].time_from_start.nanosec = 10_000_000
    with pytest.raises(MessageError, match="increasing"):
        parse_timed_trajectory_bytes(serialize_message(traj), itf.MEASUREMENT_JOINT_NAMES,
                                     nan_allowed=(1,))


def test_received_excitation_returns_the_received_values_at_their_instants():
    received = ReceivedExcitation(t0=100.1, step_s=0.5)
    assert received.excitation(np.array([100.1])).tolist() == [0.0]
    for k, d in enumerate([1.0, 2.0, 4.0]):
        received.add(k, d)
    received.add(1, 99.0)  # a repeated instant keeps its value
    t = 100.1 + np.arange(3) * 0.5
    assert received.excitation(t).tolist() == [1.0, 2.0, 4.0]
    assert received.excitation(t - 1e-12).tolist() == [1.0, 2.0, 4.0]
    assert received.excitation(np.array([100.1 + 0.75]))[0] == pytest.approx(3.0)
    assert received.t_end == 100.1 + 2 * 0.5


def test_plant_params_text_scales_the_model_as_the_scenario_does():
    params = default_params()
    scenario = Scenario(estimator="kf", plant_params=(("capacitance_C0", 1.1),
                                                      ("inertia", 0.9)))
    assert plant_model_from(params, "capacitance_C0=1.1, inertia=0.9").as_dict() == \
        scenario.plant_model(params).as_dict()
    assert plant_model_from(params, "") is params
    for bad in ("C0=1.1", "inertia=-1", "inertia", "inertia=x"):
        with pytest.raises(ValueError, match="plant_params"):
            plant_model_from(params, bad)


def test_estimator_node_defaults_are_the_core_settings():
    from degwec_estimator.estimator import EstimatorConfig
    from degwec_estimator.nodes.estimator_node import PARAMS

    defaults = {p.name: p.default for p in PARAMS}
    config, sensors = EstimatorConfig(), SensorConfig()
    for name in ("model", "resonators", "damping", "settle_s", "divergence_nis"):
        assert defaults[name] == getattr(config, name)
    assert defaults["sensor_rate_hz"] == sensors.rate_hz
    assert defaults["velocity_noise_deg_s"] == sensors.velocity_noise_deg_s
    assert StateEstimator  # the node runs the core's estimator
