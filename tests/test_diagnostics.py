"""Node health on ``/diagnostics``, as diagnostic_aggregator and rqt_robot_monitor read it.

In-process: every node of the system (plant, wave, mpc, weight_ctrl, recorder) publishes a
well-formed DiagnosticArray on ``/diagnostics`` from its 1 s timer, and a node whose input
stops says STALE.
"""

from __future__ import annotations

import itertools
import os

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from helpers import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from degwec_ros import topics as itf
from degwec_ros.messages import named_values_msg, stamp_from_seconds

pytestmark = pytest.mark.ros

LEVELS = {DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
          DiagnosticStatus.STALE}
_SYSTEMS = itertools.count()


def _prefix() -> str:
    return f"/diag_{os.getpid()}_{next(_SYSTEMS)}"


def _params(**values) -> list[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


class _Reader:
    """Collects every status that arrives on /diagnostics, by status name."""

    def __init__(self, node):
        self.arrays: list[DiagnosticArray] = []
        node.create_subscription(DiagnosticArray, itf.TOPIC_DIAGNOSTICS, self.arrays.append,
                                 itf.DIAGNOSTICS)

    def by_name(self) -> dict[str, list[tuple[DiagnosticArray, DiagnosticStatus]]]:
        out: dict[str, list] = {}
        for array in self.arrays:
            for status in array.status:
                out.setdefault(status.name, []).append((array, status))
        return out


def test_every_node_reports_a_well_formed_status_on_diagnostics(ros_context, executor,
                                                                 tmp_path):
    from degwec_bag.nodes.recorder_node import RecorderNode
    from degwec_mpc.nodes.mpc_node import MpcNode
    from degwec_plant.nodes.plant_node import PlantNode
    from degwec_plant.nodes.wave_node import WaveNode
    from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

    prefix = _prefix()
    system_id = prefix.strip("/")
    nodes = [
        PlantNode(context=ros_context, parameter_overrides=_params(
            topic_prefix=prefix, hold=True)),
        WaveNode(context=ros_context, parameter_overrides=_params(
            topic_prefix=prefix, horizon_s=10.0)),
        MpcNode(context=ros_context, parameter_overrides=_params(
            topic_prefix=prefix, horizon_s=10.0)),
        WeightCtrlNode(context=ros_context, parameter_overrides=_params(topic_prefix=prefix)),
        RecorderNode(context=ros_context, parameter_overrides=_params(
            namespace=prefix, bag_path=str(tmp_path / "bag"))),
    ]
    probe = Node("diagnostics_probe", context=ros_context)
    reader = _Reader(probe)
    for node in (*nodes, probe):
        executor.add_node(node)
    expected = {
        "plant: simulation": system_id,
        "wave: forecast": system_id,
        "mpc: solver": system_id,
        "weight_ctrl: weight index": system_id,
        "degwec_recorder: recording": "none",
    }
    try:
        # Two reports of each: the rate is a timer's, not a one-off.
        assert spin_until(executor, lambda: all(
            len(reader.by_name().get(name, [])) >= 2 for name in expected), 20.0), \
            sorted(reader.by_name())
        for name, hardware_id in expected.items():
            for array, status in reader.by_name()[name]:
                assert len(array.status) == 1
                stamp_ns = array.header.stamp.sec * 10**9 + array.header.stamp.nanosec
                assert array.header.stamp.sec > 0 and stamp_ns > 0  # wall time, never 0
                assert status.hardware_id == hardware_id, name
                assert status.level in LEVELS, (name, status.level)
                assert status.message and status.values, name
            # the first seconds: nothing is stale yet, nothing failed
            assert reader.by_name()[name][0][1].level in (DiagnosticStatus.OK,
                                                          DiagnosticStatus.WARN), name
        plant = reader.by_name()["plant: simulation"][-1][1]
        assert "held" in plant.message
        assert {kv.key for kv in plant.values} >= {"steps", "t_s", "finished", "event"}
        weight = {kv.key: kv.value for kv in reader.by_name()["weight_ctrl: weight index"][-1][1]
                  .values}
        assert weight["index"] == "6" and weight["adaptive"] == "true"
    finally:
        for node in (*nodes, probe):
            executor.remove_node(node)
            node.destroy_node()


def test_a_node_whose_input_stops_reports_stale_and_recovers(ros_context, executor,
                                                            monkeypatch):
    from degwec_plant.nodes.wave_node import WaveNode

    # Short period and staleness threshold, so that the test does not wait 5 s.
    monkeypatch.setattr(itf, "DIAGNOSTICS_PERIOD_S", 0.1)
    monkeypatch.setattr(itf, "STALE_AFTER_S", 0.5)
    prefix = _prefix()
    wave = WaveNode(context=ros_context, parameter_overrides=_params(
        topic_prefix=prefix, horizon_s=10.0))
    probe = Node("stale_probe", context=ros_context)
    reader = _Reader(probe)
    state = probe.create_publisher(JointState, itf.topic(prefix, itf.TOPIC_STATE),
                                   itf.STREAM)
    for node in (wave, probe):
        executor.add_node(node)

    def levels() -> list[int]:
        return [s.level for _, s in reader.by_name().get("wave: forecast", [])]

    try:
        assert spin_until(executor, lambda: DiagnosticStatus.STALE in levels(), 10.0), levels()
        stale = reader.by_name()["wave: forecast"][-1][1]
        assert stale.message.startswith("no plant state for ")
        assert spin_until(executor, lambda: state.get_subscription_count() > 0, 10.0)
        seen = len(levels())
        state.publish(named_values_msg(stamp_from_seconds(0.0), itf.STATE_JOINT_NAMES,
                                       [0.0] * len(itf.STATE_JOINT_NAMES)))
        assert spin_until(executor, lambda: wave.counters["states_received"] == 1
                          and DiagnosticStatus.OK in levels()[seen:], 10.0), levels()
        recovered = next(s for _, s in reader.by_name()["wave: forecast"][seen:]
                         if s.level == DiagnosticStatus.OK)
        assert recovered.message == "running"
        # ... and stale again once the plant stays silent
        seen = len(levels())
        assert spin_until(executor, lambda: DiagnosticStatus.STALE in levels()[seen:], 10.0)
    finally:
        for node in (wave, probe):
            executor.remove_node(node)
            node.destroy_node()
