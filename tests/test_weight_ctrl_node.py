"""In-process tests of the ``weight_ctrl`` node: own Context and executor, no fixed sleeps."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from helpers import spin_until
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32

from degwec_ros.messages import named_values_bytes
from degwec_ros.topics import (
    COST_JOINT_NAMES,
    LATCHED,
    STATUS,
    STREAM,
    TOPIC_COSTS,
    TOPIC_WEIGHT_INDEX,
    TOPIC_WEIGHT_STATUS,
    TOPIC_WEIGHTS,
    WEIGHT_JOINT_NAMES,
    WEIGHTS,
    topic,
)
from degwec_weight_ctrl.budget import SupervisorConfig
from degwec_weight_ctrl.heuristic import WeightSet
from degwec_weight_ctrl.nodes.weight_ctrl_node import PARAMS, WeightCtrlNode

TIMEOUT_S = 10.0
ALL_WEIGHTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Evaluate every 4 steps of 1 s; budget 1.0 at t = 100 s; default weight set, index 6;
#: a status for every costs message (the tests wait for it).
OVERRIDES = {"eval_interval_steps": 4, "step_s": 1.0, "damage_target": 1.0,
             "target_time_s": 100.0, "status_every_steps": 1}


def _stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Harness:
    """The node under test plus a test node that feeds costs and records the answers."""

    def __init__(self, context, executor, prefix: str, **overrides):
        params = dict(OVERRIDES, topic_prefix=prefix, **overrides)
        self.node = WeightCtrlNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.peer = rclpy.create_node("weight_ctrl_test_peer", context=context)
        self.executor = executor
        self.prefix = prefix
        executor.add_node(self.node)
        executor.add_node(self.peer)
        self.weights: list[JointState] = []
        self.indices: list[int] = []
        self.status: list[DiagnosticArray] = []
        # Deeper than LATCHED's depth 1, so that a decision and the announcement that
        # follows right after it are both seen (a depth-1 reader may keep only the last).
        self.peer.create_subscription(JointState, topic(prefix, TOPIC_WEIGHTS),
                                      self.weights.append, ALL_WEIGHTS)
        self.peer.create_subscription(Int32, topic(prefix, TOPIC_WEIGHT_INDEX),
                                      lambda m: self.indices.append(m.data), LATCHED)
        self.peer.create_subscription(DiagnosticArray, topic(prefix, TOPIC_WEIGHT_STATUS),
                                      self.status.append, STATUS)
        self.costs = self.peer.create_publisher(JointState, topic(prefix, TOPIC_COSTS),
                                                STREAM)
        # the latched start-up value arrives once discovery is done
        assert self.spin(lambda: self.weights and self.indices
                         and self.costs.get_subscription_count() > 0)

    def spin(self, condition) -> bool:
        return spin_until(self.executor, condition, TIMEOUT_S)

    def send(self, time_s: float, damage: float, u: float = 100.0, *, names=COST_JOINT_NAMES,
             sea_hs: float = 0.0, expect_answer: bool = True) -> JointState | None:
        msg = JointState()
        sec = math.floor(time_s)
        msg.header.stamp.sec = int(sec)
        msg.header.stamp.nanosec = round((time_s - sec) * 1e9)
        msg.name = list(names)
        msg.position = [-1.0, -1.0, damage, u, u * (time_s + 1), sea_hs][: len(names)]
        count = len(self.status)
        self.costs.publish(msg)
        if not expect_answer:
            return None
        # Answered: a status of this stamp, and the weights of this stamp (published now or
        # announced one step earlier).
        assert self.spin(lambda: len(self.status) > count
                         and _stamp_s(self.status[-1]) == pytest.approx(time_s)
                         and self.weights_at(time_s) is not None)
        return self.weights_at(time_s)

    def weights_at(self, time_s: float) -> JointState | None:
        """The last weights message stamped ``time_s``, if any."""
        return next((w for w in reversed(self.weights)
                     if _stamp_s(w) == pytest.approx(time_s)), None)

    def status_values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.status[-1].status[0].values}

    def close(self):
        self.executor.remove_node(self.node)
        self.executor.remove_node(self.peer)
        self.node.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def harness(ros_context, executor, request):
    made = []

    def make(**overrides):
        h = Harness(ros_context, executor, f"/wc_test_{request.node.name[:40]}_{len(made)}",
                    **overrides)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def _future_result(h: Harness, future):
    assert h.spin(future.done), "parameter service did not answer"
    return future.result()


def test_start_value_then_decrease_after_overshoot(harness):
    h = harness()
    first = h.weights[0]
    assert _stamp_s(first) == 0.0 and list(first.name) == ["w1", "w2"]
    assert tuple(first.position) == pytest.approx(WeightSet.linspace().pair(6))
    assert h.indices[0] == 6
    # 0.02 per step: prediction at k = 4 is 0.08 + 0.02 * 96 = 2.0 > J_d = 1.0
    for k in range(4):
        answer = h.send(float(k), 0.02 * k)
        assert h.indices[-1] == 6 and tuple(answer.position) == pytest.approx(first.position)
    answer = h.send(4.0, 0.08)
    assert h.indices[-1] == 5
    assert tuple(answer.position) == pytest.approx(WeightSet.linspace().pair(5))
    values = h.status_values()
    assert values["index"] == "5" and values["evaluations"] == "1" and values["changes"] == "1"
    assert float(values["predicted_damage"]) == pytest.approx(2.0)
    assert values["last_decision"].startswith("decrease: predicted 2 > J_d 1")
    assert values["dropped_messages"] == "0"


def test_late_joiner_gets_latched_value(harness, ros_context):
    h = harness()
    for k in range(5):
        h.send(float(k), 0.02 * k)
    late = rclpy.create_node("late_joiner", context=ros_context)
    h.executor.add_node(late)
    got_weights, got_index = [], []
    late.create_subscription(JointState, topic(h.prefix, TOPIC_WEIGHTS), got_weights.append,
                             LATCHED)
    late.create_subscription(Int32, topic(h.prefix, TOPIC_WEIGHT_INDEX),
                             lambda m: got_index.append(m.data), LATCHED)
    try:
        assert h.spin(lambda: got_weights and got_index)
        assert got_index == [5] and len(got_weights) == 1
        # the decision of step 4 (an evaluation) and the announcement of step 5 (no
        # evaluation: same weights) were published; the latched value is the last one
        assert _stamp_s(got_weights[0]) == 5.0
        assert tuple(got_weights[0].position) == pytest.approx(WeightSet.linspace().pair(5))
    finally:
        h.executor.remove_node(late)
        late.destroy_node()


def test_weights_of_steps_without_evaluation_are_announced_one_step_ahead(harness):
    h = harness()
    start = len(h.weights)
    for k in range(10):
        h.send(float(k), 0.0, u=0.0)  # no activity: the index holds
    stamps = [_stamp_s(w) for w in h.weights[start:]]
    # at k: the weights of k unless announced already, then those of k + 1 unless k + 1 is
    # an evaluation step (multiples of 4), whose weights are only known from its costs
    assert stamps == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    order = [(_stamp_s(w), k) for k, w in enumerate(h.weights[start:])]
    assert order == sorted(order)
    # the index is published when it changes only (here: never after the start value)
    assert h.indices == [6]
    # an evaluation step that changes the index: decided with its own costs
    h.send(10.0, 0.0, u=0.0)
    h.send(11.0, 0.0, u=0.0)
    answer = h.send(12.0, 0.9)  # prediction far above the budget: decrease
    assert h.indices == [6, 5]
    assert tuple(answer.position) == pytest.approx(WeightSet.linspace().pair(5))
    assert h.spin(lambda: _stamp_s(h.weights[-1]) == 13.0)  # announced after the decision
    assert tuple(h.weights[-1].position) == pytest.approx(WeightSet.linspace().pair(5))


def test_fixed_weights_are_always_announced_ahead(harness):
    h = harness(fixed_w2=0.4)
    start = len(h.weights)
    for k in range(6):
        h.send(float(k), 0.0)
    assert [_stamp_s(w) for w in h.weights[start:]] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert all(tuple(w.position) == pytest.approx((0.6, 0.4)) for w in h.weights)


def test_malformed_messages_are_dropped_and_counted(harness):
    h = harness()
    h.send(0.0, 0.0)
    # wrong joint names: dropped, but the held weights answer the (valid) stamp
    h.send(1.0, 0.5, names=("a", "b", "c", "d", "e"))
    assert h.indices[-1] == 6 and h.status_values()["dropped_messages"] == "1"
    assert "joint names" in h.status_values()["last_drop_reason"]
    h.send(2.0, math.nan)
    assert h.status_values()["dropped_messages"] == "2"
    assert "non-finite" in h.status_values()["last_drop_reason"]
    # a negative wave height: dropped, named, and the held weights answer
    h.send(3.0, 0.01, sea_hs=-0.3)
    values = h.status_values()
    assert h.indices[-1] == 6 and values["dropped_messages"] == "3"
    assert "sea_hs_m must be a finite number >= 0" in values["last_drop_reason"]
    assert "-0.3" in values["last_drop_reason"]
    # a stamp that goes backwards gets no answer; the next good message counts it
    h.send(1.5, 0.1, expect_answer=False)
    h.send(3.25, 0.1, expect_answer=False)  # off the 1 s step grid
    h.send(4.0, 0.03)
    values = h.status_values()
    assert values["dropped_messages"] == "5" and "step grid" in values["last_drop_reason"]
    assert values["step_index"] == "4"


def test_parameter_services_answer_like_ros2_param(harness):
    h = harness()
    client = AsyncParameterClient(h.peer, h.node.get_fully_qualified_name())
    assert h.spin(client.services_are_ready)

    listed = _future_result(h, client.list_parameters()).result.names
    assert {s.name for s in PARAMS} <= set(listed) and "use_sim_time" in listed

    described = _future_result(h, client.describe_parameters(["n_weights", "c_d"])).descriptors
    n_weights, c_d = described
    assert n_weights.name == "n_weights" and n_weights.read_only
    assert n_weights.type == ParameterType.PARAMETER_INTEGER
    assert (n_weights.integer_range[0].from_value, n_weights.integer_range[0].to_value) \
        == (2, 1000)
    assert not c_d.read_only and c_d.type == ParameterType.PARAMETER_DOUBLE
    assert (c_d.floating_point_range[0].from_value, c_d.floating_point_range[0].to_value) \
        == (0.0, 1.0)
    assert c_d.description

    # in the descriptor's range but not a valid configuration: refused with the reason
    result = _future_result(h, client.set_parameters(
        [Parameter("damage_target", value=0.0)])).results[0]
    assert not result.successful and "damage_target" in result.reason and "0.0" in result.reason
    result = _future_result(h, client.set_parameters(
        [Parameter("n_weights", value=7)])).results[0]
    assert not result.successful and "read-only" in result.reason.lower().replace("_", "-")
    got = _future_result(h, client.get_parameters(["damage_target", "n_weights"])).values
    assert (got[0].double_value, got[1].integer_value) == (1.0, 15)
    assert h.node._controller.config.damage_target == 1.0

    result = _future_result(h, client.set_parameters([Parameter("c_d", value=0.5)])).results[0]
    assert result.successful
    assert h.node._controller.config.c_d == 0.5


def test_live_switch_to_fixed_mode_stops_adaptation(harness):
    h = harness()
    h.node.set_parameters([Parameter("adaptive", value=False)])
    for k in range(9):
        h.send(float(k), 0.02 * k)
    assert set(h.indices) == {6}
    assert h.status_values()["adaptive"] == "false"
    assert "adaptation off" in h.status_values()["last_decision"]


def test_fixed_index_from_parameters(harness):
    h = harness(adaptive=False, initial_index=2)
    assert h.indices == [2]
    for k in range(5):
        h.send(float(k), 0.0)
    assert set(h.indices) == {2}


def test_invalid_startup_configuration_is_refused(ros_context):
    with pytest.raises(ValueError, match="initial_index"):
        WeightCtrlNode(context=ros_context,
                       parameter_overrides=[Parameter("initial_index", value=20)])


def test_budget_supervisor_runs_names_itself_and_refuses_bad_gains(harness, ros_context):
    h = harness(supervisor="budget", budget_window_steps=4, budget_gain=1.0, budget_aim=1.0,
                budget_sensitivity=0.0, budget_min_remaining_s=0.0)
    assert h.spin(lambda: h.status)   # the start-up status (transient local)
    assert h.status_values()["supervisor"] == "budget"
    # rate 0.02 per s against (1 - 0.08) / 96 allowed at k = 4: round(ln 0.479) = -1
    for k in range(5):
        h.send(float(k), 0.02 * k)
    assert h.indices[-1] == 5
    values = h.status_values()
    assert values["supervisor"] == "budget" and values["last_decision"].startswith(
        "decrease: rate 0.02/s vs allowed 0.009583/s")
    client = AsyncParameterClient(h.peer, h.node.get_fully_qualified_name())
    assert h.spin(client.services_are_ready)
    result = _future_result(h, client.set_parameters(
        [Parameter("budget_gain", value=0.0)])).results[0]
    assert not result.successful and "budget_gain" in result.reason
    result = _future_result(h, client.set_parameters(
        [Parameter("supervisor", value="heuristic")])).results[0]
    assert not result.successful and "read-only" in result.reason.lower().replace("_", "-")
    result = _future_result(h, client.set_parameters(
        [Parameter("budget_max_step", value=1)])).results[0]
    assert result.successful and h.node._controller.config.budget_max_step == 1
    with pytest.raises(ValueError, match="supervisor"):
        WeightCtrlNode(context=ros_context,
                       parameter_overrides=[Parameter("supervisor", value="pid")])


def test_budget_supervisor_restarts_from_its_state_file(harness, tmp_path):
    state_file = tmp_path / "weight_state.json"
    gains = {"supervisor": "budget", "budget_window_steps": 8, "budget_gain": 1.0,
             "budget_aim": 1.0, "budget_sensitivity": 0.5, "budget_min_remaining_s": 0.0,
             "state_file": str(state_file)}
    first = harness(**gains)
    for k in range(5):
        first.send(float(k), 0.02 * k)
    assert first.indices[-1] == 5
    first.close()
    second = harness(**gains)
    assert second.indices[-1] == 5
    for k in range(5, 9):
        second.send(float(k), 0.02 * k)
    # the window's first 4 periods ran at index 6: converted by exp(0.5) to index 5
    rate = 0.16 / (4 * math.exp(0.5) + 4)
    assert float(second.status_values()["damage_rate_per_s"]) == pytest.approx(rate, rel=1e-5)


def test_budget_supervisor_converts_by_the_sea_state_of_the_costs(harness):
    # q = 2, no index conversion: the first 4 periods at Hs 0.2 m count a quarter as long
    # as the last 4 at the present 0.4 m (as in the unit test of the law)
    h = harness(supervisor="budget", budget_window_steps=8, budget_gain=0.01,
                budget_sensitivity=0.0, budget_sea_exponent=2.0, eval_interval_steps=8)
    j2 = 0.0
    for k in range(9):
        hs = 0.2 if k <= 4 else 0.4
        j2 += 0.0 if k == 0 else 0.0005 if hs == 0.2 else 0.002
        h.send(float(k), j2, sea_hs=hs)
    assert float(h.status_values()["damage_rate_per_s"]) == pytest.approx(0.002, rel=1e-5)
    assert [s.sea_hs_m for s in h.node._controller.history] \
        == [0.2, 0.2, 0.2, 0.2, 0.2, 0.4, 0.4, 0.4, 0.4]


def test_restart_takes_over_from_state_file(harness, tmp_path):
    state_file = tmp_path / "weight_state.json"
    first = harness(state_file=str(state_file))
    for k in range(5):
        first.send(float(k), 0.02 * k)
    assert first.indices[-1] == 5 and state_file.exists()
    first.close()

    second = harness(state_file=str(state_file))
    assert second.indices[-1] == 5 and _stamp_s(second.weights[-1]) == 4.0
    for k in range(5, 8):
        second.send(float(k), 0.02 * k)
    second.send(8.0, 0.16)  # rate over steps 4..8 comes from the restored history
    assert second.indices[-1] == 4
    assert float(second.status_values()["damage_rate_per_s"]) == pytest.approx(0.02)


def test_shipped_params_file_loads_with_ros_args(ros_context):
    config_file = (Path(__file__).resolve().parents[1]
                   / "src" / "degwec_weight_ctrl" / "config" / "weight_ctrl.yaml")
    node = WeightCtrlNode(context=ros_context,
                          cli_args=["--ros-args", "--params-file", str(config_file)])
    try:
        assert node._controller.config == SupervisorConfig()
        assert node.get_parameter("use_sim_time").value is True
        assert node.get_parameter("topic_prefix").value == "/degwec"
    finally:
        node.destroy_node()


class _NodeLog:
    """The info lines a node named ``name`` logs (rclpy's logger, captured per call)."""

    def __init__(self, monkeypatch, name: str):
        from rclpy.impl.rcutils_logger import RcutilsLogger

        self.lines: list[str] = []
        original = RcutilsLogger.info

        def info(logger, message, **kwargs):
            if logger.name == name:
                self.lines.append(str(message))
            return original(logger, message, **kwargs)

        monkeypatch.setattr(RcutilsLogger, "info", info)


def test_fixed_w2_alone_logs_its_weights_and_never_runs_the_index_rule(harness, monkeypatch):
    log = _NodeLog(monkeypatch, "weight_ctrl")
    # Started alone with fixed_w2 (adaptive keeps its default, true), fed costs that would
    # make the adaptive rule decrease the index at k = 4 and k = 8 (see the first test).
    h = harness(fixed_w2=0.4)
    assert any("fixed weights w1=0.6, w2=0.4" in line for line in log.lines), log.lines
    assert not any("weight index 6" in line for line in log.lines), log.lines
    for k in range(9):
        answer = h.send(float(k), 0.02 * k)
        assert tuple(answer.position) == pytest.approx((0.6, 0.4))
    assert h.indices == [0]
    values = h.status_values()
    assert values["index"] == "0" and values["w2"] == "0.4" and values["adaptive"] == "false"
    assert values["changes"] == "0" and "adaptation off" in values["last_decision"]
    assert h.node._controller.index == 6 and h.node._controller.changes == 0
    assert not any("->" in line for line in log.lines), "no index change may be logged"
    # adaptive cannot be switched on while the weights are fixed
    result = h.node.set_parameters([Parameter("adaptive", value=True)])[0]
    assert not result.successful and "fixed_w2" in result.reason


def test_fixed_index_logs_the_weights_of_that_index(harness, monkeypatch):
    log = _NodeLog(monkeypatch, "weight_ctrl")
    h = harness(adaptive=False, initial_index=2)
    w1, w2 = WeightSet.linspace().pair(2)
    assert any(f"weight index 2 (w1={w1:.4g}, w2={w2:.4g}), fixed" in line
               for line in log.lines), log.lines
    for k in range(9):
        answer = h.send(float(k), 0.02 * k)
        assert tuple(answer.position) == pytest.approx((w1, w2))
    assert h.indices == [2] and h.status_values()["changes"] == "0"


def test_a_reader_that_matches_late_gets_every_recent_weights_message(ros_context, executor):
    """A restarted supervisor publishes from the instant it first sees on, whether or not the
    recorder has discovered it yet; a recorder that matches it 100 steps later still gets
    every message (a shallow history kept only the last ones)."""
    node = rclpy.create_node(f"weights_late_{os.getpid()}", context=ros_context)
    executor.add_node(node)
    name = f"/weights_late_{os.getpid()}/{TOPIC_WEIGHTS}"
    publisher = node.create_publisher(JointState, name, WEIGHTS)
    stamps = [k * 500_000_000 for k in range(16, 216)]  # 100 steps, two messages a step
    for stamp in stamps:
        publisher.publish(named_values_bytes(stamp, WEIGHT_JOINT_NAMES, [0.6, 0.4]))
    got = []
    # as a recorder subscribes to a transient-local topic: transient local, a deep history
    recorder_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(JointState, name, got.append, recorder_qos)
    assert spin_until(executor, lambda: len(got) == len(stamps), 30.0), len(got)
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got] == stamps
