"""The recorder as a separate process: SIGTERM closes cleanly, SIGKILL is repairable,
an unwritable bag path is a clear error with exit status 1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from helpers import spin_until

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from degwec_bag import BagFormatError, BagReader, read_metadata, repair_bag  # noqa: E402
from degwec_ros import topics as itf  # noqa: E402

NS = "/degwec_proc"
STATE = f"{NS}/plant/state"
STATUS = f"{NS}/recorder/status"


def start_recorder(bag, *extra):
    cmd = [sys.executable, "-m", "degwec_bag.nodes.recorder_node", "--ros-args",
           "-p", f"bag_path:={bag}", "-p", f"namespace:={NS}", "-p", "include_clock:=false",
           "-p", f"expected_topics:=['{STATE}']", "-p", "discovery_period_s:=0.05",
           "-p", "chunk_size:=2048", "-p", "flush_interval_s:=0.2", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))


class Status:
    """Latest recorder status values."""

    def __init__(self, node):
        self.values: dict[str, str] = {}
        node.create_subscription(DiagnosticArray, STATUS, self._on, itf.LATCHED)

    def _on(self, msg):
        for status in msg.status:
            self.values = {kv.key: kv.value for kv in status.values}

    def get(self, key, default="0"):
        return self.values.get(key, default)


@pytest.fixture
def source(ros_context, executor):
    node = Node("proc_source", context=ros_context)
    publisher = node.create_publisher(JointState, STATE, itf.STREAM)
    status = Status(node)
    executor.add_node(node)
    yield node, publisher, status


def publish_and_wait_persisted(executor, publisher, status, n):
    assert spin_until(executor, lambda: status.get("ready", "false") == "true"
                      and publisher.get_subscription_count() > 0, timeout_s=30.0)
    for i in range(n):
        msg = JointState(name=["theta"], position=[float(i)])
        msg.header.stamp.sec = i
        publisher.publish(msg)
    assert spin_until(executor, lambda: int(status.get("persisted_message_count")) >= n,
                      timeout_s=30.0), status.values


def stop(proc, sig):
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, err


def stamps(bag):
    from rclpy.serialization import deserialize_message

    with BagReader(bag) as reader:
        return [deserialize_message(m.data, JointState).header.stamp.sec
                for m in reader.messages([STATE])]


def test_sigterm_closes_the_bag(source, executor, tmp_path):
    _, publisher, status = source
    bag = tmp_path / "term"
    proc = start_recorder(bag)
    try:
        publish_and_wait_persisted(executor, publisher, status, 100)
    finally:
        code, err = stop(proc, signal.SIGTERM)
    assert code == 0, err
    assert read_metadata(bag).topic(STATE).message_count == 100
    assert stamps(bag) == list(range(100))


def test_sigkill_is_recovered_by_repair(source, executor, tmp_path):
    _, publisher, status = source
    bag = tmp_path / "killed"
    proc = start_recorder(bag)
    try:
        publish_and_wait_persisted(executor, publisher, status, 300)
    finally:
        code, _ = stop(proc, signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagFormatError, match="repair"):
        BagReader(bag)
    report = repair_bag(bag)
    assert report.messages == 300
    assert stamps(bag) == list(range(300))
    meta = read_metadata(bag)
    assert meta.topic(STATE).type == "sensor_msgs/msg/JointState"
    assert meta.topic(STATE).offered_qos_profiles  # kept from the channel metadata


def test_unwritable_path_exits_with_clear_error(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    proc = start_recorder(blocker / "bag")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "cannot create bag" in err


def test_a_kill_at_any_moment_of_the_close_leaves_a_repairable_bag(tmp_path):
    # The close writes the last chunk, the summary, the footer, then metadata.yaml: cut the
    # file at every few bytes after the last complete chunk (a SIGKILL or a crash during
    # the close) and repair; each cut recovers every message of the complete chunks.
    import struct

    from degwec_bag import BagWriter

    def cdr(value):
        return b"\x00\x01\x00\x00" + struct.pack("<i", value)

    source = tmp_path / "whole"
    writer = BagWriter(source, chunk_size=1024, flush_interval_s=0)
    for i in range(300):
        writer.write("/a", "std_msgs/msg/Int32", cdr(i), i)
        writer.write("/b", "std_msgs/msg/Int32", cdr(-i), i)
    writer.flush()  # every message in a complete chunk
    mcap = source / "whole_0.mcap"
    before_close = len(mcap.read_bytes())
    writer.close()
    whole = mcap.read_bytes()
    assert len(whole) > before_close + 100  # data end, summary, footer
    for cut in [*range(before_close, len(whole), 23), len(whole)]:
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / f"{bag.name}_0.mcap").write_bytes(whole[:cut])
        repair_bag(bag)
        with BagReader(bag) as reader:
            values = {topic: [struct.unpack("<i", m.data[4:])[0]
                              for m in reader.messages([topic])] for topic in ("/a", "/b")}
            assert {t.name: t.message_count for t in reader.metadata.topics} == \
                {"/a": 300, "/b": 300}, cut
        assert values == {"/a": list(range(300)), "/b": [-i for i in range(300)]}, cut
