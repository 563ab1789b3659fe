"""Pure core of degwec_foxglove: the topic -> channel mapping, the server, the shipped layout."""

from __future__ import annotations

import json
import re
import socket

import pytest

from degwec_bag.schema import SchemaError, message_definition, type_hash
from degwec_foxglove import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    FoxgloveServer,
    channel_spec,
    layout_path,
    load_layout,
)


def test_channel_spec_is_the_recorders_schema_with_cdr_messages():
    spec = channel_spec("/degwec/plant/state", "sensor_msgs/JointState")
    assert spec.topic == "/degwec/plant/state"
    assert spec.schema_name == "sensor_msgs/msg/JointState"
    assert spec.schema_encoding == SCHEMA_ENCODING == "ros2msg"
    assert spec.message_encoding == MESSAGE_ENCODING == "cdr"
    # the full dependency text, exactly what a recorded bag stores
    assert spec.schema_text == message_definition("sensor_msgs/msg/JointState")
    assert "\nMSG: std_msgs/Header\n" in spec.schema_text
    assert "\nMSG: builtin_interfaces/Time\n" in spec.schema_text
    assert spec.metadata == {"topic_type_hash": type_hash("sensor_msgs/msg/JointState")}


def test_channel_spec_refuses_relative_topics_and_unknown_types():
    with pytest.raises(SchemaError):
        channel_spec("degwec/plant/state", "sensor_msgs/msg/JointState")
    with pytest.raises(SchemaError):
        channel_spec("/x", "no_such_pkg/msg/Nothing")


def test_server_on_any_free_port_advertises_and_stops():
    server = FoxgloveServer("127.0.0.1", 0)
    try:
        assert server.port > 0 and server.url == f"ws://127.0.0.1:{server.port}"
        spec = channel_spec("/degwec/weight_ctrl/index", "std_msgs/msg/Int32")
        assert server.advertise(spec) and not server.advertise(spec)
        assert server.topics == ["/degwec/weight_ctrl/index"]
        assert not server.subscribed("/degwec/weight_ctrl/index")
        server.send("/degwec/weight_ctrl/index", b"\x00\x01\x00\x00\x06\x00\x00\x00", 1)
        server.send("/not/advertised", b"", 1)  # ignored
        assert server.take_new_subscriptions() == set()
    finally:
        server.stop()
        server.stop()


def test_server_on_a_taken_port_raises_oserror():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        with pytest.raises(OSError, match="cannot serve Foxglove"):
            FoxgloveServer("127.0.0.1", taken.getsockname()[1])


def test_layout_is_json_with_the_system_topics_and_its_scripts():
    layout = load_layout()
    assert json.loads(layout_path().read_text(encoding="utf-8")) == layout
    paths = [s["value"] for panel in layout["configById"].values() for s in panel["paths"]]
    scripts = {node["name"]: node["sourceCode"] for node in layout["userNodes"].values()}
    outputs = {re.search(r'output = "([^"]+)"', code).group(1) for code in scripts.values()}
    for path in paths:
        topic = path.split(".")[0]
        assert topic.startswith("/degwec/") or topic in outputs, path
    for code in scripts.values():
        inputs = re.search(r"inputs = \[([^\]]*)\]", code).group(1)
        assert all(t.strip().strip('"').startswith("/degwec/") for t in inputs.split(","))
    # θ is drawn in degrees, as in every figure of the project
    assert "/degwec/plant/state.position[0].@degrees" in paths
    assert "/degwec/mpc/plan.points[0].positions[0]" in paths
    assert "/degwec/estimator/state.position[6]" in paths
    assert "U_DAMAGE_KV2 = 484" in scripts["degwec_limits"]
