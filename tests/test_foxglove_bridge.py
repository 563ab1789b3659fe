"""The Foxglove bridge (degwec-foxglove) in-process, spoken to by a real WebSocket client.

The client (``websockets``) connects offering the subprotocols ``foxglove.websocket.v1`` and
``foxglove.sdk.v1`` (as the Foxglove app does; the SDK's server takes the second), reads
``serverInfo`` and the ``advertise`` of the channels, subscribes, and decodes the payload of
a binary message-data frame with the advertised schema's type. A second test connects and
leaves while messages flow: the node keeps serving. The executor spins in a thread of its
own while the test speaks WebSocket.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")
websockets_sync = pytest.importorskip("websockets.sync.client")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from degwec_bag.ros_glue import message_class  # noqa: E402
from degwec_bag.schema import message_definition  # noqa: E402
from degwec_foxglove import SUBPROTOCOL, load_layout  # noqa: E402
from degwec_foxglove.nodes.foxglove_node import FoxgloveNode  # noqa: E402
from degwec_foxglove.server import LEGACY_SUBPROTOCOL  # noqa: E402
from degwec_ros import topics as itf  # noqa: E402

NS = f"/degwec_fox_{os.getpid()}"
STATE = f"{NS}/plant/state"
INDEX = f"{NS}/weight_ctrl/index"
#: opcode of a binary message-data frame (server -> client)
MESSAGE_DATA = 0x01


class Spinner:
    """Spin an executor in a background thread until stopped."""

    def __init__(self, executor) -> None:
        self._executor = executor
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.02)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=10.0)


def make_system(context, executor):
    """A source of two topics (a stream at 50 Hz, a latched index) and the bridge on port 0."""
    source = Node("fox_source", context=context)
    state = source.create_publisher(JointState, STATE, itf.STREAM)
    index = source.create_publisher(Int32, INDEX, itf.LATCHED)
    index.publish(Int32(data=6))
    counter = {"k": 0}

    def tick():
        k = counter["k"] = counter["k"] + 1
        state.publish(JointState(name=list(itf.STATE_JOINT_NAMES),
                                 position=[0.001 * k, 0.5, 0.0, 0.0, 0.0, 484.0]))

    source.create_timer(0.02, tick)
    bridge = FoxgloveNode(context=context, parameter_overrides=[
        Parameter("port", value=0), Parameter("topic_prefix", value=NS),
        Parameter("discovery_period_s", value=0.05), Parameter("poll_period_s", value=0.01)])
    for node in (source, bridge):
        executor.add_node(node)
    return source, bridge


def receive_json(ws, op: str, timeout_s: float = 20.0) -> dict:
    """The next text message with ``op`` (other messages are skipped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        frame = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(frame, str):
            message = json.loads(frame)
            if message.get("op") == op:
                return message
    raise TimeoutError(f"no {op!r} message within {timeout_s} s")


def advertised_channels(ws, topics, timeout_s: float = 20.0) -> dict[str, dict]:
    """Channels by topic, from ``advertise`` messages, once every one of ``topics`` is in."""
    channels: dict[str, dict] = {}
    deadline = time.monotonic() + timeout_s
    while not set(topics) <= set(channels):
        message = receive_json(ws, "advertise", max(0.01, deadline - time.monotonic()))
        channels.update({c["topic"]: c for c in message["channels"]})
    return channels


def message_frames(ws, count_by_sub: dict[int, int], timeout_s: float = 20.0):
    """(subscription id, timestamp [ns], payload) of binary message-data frames until each
    subscription of ``count_by_sub`` has had that many."""
    got: dict[int, list] = {sub: [] for sub in count_by_sub}
    deadline = time.monotonic() + timeout_s
    while any(len(got[s]) < n for s, n in count_by_sub.items()):
        frame = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
            sub, stamp = struct.unpack_from("<IQ", frame, 1)
            if sub in got:
                got[sub].append((stamp, frame[13:]))
    return got


def connect(bridge):
    return websockets_sync.connect(f"ws://127.0.0.1:{bridge.server.port}",
                                   subprotocols=[LEGACY_SUBPROTOCOL, SUBPROTOCOL],
                                   open_timeout=20.0)


def test_client_gets_channels_subscribes_and_decodes_with_the_advertised_schema(
        ros_context, executor):
    _, bridge = make_system(ros_context, executor)
    with Spinner(executor), connect(bridge) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = receive_json(ws, "serverInfo")
        assert info["name"] == f"degwec {NS}"
        channels = advertised_channels(ws, [STATE, INDEX])
        for topic, type_name in ((STATE, "sensor_msgs/msg/JointState"),
                                 (INDEX, "std_msgs/msg/Int32")):
            channel = channels[topic]
            assert channel["encoding"] == "cdr"
            assert channel["schemaName"] == type_name
            assert channel["schemaEncoding"] == "ros2msg"
            assert channel["schema"] == message_definition(type_name)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels[STATE]["id"]},
            {"id": 2, "channelId": channels[INDEX]["id"]}]}))
        before = time.time_ns()
        got = message_frames(ws, {1: 3, 2: 1})
        after = time.time_ns()
    states = [deserialize_message(payload, message_class(channels[STATE]["schemaName"]))
              for _, payload in got[1]]
    for msg in states:
        assert list(msg.name) == list(itf.STATE_JOINT_NAMES)
        assert list(msg.position[1:]) == [0.5, 0.0, 0.0, 0.0, 484.0]
    thetas = [msg.position[0] for msg in states]
    assert thetas == sorted(thetas) and len(set(thetas)) == len(thetas)
    index = deserialize_message(got[2][0][1], message_class(channels[INDEX]["schemaName"]))
    assert index.data == 6  # latched: published before the bridge subscribed
    # stamped with the receive time on the node's clock (system time without sim time)
    for stamp, _ in got[1]:
        assert before - 5_000_000_000 <= stamp <= after


def test_clients_connect_and_leave_while_messages_flow(ros_context, executor):
    _, bridge = make_system(ros_context, executor)
    with Spinner(executor):
        for _ in range(3):
            with connect(bridge) as ws:
                channels = advertised_channels(ws, [STATE])
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 7, "channelId": channels[STATE]["id"]}]}))
                message_frames(ws, {7: 2})
            # the client left mid-stream; a client that never subscribes changes nothing
            with connect(bridge) as idle:
                receive_json(idle, "serverInfo")
        forwarded = bridge.forwarded
        with connect(bridge) as ws:
            channels = advertised_channels(ws, [STATE, INDEX])
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels[INDEX]["id"]},
                {"id": 2, "channelId": channels[STATE]["id"]}]}))
            got = message_frames(ws, {1: 1, 2: 5})
        # every new client gets the latched value again
        assert deserialize_message(got[1][0][1], Int32).data == 6
        assert bridge.forwarded > forwarded
        assert bridge.server is not None and bridge.server.port > 0
    # without a client the ROS side subscribes to nothing again
    deadline = time.monotonic() + 10.0
    while bridge.subscribed_topics and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert bridge.subscribed_topics == []
    assert set(bridge.served_topics) >= {STATE, INDEX}


def test_with_sim_time_messages_are_stamped_with_the_latest_clock(ros_context, executor):
    """With ``use_sim_time`` a message's log time is the latest /clock received before it
    (here /clock is remapped into the test's namespace, away from other runs)."""
    clock_topic = f"{NS}/clock"
    source = Node("fox_clock_source", context=ros_context)
    clock = source.create_publisher(Clock, clock_topic, itf.CLOCK)
    state = source.create_publisher(JointState, STATE, itf.STREAM)
    counter = {"k": 0}
    t0_ns = 1_000 * 1_000_000_000

    def tick():
        k = counter["k"] = counter["k"] + 1
        stamp = t0_ns + k * 500_000_000
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
        clock.publish(msg)
        state.publish(JointState(name=["theta"], position=[float(k)]))

    source.create_timer(0.02, tick)
    bridge = FoxgloveNode(context=ros_context, cli_args=[
        "--ros-args", "-r", f"/clock:={clock_topic}", "-p", "use_sim_time:=true",
        "-p", "port:=0", "-p", f"topic_prefix:={NS}", "-p", "discovery_period_s:=0.05",
        "-p", "poll_period_s:=0.01"])
    for node in (source, bridge):
        executor.add_node(node)
    with Spinner(executor), connect(bridge) as ws:
        assert "time" in receive_json(ws, "serverInfo")["capabilities"]
        channels = advertised_channels(ws, [STATE, clock_topic])
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels[STATE]["id"]}]}))
        got = message_frames(ws, {1: 5})
    for stamp, payload in got[1][1:]:  # (the first may precede the first /clock taken)
        k = deserialize_message(payload, JointState).position[0]
        # the clock of the same tick was published just before, a later one not yet
        assert t0_ns < stamp <= t0_ns + k * 500_000_000, (stamp, k)


def test_layout_reads_topics_of_the_system():
    """Each path of the shipped layout names a topic of degwec_ros.topics (or the estimate,
    or a script of the layout) under the default prefix."""
    layout = load_layout()
    known = {itf.topic(itf.DEFAULT_NAMESPACE, getattr(itf, name))
             for name in itf.__all__ if name.startswith("TOPIC_")}
    known.add(f"{itf.DEFAULT_NAMESPACE}/estimator/state")
    for panel in layout["configById"].values():
        for series in panel["paths"]:
            topic = series["value"].split(".")[0]
            assert topic in known or topic.startswith("/studio_script/"), series["value"]


def _bridge_process(*params: str) -> subprocess.Popen:
    args = [a for p in params for a in ("-p", p)]
    return subprocess.Popen(
        [sys.executable, "-m", "degwec_foxglove.nodes.foxglove_node", "--ros-args", *args],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "RCUTILS_LOGGING_BUFFERED_STREAM": "0"})


def test_process_says_its_address_first_and_ends_on_sigint():
    proc = _bridge_process("port:=0", f"topic_prefix:={NS}_proc")
    try:
        first = proc.stdout.readline()
        match = re.search(r"Foxglove: ws://127\.0\.0\.1:(\d+) \(subprotocol foxglove\.sdk\.v1\)",
                          first)
        assert match and int(match.group(1)) > 0, first
        with websockets_sync.connect(f"ws://127.0.0.1:{match.group(1)}",
                                     subprotocols=[SUBPROTOCOL], open_timeout=20.0) as ws:
            assert receive_json(ws, "serverInfo")["name"] == f"degwec {NS}_proc"
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=60)[0]
        assert proc.returncode == 0, first + rest
        assert "Traceback" not in rest, rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_process_on_a_taken_port_ends_with_one_line():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        proc = _bridge_process(f"port:={taken.getsockname()[1]}", f"topic_prefix:={NS}_taken")
        out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 1, out
    assert "cannot serve Foxglove on 127.0.0.1:" in out and "Traceback" not in out, out
