"""In-process integration tests of the node system (own Context + executor per test).

The closed loop through the nodes must give exactly the offline loop's result; weight
changes must reach the MPC; parameter services and the graph must answer as the ``ros2`` CLI
expects; bad input is dropped with a counted warning and never crashes a node.
"""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import numpy as np
import pytest
from helpers import spin_until
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_mpc.nodes.mpc_node import MpcNode
from degwec_mpc.solution import SOLVER_SUCCESS
from degwec_plant.forecast_skill import SkillTracker
from degwec_plant.nodes.plant_node import PlantNode
from degwec_plant.nodes.wave_node import WaveNode, skill_values
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec, make_forecaster, make_wave_source
from degwec_ros import topics as itf
from degwec_ros.messages import named_values_msg, stamp_from_seconds, trajectory_msg
from degwec_system.closed_loop import run_closed_loop
from degwec_system.monitor import RunMonitor
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

pytestmark = pytest.mark.ros

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"
HORIZON_S = 10.0
STEP_S = 0.5


def _params(**values) -> list[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


_SYSTEMS = itertools.count()


def _prefix() -> str:
    """A topic prefix of its own for every system: neither concurrent test runs nor the
    lingering graph entries of an earlier test's nodes share its topics."""
    return f"/tn_{os.getpid()}_{next(_SYSTEMS)}"


def _system(context, executor, scenario: Scenario, namespace: str = "", wave_extra=None,
            **plant_extra):
    """The four nodes plus a monitor, configured for ``scenario``, added to ``executor``.

    ``namespace``: a node namespace of their own (node names such as ``/plant`` may still be
    in the graph from the processes of earlier tests on this domain)."""
    PREFIX = _prefix()  # noqa: N806
    ns = {"namespace": namespace} if namespace else {}
    sea = {"wave_seed": scenario.wave.seed, "wave_record": scenario.wave.record,
           "wave_column": scenario.wave.column, "topic_prefix": PREFIX}
    plant = PlantNode(context=context, **ns, parameter_overrides=_params(
        duration_s=scenario.duration_s, plant_mode=scenario.plant, step_s=scenario.step_s,
        min_state_subscribers=3, min_costs_subscribers=2, min_clock_subscribers=3,
        min_status_subscribers=1, **sea, **plant_extra))
    wave = WaveNode(context=context, **ns, parameter_overrides=_params(
        horizon_s=scenario.horizon_s, step_s=scenario.step_s, use_sim_time=True, **sea,
        **(wave_extra or {})))
    mpc = MpcNode(context=context, **ns, parameter_overrides=_params(
        horizon_s=scenario.horizon_s, step_s=scenario.step_s, use_sim_time=True,
        topic_prefix=PREFIX))
    weight = WeightCtrlNode(context=context, **ns, parameter_overrides=_params(
        initial_index=max(scenario.index, 1), adaptive=scenario.adaptive,
        eval_interval_steps=scenario.eval_interval_steps, step_s=scenario.step_s,
        damage_target=scenario.damage_target, target_time_s=scenario.target_time_s,
        fixed_w2=scenario.w2 if scenario.index == 0 else -1.0, use_sim_time=True,
        topic_prefix=PREFIX))
    monitor = RunMonitor(PREFIX, 0.0, scenario.step_s, context=context)
    nodes = {"plant": plant, "wave": wave, "mpc": mpc, "weight_ctrl": weight,
             "monitor": monitor}
    for node in nodes.values():
        executor.add_node(node)
    return nodes


def _run(nodes, executor, timeout_s=120.0):
    assert spin_until(executor, lambda: nodes["plant"].finished, timeout_s)
    # let the last messages reach the monitor
    n = nodes["plant"].step_count
    spin_until(executor, lambda: nodes["monitor"].completed_steps() >= n, 5.0)
    return nodes["monitor"].rows()


def test_closed_loop_through_the_nodes_equals_the_offline_loop(ros_context, executor):
    scenario = Scenario(duration_s=15.0, horizon_s=HORIZON_S, plant="nominal", w2=0.4)
    rows = _run(_system(ros_context, executor, scenario), executor)
    offline = run_closed_loop(scenario)
    assert len(rows) == scenario.n_steps
    np.testing.assert_array_equal([r.u_kV2 for r in rows], offline.applied_inputs)
    assert rows[-1].J1_MJ == offline.summary["J1_MJ"]
    assert rows[-1].J2 == offline.summary["J2"]
    assert all(r.w2 == 0.4 and r.solver_status in SOLVER_SUCCESS for r in rows)


def test_ar_forecast_loop_through_the_nodes_equals_the_offline_loop_and_reports_skill(
        ros_context, executor):
    # Order 8 is fitted from the refit at 20 s on (12 s of history needed): the forecasts of
    # the last 20 s come from the model, and those from 10 s on are scored.
    wave = WaveSpec(record=str(EXCERPT), column="seed_4_Nm", forecast="ar", ar_order=8,
                    ar_refit_interval_s=10.0)
    scenario = Scenario(duration_s=40.0, horizon_s=HORIZON_S, plant="nominal", wave=wave)
    nodes = _system(ros_context, executor, scenario, wave_extra={
        "forecast": "ar", "ar_order": 8, "ar_refit_interval_s": 10.0, "status_every": 7})
    rows = _run(nodes, executor)
    offline = run_closed_loop(scenario)
    np.testing.assert_array_equal([r.u_kV2 for r in rows], offline.applied_inputs)
    assert rows[-1].J1_MJ == offline.summary["J1_MJ"]
    monitor = nodes["monitor"]
    last = scenario.n_steps - scenario.n_steps % 7  # the last instant with a status
    assert spin_until(executor, lambda: monitor.status_step.get("wave") == last, 10.0)
    status = monitor.node_status["wave"]
    # The skill of the forecasts published up to that instant, as the offline loop scores
    # the forecasts it gives the MPC.
    forecaster = make_forecaster(wave, make_wave_source(wave, default_params()), t_start_s=0.0)
    tracker = SkillTracker(STEP_S, 20, band_edges_s=(0.0, 5.0, 10.0))
    for k in range(last + 1):
        tracker.update(k * STEP_S, forecaster.forecast(k * STEP_S, STEP_S, 20))
    assert status["forecast"] == "ar"
    assert status["forecasts_scored"] == str(tracker.n_scored) == str(last + 1 - 20)
    assert {key: status[key] for key in status if key.startswith("skill_")} == \
        skill_values(tracker)
    # a fitted model's skill (the warm-up forecast [d(t_k), 0, ...] scores about 0.05)
    assert 0.2 < float(status["skill_0-5s"]) < 1.0
    # no publish-ahead: one forecast per instant (the first one perhaps twice, on a
    # resend), the final instant's too once the wave node has taken its state (the plant
    # may finish before that)
    wave_node = nodes["wave"]
    assert spin_until(executor, lambda: wave_node.counters["forecasts_published"]
                      > scenario.n_steps, 10.0)
    assert wave_node.counters["forecasts_published"] in (scenario.n_steps + 1,
                                                         scenario.n_steps + 2)


def test_scheduled_sea_through_the_nodes_equals_the_offline_loop_and_reports_its_state(
        ros_context, executor, tmp_path):
    schedule = tmp_path / "sea.csv"
    schedule.write_text("t_s,Hs_m,Tp_s\n5,0.3,10\n25,0.5,13\n")
    wave = WaveSpec(seed=2, sea_schedule=str(schedule))
    # 20 s, the last status at instant 36 (18 s): on the ramp of the schedule
    scenario = Scenario(duration_s=20.0, horizon_s=HORIZON_S, plant="nominal", wave=wave)
    nodes = _system(ros_context, executor, scenario, sea_schedule=str(schedule),
                    wave_extra={"sea_schedule": str(schedule), "status_every": 9})
    rows = _run(nodes, executor)
    offline = run_closed_loop(scenario)
    np.testing.assert_array_equal([r.u_kV2 for r in rows], offline.applied_inputs)
    assert rows[-1].J2 == offline.summary["J2"]
    monitor = nodes["monitor"]
    last = scenario.n_steps - scenario.n_steps % 9
    assert spin_until(executor, lambda: monitor.status_step.get("wave") == last, 10.0)
    status = monitor.node_status["wave"]
    assert 0.3 < float(status["Hs_m"]) < 0.5
    hs, tp = make_wave_source(wave, default_params()).sea_state(last * STEP_S)
    assert (float(status["Hs_m"]), float(status["Tp_s"])) == pytest.approx((hs, tp),
                                                                          rel=1e-5)
    assert status["sea"] == "bretschneider seed 2, schedule sea.csv"


def test_skill_status_says_n_a_until_a_forecast_is_scored():
    tracker = SkillTracker(STEP_S, 4, band_edges_s=(0.0, 1.0, 2.0))
    assert skill_values(tracker) == {"skill_0-1s": "n/a", "skill_1-2s": "n/a"}
    for k in range(5):
        tracker.update(k * STEP_S, np.full(5, float(k + 1)))
    assert skill_values(tracker)["skill_0-1s"] != "n/a"


def test_adaptive_weights_reach_the_mpc_and_match_the_offline_index_history(
        ros_context, executor):
    # Seed 4 damages the DEG from about 35 s on; a small budget and frequent evaluations
    # then force index decreases (15 -> 14 -> 13) within 50 s.
    scenario = Scenario(duration_s=50.0, horizon_s=20.0, plant="nominal", index=15,
                        adaptive=True, damage_target=1e-3, target_time_s=100.0,
                        eval_every_s=2.5, wave=WaveSpec(record=str(EXCERPT),
                                                        column="seed_4_Nm"))
    nodes = _system(ros_context, executor, scenario)
    rows = _run(nodes, executor)
    offline = run_closed_loop(scenario)
    history = [r.weight_index for r in rows]
    np.testing.assert_array_equal(history, offline.index_history)
    assert len(set(history)) > 1, "the scenario should change the index"
    # The MPC solved every step with the weights of the index the supervisor chose.
    pairs = {r.weight_index: r.w2 for r in offline.rows}
    assert all(math.isclose(r.w2, pairs[r.weight_index]) for r in rows)
    np.testing.assert_array_equal([r.u_kV2 for r in rows], offline.applied_inputs)


def test_graph_shows_nodes_topics_and_types_as_ros2_cli_would(ros_context, executor):
    scenario = Scenario(duration_s=1.0, horizon_s=HORIZON_S, plant="nominal")
    nodes = _system(ros_context, executor, scenario)
    probe = nodes["monitor"]
    PREFIX = probe.prefix  # noqa: N806
    expected = {
        f"{PREFIX}/plant/state": "sensor_msgs/msg/JointState",
        f"{PREFIX}/plant/costs": "sensor_msgs/msg/JointState",
        f"{PREFIX}/plant/joint_states": "sensor_msgs/msg/JointState",
        f"{PREFIX}/plant/status": "diagnostic_msgs/msg/DiagnosticArray",
        f"{PREFIX}/wave/forecast": "trajectory_msgs/msg/JointTrajectory",
        f"{PREFIX}/wave/excitation": "geometry_msgs/msg/WrenchStamped",
        f"{PREFIX}/mpc/plan": "trajectory_msgs/msg/JointTrajectory",
        f"{PREFIX}/mpc/prediction": "trajectory_msgs/msg/JointTrajectory",
        f"{PREFIX}/mpc/status": "diagnostic_msgs/msg/DiagnosticArray",
        f"{PREFIX}/weight_ctrl/weights": "sensor_msgs/msg/JointState",
        f"{PREFIX}/weight_ctrl/index": "std_msgs/msg/Int32",
        "/clock": "rosgraph_msgs/msg/Clock",
    }

    def graph_complete() -> bool:
        topics = dict(probe.get_topic_names_and_types())
        return all(topics.get(name) == [msg_type] for name, msg_type in expected.items())

    assert spin_until(executor, graph_complete, 10.0)
    names = {name for name, _ in probe.get_node_names_and_namespaces()}
    assert {"plant", "wave", "mpc", "weight_ctrl"} <= names
    # ros2 topic info -v: who publishes, with which QoS.
    weights = probe.get_publishers_info_by_topic(f"{PREFIX}/weight_ctrl/weights")
    assert [info.node_name for info in weights] == ["weight_ctrl"]
    assert weights[0].qos_profile.durability == itf.LATCHED.durability
    plan_subs = {i.node_name for i in probe.get_subscriptions_info_by_topic(f"{PREFIX}/mpc/plan")}
    assert "plant" in plan_subs


def test_parameter_services_answer_as_ros2_param_expects(ros_context, executor):
    scenario = Scenario(duration_s=1.0, horizon_s=HORIZON_S, plant="nominal")
    namespace = f"/param_test_{os.getpid()}"
    nodes = _system(ros_context, executor, scenario, namespace=namespace)
    client_node = nodes["monitor"]
    for target, good, bad, read_only in (
            ("plant", ("plan_timeout_s", 5.0), ("plan_timeout_s", -1.0), ("step_s", 1.0)),
            ("mpc", ("default_w2", 0.3), ("default_w2", 1.5), ("horizon_s", 30.0)),
            ("wave", ("status_every", 5), ("status_every", 0), ("horizon_s", 30.0))):
        client = AsyncParameterClient(client_node, f"{namespace}/{target}")
        assert spin_until(executor, lambda c=client: c.services_are_ready(), 10.0)
        future = client.list_parameters()
        assert spin_until(executor, future.done, 10.0)
        listed = set(future.result().result.names)
        assert {good[0], read_only[0], "use_sim_time"} <= listed
        future = client.describe_parameters([good[0], read_only[0]])
        assert spin_until(executor, future.done, 10.0)
        descriptors = future.result().descriptors
        assert descriptors[0].description and not descriptors[0].read_only
        assert descriptors[1].read_only
        ranges = list(descriptors[0].floating_point_range) + list(descriptors[0].integer_range)
        assert ranges, f"{target}.{good[0]} should advertise its range"
        for (name, value), ok in ((good, True), (bad, False), (read_only, False)):
            future = client.set_parameters([Parameter(name, value=value)])
            assert spin_until(executor, future.done, 10.0)
            result = future.result().results[0]
            assert result.successful is ok, (target, name, value, result.reason)
            if not ok:
                assert result.reason
        future = client.get_parameters([good[0], bad[0]])
        assert spin_until(executor, future.done, 10.0)
        value = future.result().values[0]
        current = value.double_value if value.type == ParameterType.PARAMETER_DOUBLE \
            else value.integer_value
        assert current == good[1], "a refused change must keep the previous value"


class _Injector:
    """Publishes hand-made messages on the MPC's inputs."""

    def __init__(self, node, prefix="/degwec"):
        t = lambda name: itf.topic(prefix, name)  # noqa: E731
        self.state = node.create_publisher(JointState, t(itf.TOPIC_STATE), itf.STREAM)
        self.forecast = node.create_publisher(JointTrajectory, t(itf.TOPIC_FORECAST),
                                              itf.STREAM)
        self.weights = node.create_publisher(JointState, t(itf.TOPIC_WEIGHTS), itf.LATCHED)
        self.plans = []
        node.create_subscription(JointTrajectory, t(itf.TOPIC_PLAN), self.plans.append,
                                 itf.STREAM)


def test_mpc_drops_bad_input_and_solves_the_good(ros_context, executor):
    from rclpy.node import Node

    PREFIX = _prefix()  # noqa: N806
    mpc = MpcNode(context=ros_context, parameter_overrides=_params(horizon_s=HORIZON_S,
                                                                   topic_prefix=PREFIX))
    node = Node("injector", context=ros_context)
    for n in (mpc, node):
        executor.add_node(n)
    inj = _Injector(node, PREFIX)
    assert spin_until(executor, lambda: inj.state.get_subscription_count() > 0
                      and inj.forecast.get_subscription_count() > 0
                      and inj.weights.get_subscription_count() > 0
                      and len(node.get_publishers_info_by_topic(f"{PREFIX}/mpc/plan")) > 0)
    n = int(HORIZON_S / STEP_S)
    stamp = stamp_from_seconds(0.0)
    good_state = [0.1392, 0.0515, 314.4363, 94.1062, 190.4844, 0.0]
    forecast = 1e6 * np.sin(0.5 * STEP_S * np.arange(n + 1))
    # Bad: NaN, wrong length, off-grid stamp, short forecast, bad weights.
    inj.state.publish(named_values_msg(stamp, itf.STATE_JOINT_NAMES, [math.nan] * 6))
    inj.state.publish(named_values_msg(stamp, itf.STATE_JOINT_NAMES[:5], good_state[:5]))
    inj.state.publish(named_values_msg(stamp_from_seconds(0.123), itf.STATE_JOINT_NAMES,
                                       good_state))
    inj.forecast.publish(trajectory_msg(stamp, [itf.EXCITATION_JOINT], STEP_S, forecast[:5],
                                        field="effort"))
    inj.weights.publish(named_values_msg(stamp, itf.WEIGHT_JOINT_NAMES, [1.5, -0.5]))
    dropped = lambda: (mpc.counters["dropped_states"] >= 3  # noqa: E731
                       and mpc.counters["dropped_forecasts"] >= 1
                       and mpc.counters["dropped_weights"] >= 1)
    assert spin_until(executor, dropped, 10.0), mpc.counters
    assert mpc.counters["solves"] == 0 and not inj.plans
    # (weights are latched with depth 1: the good ones go after the bad ones were seen)
    inj.weights.publish(named_values_msg(stamp, itf.WEIGHT_JOINT_NAMES, [0.6, 0.4]))
    # A forecast of another instant does not pair with the state: no solve yet.
    inj.forecast.publish(trajectory_msg(stamp_from_seconds(0.5), [itf.EXCITATION_JOINT],
                                        STEP_S, forecast, field="effort"))
    inj.state.publish(named_values_msg(stamp, itf.STATE_JOINT_NAMES, good_state))
    spin_until(executor, lambda: False, 0.3)
    assert mpc.counters["solves"] == 0
    # The matching forecast arrives: one solve, one plan stamped t = 0 with N + 1 points.
    inj.forecast.publish(trajectory_msg(stamp, [itf.EXCITATION_JOINT], STEP_S, forecast,
                                        field="effort"))
    assert spin_until(executor, lambda: len(inj.plans) == 1, 20.0), mpc.counters
    plan = inj.plans[0]
    assert plan.header.stamp.sec == 0 and len(plan.points) == n + 1
    u = np.array([p.positions[0] for p in plan.points])
    # interior-point solutions may sit a hair outside a bound; the plant clamps anyway
    assert u[0] == 0.0 and np.all((u >= -1e-4) & (u <= 1089.0 + 1e-4))
    # The same state again (plant resend): the same plan, no new solve.
    inj.state.publish(named_values_msg(stamp, itf.STATE_JOINT_NAMES, good_state))
    assert spin_until(executor, lambda: len(inj.plans) == 2, 10.0)
    assert mpc.counters["solves"] == 1 and mpc.counters["repeated_states"] == 1
    assert [p.positions[0] for p in inj.plans[1].points] == u.tolist()


def test_plant_applies_the_safe_input_without_plans_and_resumes(ros_context, executor):
    scenario = Scenario(duration_s=10.0, horizon_s=HORIZON_S, plant="nominal")
    nodes = _system(ros_context, executor, scenario, plan_timeout_s=0.3, resend_after_s=0.1)
    plant, mpc = nodes["plant"], nodes["mpc"]
    # Take the MPC away for a while: the plant must go on with u = 0 and say so.
    assert spin_until(executor, lambda: plant.step_count >= 4, 60.0)
    executor.remove_node(mpc)
    assert spin_until(executor, lambda: plant.counters["safe_input_steps"] >= 2, 10.0)
    assert plant._sim.u == 0.0
    status = nodes["monitor"].node_status.get("plant", {})
    assert spin_until(executor, lambda: nodes["monitor"].node_status.get("plant", {})
                      .get("event") == "safe", 5.0), status
    # The MPC comes back: plans are used again and the run finishes.
    executor.add_node(mpc)
    used_before = plant.counters["plans_used"]
    assert spin_until(executor, lambda: plant.finished, 60.0)
    assert plant.counters["plans_used"] > used_before
    assert plant.step_count == scenario.n_steps


def test_wave_node_answers_the_first_instant_once_its_forecast_reader_matched(
        ros_context, executor):
    prefix = _prefix()
    wave = WaveNode(context=ros_context, parameter_overrides=_params(
        horizon_s=HORIZON_S, step_s=STEP_S, topic_prefix=prefix,
        min_forecast_subscribers=1))
    source = Node("state_source", context=ros_context)
    state = source.create_publisher(JointState, itf.topic(prefix, itf.TOPIC_STATE),
                                    itf.STREAM)
    executor.add_node(wave)
    executor.add_node(source)
    assert spin_until(executor, lambda: state.get_subscription_count() == 1)
    state.publish(named_values_msg(stamp_from_seconds(0.0), itf.STATE_JOINT_NAMES,
                                   [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert spin_until(executor, lambda: wave.counters["states_received"] == 1)
    # No forecast reader yet: the instant is held, nothing is sent into the void.
    spin_until(executor, lambda: False, timeout_s=0.2)
    assert wave.counters["forecasts_published"] == 0
    received = []
    reader = Node("forecast_reader", context=ros_context)
    reader.create_subscription(JointTrajectory, itf.topic(prefix, itf.TOPIC_FORECAST),
                               lambda msg: received.append(msg.header.stamp.sec * 10**9
                                                           + msg.header.stamp.nanosec),
                               itf.STREAM)
    executor.add_node(reader)
    # Once it has matched, the held instant gets its forecast (and the one ahead).
    assert spin_until(executor, lambda: len(received) == 2)
    assert received == [0, 500_000_000]
    assert wave.counters["forecasts_published"] == 2
