"""Recorder node in-process: record -> read back, QoS adaptation, status, replay round trip."""

from __future__ import annotations

import re

import pytest
from helpers import spin_until

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from degwec_bag import BagReader  # noqa: E402
from degwec_bag.nodes.recorder_node import RecorderNode  # noqa: E402
from degwec_bag.nodes.replay_node import BagPlayer  # noqa: E402
from degwec_ros import topics as itf  # noqa: E402

NS = "/degwec_test"
STATE = f"{NS}/plant/state"
INDEX = f"{NS}/weight_ctrl/index"


def make_recorder(context, bag, **params):
    overrides = [Parameter("bag_path", value=str(bag)), Parameter("namespace", value=NS),
                 Parameter("discovery_period_s", value=0.05)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RecorderNode(context=context, parameter_overrides=overrides)


def subscribed(node, topics):
    """True when every publisher in ``topics`` has matched a subscriber."""
    return all(pub.get_subscription_count() > 0 for pub in topics)


def test_record_read_back_and_independent_decode(ros_context, executor, tmp_path):
    bag = tmp_path / "rec"
    source = Node("source", context=ros_context)
    latched = source.create_publisher(Int32, INDEX, itf.LATCHED)
    latched.publish(Int32(data=6))  # before the recorder exists: transient_local delivers it
    state = source.create_publisher(JointState, STATE, itf.STREAM)
    recorder = make_recorder(ros_context, bag, expected_topics=[STATE, INDEX],
                             include_clock=False)
    statuses = []
    listener = Node("listener", context=ros_context)
    listener.create_subscription(DiagnosticArray, recorder.status_topic,
                                 statuses.append, itf.LATCHED)
    for node in (source, recorder, listener):
        executor.add_node(node)
    assert spin_until(executor, lambda: recorder.ready and subscribed(source, [state]))
    assert spin_until(executor, lambda: any(
        kv.key == "ready" and kv.value == "true"
        for s in statuses for st in s.status for kv in st.values))
    sent = []
    for i in range(50):
        msg = JointState(name=list(itf.STATE_JOINT_NAMES), position=[i * 0.1] * 5)
        msg.header.stamp.sec = i
        state.publish(msg)
        sent.append(msg)
    assert spin_until(executor, lambda: recorder.writer.message_count >= 51)
    executor.remove_node(recorder)
    recorder.destroy_node()  # closes the bag

    from rclpy.serialization import deserialize_message

    with BagReader(bag) as reader:
        assert {t.name: t.type for t in reader.topics} == {
            STATE: "sensor_msgs/msg/JointState", INDEX: "std_msgs/msg/Int32"}
        latched_info = reader.metadata.topic(INDEX)
        assert latched_info.offered_qos_profiles[0]["durability"] == "transient_local"
        messages = list(reader.messages())
    states = [deserialize_message(m.data, JointState) for m in messages if m.topic == STATE]
    assert [m.header.stamp.sec for m in states] == list(range(50))
    assert [m.position[0] for m in states] == [s.position[0] for s in sent]
    assert [m.topic for m in messages].count(INDEX) == 1

    # the same bag through an independent reader and decoder
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        decoded = [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert counts == {STATE: 50, INDEX: 1}
    assert [m.data for m in decoded if hasattr(m, "data")] == [6]
    assert [m.header.stamp.sec for m in decoded if hasattr(m, "header")] == list(range(50))


def test_late_topic_and_regex_selection(ros_context, executor, tmp_path):
    bag = tmp_path / "late"
    # Only this test's namespace: topics of nodes of earlier tests may still be in the graph.
    recorder = make_recorder(ros_context, bag, topic_regex="^" + re.escape(NS) + r"/plant/")
    source = Node("source", context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    other = source.create_publisher(Int32, INDEX, itf.LATCHED)  # not matched
    assert spin_until(executor, lambda: False, timeout_s=0.3) is False
    assert recorder.recorded_topics == []
    late = source.create_publisher(JointState, STATE, itf.STREAM)
    assert spin_until(executor, lambda: recorder.recorded_topics == [STATE]
                      and subscribed(source, [late]))
    other.publish(Int32(data=1))
    late.publish(JointState())
    assert spin_until(executor, lambda: recorder.writer.message_count == 1)
    recorder.destroy_node()
    with BagReader(bag) as reader:
        assert [t.name for t in reader.topics] == [STATE]


def test_bad_parameters_are_refused(ros_context, tmp_path):
    with pytest.raises(ValueError, match="compression"):
        make_recorder(ros_context, tmp_path / "x", compression="gzip")
    with pytest.raises(ValueError, match="absolute"):
        make_recorder(ros_context, tmp_path / "y", topics=["relative/name"])


def test_replay_into_recorder_gives_identical_payloads(ros_context, executor, tmp_path):
    # 1) record an original bag from live publishers
    original = tmp_path / "original"
    source = Node("source", context=ros_context)
    latched = source.create_publisher(Int32, INDEX, itf.LATCHED)
    state = source.create_publisher(JointState, STATE, itf.STREAM)
    recorder = make_recorder(ros_context, original, expected_topics=[STATE, INDEX],
                             include_clock=False)
    executor.add_node(source)
    executor.add_node(recorder)
    assert spin_until(executor, lambda: recorder.ready and subscribed(source, [state, latched]))
    latched.publish(Int32(data=3))
    for i in range(40):
        state.publish(JointState(name=["theta"], position=[float(i)]))
    assert spin_until(executor, lambda: recorder.writer.message_count == 41)
    executor.remove_node(recorder)
    recorder.destroy_node()
    executor.remove_node(source)
    source.destroy_node()

    # 2) replay it (fast) into a second recorder
    copy = tmp_path / "copy"
    recorder2 = make_recorder(ros_context, copy, include_clock=False)
    player = BagPlayer(context=ros_context, parameter_overrides=[
        Parameter("bag_path", value=str(original)), Parameter("rate", value=20.0),
        Parameter("wait_for_subscribers_s", value=10.0)])
    executor.add_node(recorder2)
    executor.add_node(player)
    assert spin_until(executor, lambda: player.done.done()
                      and recorder2.writer.message_count == 41, timeout_s=20.0)
    assert not player.error
    executor.remove_node(recorder2)
    recorder2.destroy_node()
    executor.remove_node(player)
    player.destroy_node()

    def payloads(path):
        with BagReader(path) as reader:
            out = {}
            for m in reader.messages():
                out.setdefault(m.topic, []).append(m.data)
            return out

    assert payloads(copy) == payloads(original)
    with BagReader(copy) as reader:  # the player offered the latched topic as latched
        assert reader.metadata.topic(INDEX).offered_qos_profiles[0]["durability"] == \
            "transient_local"
