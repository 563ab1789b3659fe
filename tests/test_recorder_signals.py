"""The recorder process stopped by SIGINT/SIGTERM while messages still flow: exit status 0, a
closed bag whose metadata.yaml agrees with its MCAP file (read with the project's reader and
with rosbags), and every message acknowledged before the signal is in it, in order.

The recorder is started as ``degwec run`` starts it (``python -m
degwec_bag.nodes.recorder_node --ros-args -p bag_path:=... -p namespace:=...``); one case
stops ``degwec record``, which runs the same node in-process.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from helpers import spin_until

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from degwec_bag import BagReader  # noqa: E402
from degwec_ros import topics as itf  # noqa: E402

NS = "/degwec_sig"
STATE = f"{NS}/plant/state"
INDEX = f"{NS}/weight_ctrl/index"
PLAN = f"{NS}/mpc/plan"
TYPES = {STATE: JointState, INDEX: Int32, PLAN: JointTrajectory}
STATUS = f"{NS}/recorder/status"
#: Reliable, and deep enough that no message leaves the publisher's history unacknowledged
#: (and that the recorder's default queue of 1000 never overflows in these tests).
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
ROUND = 20  # messages per topic and round
ACKED_ROUNDS = 4  # rounds published and acknowledged before the signal
MAX_ROUNDS_AFTER = 10  # at most this many more rounds while the recorder stops


def make(topic: str, number: int):
    if topic == INDEX:
        return Int32(data=number)
    msg = TYPES[topic]()
    msg.header.stamp.sec = number
    if topic == STATE:
        msg.name, msg.position = ["theta"], [float(number)]
    return msg


def number_of(msg) -> int:
    return int(msg.data) if hasattr(msg, "data") else int(msg.header.stamp.sec)


class Source:
    """Publishers on three topics (numbered messages) and the recorder's latest status."""

    def __init__(self, node: Node) -> None:
        self.publishers = {topic: node.create_publisher(kind, topic, QOS)
                           for topic, kind in TYPES.items()}
        self.sent = 0  # messages per topic so far, numbered 0 .. sent - 1
        self.status: dict[str, str] = {}
        node.create_subscription(DiagnosticArray, STATUS, self._on_status, itf.LATCHED)

    def _on_status(self, msg) -> None:
        for status in msg.status:
            self.status = {kv.key: kv.value for kv in status.values}

    def ready(self) -> bool:
        return self.status.get("ready") == "true" and all(
            pub.get_subscription_count() > 0 for pub in self.publishers.values())

    def publish_round(self) -> None:
        for _ in range(ROUND):
            for topic, publisher in self.publishers.items():
                publisher.publish(make(topic, self.sent))
            self.sent += 1

    def all_acked(self) -> bool:
        return all(pub.wait_for_all_acked(Duration(seconds=30))
                   for pub in self.publishers.values())


@pytest.fixture
def source(ros_context, executor):
    node = Node("signal_source", context=ros_context)
    src = Source(node)
    executor.add_node(node)
    yield src
    executor.remove_node(node)
    node.destroy_node()


def start(bag, log, command: str) -> subprocess.Popen:
    expected = ",".join(f"'{t}'" for t in TYPES)
    if command == "recorder_node":
        cmd = [sys.executable, "-m", "degwec_bag.nodes.recorder_node", "--ros-args",
               "-p", f"bag_path:={bag}", "-p", f"namespace:={NS}",
               "-p", "include_clock:=false", "-p", f"expected_topics:=[{expected}]",
               "-p", "discovery_period_s:=0.05"]
    else:
        cmd = [sys.executable, "-m", "degwec_cli.main", "record", "-o", str(bag),
               "--namespace", NS, "--no-clock", "--expected-topics", *TYPES]
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)


def recorded(bag) -> dict[str, list[int]]:
    """Message numbers per topic, read with the project's reader; checks that metadata.yaml
    counts what the MCAP file holds."""
    from rclpy.serialization import deserialize_message

    numbers: dict[str, list[int]] = {topic: [] for topic in TYPES}
    with BagReader(bag) as reader:
        meta = reader.metadata
        for message in reader.messages():
            numbers[message.topic].append(
                number_of(deserialize_message(message.data, TYPES[message.topic])))
    assert {t.name: t.message_count for t in meta.topics} == \
        {topic: len(values) for topic, values in numbers.items()}
    assert meta.message_count == sum(len(values) for values in numbers.values())
    return numbers


def recorded_by_rosbags(bag) -> tuple[dict[str, int], dict[str, list[int]]]:
    """(message counts of metadata.yaml, message numbers in the file) through rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    numbers: dict[str, list[int]] = {topic: [] for topic in TYPES}
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, _, raw in reader.messages():
            numbers[connection.topic].append(
                number_of(store.deserialize_cdr(raw, connection.msgtype)))
    return counts, numbers


def stop_while_flowing(executor, source: Source, proc: subprocess.Popen, log_path,
                       signals: tuple[int, ...], later_on_close: bool) -> int:
    """Publish and acknowledge some rounds, publish one more, send ``signals`` and go on
    publishing (a bounded number of rounds) until the recorder exits; returns how many
    messages per topic were acknowledged before the first signal.

    ``later_on_close``: the signals after the first are sent once the recorder has said it
    is closing the bag (else right after the first).
    """
    for _ in range(ACKED_ROUNDS):
        source.publish_round()
    # one wait for all of them (an acknowledgement can take a heartbeat period)
    assert source.all_acked(), "the recorder did not acknowledge the messages"
    acked = source.sent
    source.publish_round()  # in flight when the signal arrives
    proc.send_signal(signals[0])
    later = list(signals[1:])
    deadline = time.monotonic() + 60.0
    rounds = 0
    while proc.poll() is None and time.monotonic() < deadline:
        if later and (not later_on_close
                      or CLOSING in log_path.read_text(errors="replace")):
            proc.send_signal(later.pop(0))
        if rounds < MAX_ROUNDS_AFTER:
            source.publish_round()
            rounds += 1
        executor.spin_once(timeout_sec=0)
        try:
            proc.wait(timeout=0.01)  # paces the publishing: returns at once when it exits
        except subprocess.TimeoutExpired:
            pass
    return acked


#: What the recorder logs when a signal has stopped its spin loop.
CLOSING = "received: closing the bag"
#: case: (command, signals, later signals only once the recorder is closing, iterations)
CASES = {
    "sigint": ("recorder_node", (signal.SIGINT,), False, 5),
    "sigterm": ("recorder_node", (signal.SIGTERM,), False, 2),
    "second_sigint_while_closing": ("recorder_node", (signal.SIGINT, signal.SIGINT), True, 2),
    "sigint_and_sigterm_at_once": ("recorder_node", (signal.SIGINT, signal.SIGTERM), False, 1),
    "degwec_record_sigint": ("record", (signal.SIGINT,), False, 1),
}


def stop_once(executor, source: Source, bag, log_path, command: str,
              signals: tuple[int, ...], later_on_close: bool) -> None:
    """Start a recorder, stop it with ``signals`` while messages flow, check its bag."""
    # the previous recorder is gone: no stale match, no stale status
    assert spin_until(executor, lambda: not any(
        pub.get_subscription_count() for pub in source.publishers.values()), timeout_s=30.0)
    source.status = {}
    with open(log_path, "wb") as log:
        proc = start(bag, log, command)
        try:
            assert spin_until(executor, lambda: proc.poll() is not None or source.ready(),
                              timeout_s=60.0), source.status
            assert proc.poll() is None, log_path.read_text(errors="replace")
            first = source.sent
            acked = stop_while_flowing(executor, source, proc, log_path, signals,
                                       later_on_close)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
    output = log_path.read_text(errors="replace")
    assert proc.returncode == 0, output
    assert (bag / "metadata.yaml").is_file(), output
    assert CLOSING in output and "closed " in output, output
    numbers = recorded(bag)
    for topic, values in numbers.items():
        # in order, no duplicate, nothing published outside this recorder's life, and
        # everything acknowledged before the signal is there
        assert values == sorted(set(values)), (topic, output)
        assert values and values[0] >= first and values[-1] < source.sent, (topic, output)
        assert set(range(first, acked)) <= set(values), (topic, output)
    counts, independent = recorded_by_rosbags(bag)
    assert counts == {topic: len(values) for topic, values in numbers.items()}
    assert independent == numbers


@pytest.mark.parametrize("case", list(CASES))
def test_a_stop_signal_while_messages_flow_closes_a_complete_bag(case, source, executor,
                                                                 tmp_path):
    command, signals, later_on_close, iterations = CASES[case]
    for iteration in range(iterations):
        stop_once(executor, source, tmp_path / f"bag{iteration}",
                  tmp_path / f"recorder{iteration}.log", command, signals, later_on_close)
