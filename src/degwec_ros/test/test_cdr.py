"""The fast CDR paths write what the middleware writes, read only what they wrote, and the
``*_bytes`` parsers read every other message through the middleware's deserializer."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from degwec_ros.cdr import encode_trajectory
from degwec_ros.messages import (
    MessageError,
    parse_trajectory,
    parse_trajectory_bytes,
    stamp_from_seconds,
    trajectory_bytes,
    trajectory_msg,
)

CASES = [
    (["deg_input_u"], "positions", (121, 1)),
    (["wave_excitation"], "effort", (121, 1)),
    (["theta", "delta", "z1", "z2", "z3", "u"], "positions", (121, 6)),
    (["a", "bb"], "velocities", (3, 2)),
    (["a"], "accelerations", (1, 1)),
    (["a", "b", "c"], "positions", (0, 3)),
    ([], "positions", (4, 0)),
]


@pytest.mark.parametrize(("names", "field", "shape"), CASES)
@pytest.mark.parametrize("frame_id", ["", "ab", "flap_hinge"])
def test_encode_equals_the_message_the_classes_build(names, field, shape, frame_id):
    samples = np.random.default_rng(len(names) + shape[0]).normal(size=shape) * 1e6
    data = encode_trajectory(12_500_000_001, names, 500_000_000, samples, field, frame_id)
    expected = trajectory_msg(stamp_from_seconds(12.500000001), names, 0.5, samples, field)
    expected.header.frame_id = frame_id
    assert deserialize_message(data, JointTrajectory) == expected


@pytest.mark.parametrize(("names", "field", "shape"), CASES)
@pytest.mark.parametrize("frame_id", ["", "x"])
def test_parse_trajectory_bytes_reads_what_the_middleware_serializes(names, field, shape,
                                                                     frame_id):
    # frame id "": the fast reader's layout; "x": another layout, read by the middleware
    samples = np.random.default_rng(7).normal(size=shape)
    msg = trajectory_msg(stamp_from_seconds(3.25), names, 0.5, samples, field)
    msg.header.frame_id = frame_id
    stamp_ns, got = parse_trajectory_bytes(serialize_message(msg), names, 0.5, 0, field)
    assert stamp_ns == 3_250_000_000
    assert np.array_equal(got, samples.reshape(shape))


def test_points_of_other_layouts_are_refused_with_the_point():
    msg = JointTrajectory()
    msg.joint_names = ["a"]
    msg.points = [JointTrajectoryPoint(positions=[1.0], effort=[3.0]),
                  JointTrajectoryPoint(velocities=[4.0])]
    msg.points[1].time_from_start.nanosec = 500_000_000
    data = serialize_message(msg)
    with pytest.raises(MessageError, match="point 1 has 0 positions: expected 1"):
        parse_trajectory_bytes(data, ["a"], 0.5, 2)
    with pytest.raises(MessageError, match="point 0 has 0 velocities: expected 1"):
        parse_trajectory_bytes(data, ["a"], 0.5, 2, "velocities")


def test_big_endian_encapsulation_is_read_by_the_middleware():
    data = bytearray(b"\x00\x00\x00\x00")
    data += (7).to_bytes(4, "big", signed=True) + (9).to_bytes(4, "big")  # stamp
    data += (1).to_bytes(4, "big") + b"\x00" + b"\x00" * 3                  # frame_id ""
    data += (1).to_bytes(4, "big") + (2).to_bytes(4, "big") + b"u\x00" + b"\x00" * 2
    data += (1).to_bytes(4, "big")                                          # one point
    data += (1).to_bytes(4, "big") + b"\x00" * 4                             # positions,
    data += np.array([2.5], ">f8").tobytes()                                # 8-aligned
    data += b"\x00" * 12 + (0).to_bytes(4, "big") + (0).to_bytes(4, "big")  # rest, time
    stamp_ns, samples = parse_trajectory_bytes(bytes(data), ["u"], 1.0, 1)
    assert stamp_ns == 7_000_000_009 and samples.tolist() == [[2.5]]


@pytest.mark.parametrize("cut", [3, 10, 40, 100])
def test_truncated_bytes_are_refused(cut):
    data = encode_trajectory(0, ["u"], 500_000_000, np.ones((5, 1)))
    with pytest.raises(MessageError, match="not a serialized JointTrajectory"):
        parse_trajectory_bytes(data[:cut], ["u"], 0.5, 1)


def test_unknown_encapsulations_and_implausible_counts_are_refused():
    data = b"\x00\xff\x00\x00" + encode_trajectory(0, ["u"], 1, np.ones((2, 1)))[4:]
    with pytest.raises(MessageError, match="not a serialized JointTrajectory"):
        parse_trajectory_bytes(data, ["u"], 1e-9, 1)
    data = bytearray(encode_trajectory(0, ["u"], 1, np.ones((2, 1))))
    data[20:24] = (2**30).to_bytes(4, "little")  # the joint-name count
    with pytest.raises(MessageError, match="not a serialized JointTrajectory"):
        parse_trajectory_bytes(bytes(data), ["u"], 1e-9, 1)


def test_parse_trajectory_bytes_checks_like_the_message_parser():
    u = np.linspace(0.0, 100.0, 121)
    data = trajectory_bytes(1_500_000_000, ["deg_input_u"], 0.5, u)
    stamp_ns, samples = parse_trajectory_bytes(data, ["deg_input_u"], 0.5, min_points=121)
    assert stamp_ns == 1_500_000_000 and np.array_equal(samples[:, 0], u)
    msg = deserialize_message(data, JointTrajectory)
    assert np.array_equal(parse_trajectory(msg, ["deg_input_u"], 0.5, 121), samples)
    with pytest.raises(MessageError, match="joints"):
        parse_trajectory_bytes(data, ["other"], 0.5, min_points=2)
    with pytest.raises(MessageError, match="points: expected at least 200"):
        parse_trajectory_bytes(data, ["deg_input_u"], 0.5, min_points=200)
    with pytest.raises(MessageError, match="point 1 at 0.5 s: expected 0.25 s"):
        parse_trajectory_bytes(data, ["deg_input_u"], 0.25, min_points=2)
    with pytest.raises(MessageError, match="effort"):
        parse_trajectory_bytes(data, ["deg_input_u"], 0.5, min_points=2, field="effort")
    bad = trajectory_bytes(0, ["deg_input_u"], 0.5, np.array([1.0, np.nan]))
    with pytest.raises(MessageError, match="non-finite"):
        parse_trajectory_bytes(bad, ["deg_input_u"], 0.5, min_points=2)
    with pytest.raises(MessageError, match="not a serialized JointTrajectory"):
        parse_trajectory_bytes(b"\x00\x07junk", ["deg_input_u"], 0.5, min_points=2)


# ---- JointState and DiagnosticArray encoders ---------------------------------------------

@pytest.mark.parametrize(("names", "position", "velocity", "effort", "frame_id"), [
    (["theta", "delta", "z1", "z2", "z3", "u"], [0.1, -0.2, 3e2, 4e2, 5e2, 600.0], [], [], ""),
    (["flap_hinge"], [0.15], [-0.01], [1.5e6], "base"),
    (["a", "bb", "ccc"], [1.0, 2.0, 3.0], [], [4.0, 5.0, 6.0], "xyz"),
    ([], [], [], [], "frame"),
])
def test_joint_state_encoder_writes_what_the_classes_build(names, position, velocity, effort,
                                                           frame_id):
    from sensor_msgs.msg import JointState

    from degwec_ros.cdr import encode_joint_state

    data = encode_joint_state(-3_999_999_999, names, position, velocity, effort, frame_id)
    expected = JointState(name=names, position=position, velocity=velocity, effort=effort)
    expected.header.frame_id = frame_id
    expected.header.stamp.sec, expected.header.stamp.nanosec = -4, 1
    assert deserialize_message(data, JointState) == expected


def test_named_values_bytes_equal_the_message():
    from sensor_msgs.msg import JointState

    from degwec_ros.cdr import encode_joint_state, encode_named_values
    from degwec_ros.messages import named_values_bytes, named_values_msg

    values = [0.1, 2, np.float64(3.5)]
    data = named_values_bytes(7_250_000_000, ["a", "b", "c"], values)
    assert deserialize_message(data, JointState) == named_values_msg(
        stamp_from_seconds(7.25), ["a", "b", "c"], values)
    for names, stamp_ns in ((["a", "b", "c"], 7_250_000_000), (["theta"] * 6, -1), ([], 0)):
        vals = np.arange(len(names)) * 0.5
        assert encode_named_values(stamp_ns, names, vals) == encode_joint_state(stamp_ns, names,
                                                                                 vals)
    with pytest.raises(ValueError, match="2 values: expected 3, one per name"):
        encode_named_values(0, ["a", "b", "c"], [1.0, 2.0])
    with pytest.raises(ValueError, match="outside the int32 seconds"):
        encode_named_values(1 << 62, ["a"], [1.0])


def test_status_bytes_equal_the_message():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from degwec_ros.cdr import Status, encode_diagnostic_array
    from degwec_ros.messages import WARN, status_bytes, status_msg

    values = {"solve_ms": 4.25, "success": True, "iterations": 7, "status": "Solve_Succeeded",
              "nan": float("nan"), "empty": "", "ü": "ß"}
    data = status_bytes(12_500_000_000, "mpc", "degwec_mpc", WARN, "fallback: shifted", values)
    assert deserialize_message(data, DiagnosticArray) == status_msg(
        stamp_from_seconds(12.5), "mpc", "degwec_mpc", WARN, "fallback: shifted", values)
    two = encode_diagnostic_array(0, [Status(2, "a", "m", "hw", (("k", "v"),)), Status(0, "b")],
                                  frame_id="f")
    msg = deserialize_message(two, DiagnosticArray)
    assert msg.header.frame_id == "f" and [s.name for s in msg.status] == ["a", "b"]
    assert msg.status[0].level == DiagnosticStatus.ERROR and msg.status[0].values[0].key == "k"
    with pytest.raises(ValueError, match="status level 300"):
        encode_diagnostic_array(0, [Status(300, "a")])
    with pytest.raises(ValueError, match="outside the int32 seconds"):
        encode_diagnostic_array(1 << 62, [])


# ---- JointState reading ------------------------------------------------------------------

STATE_NAMES = ["theta", "delta", "z1", "z2", "z3", "u"]


def test_read_named_values_accepts_exactly_the_encoders_layout():
    from sensor_msgs.msg import JointState

    from degwec_ros.cdr import encode_joint_state, encode_named_values, read_named_values

    values = [0.1, -0.2, 3e2, 4e2, 5e2, 600.0]
    data = encode_named_values(7_250_000_000, STATE_NAMES, values)
    stamp_ns, got = read_named_values(data, STATE_NAMES)
    assert stamp_ns == 7_250_000_000 and got.tolist() == values
    # rclpy's serializer writes the same bytes
    msg = JointState(name=STATE_NAMES, position=values)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 250_000_000
    assert read_named_values(serialize_message(msg), STATE_NAMES)[1].tolist() == values
    # anything else in the message is not this layout: None, never a misread
    others = [
        encode_joint_state(0, STATE_NAMES, values, frame_id="x"),
        encode_joint_state(0, ["theta", "delta", "z1", "z2", "z3", "v"], values),
        encode_joint_state(0, STATE_NAMES[:5], values[:5]),
        encode_joint_state(0, STATE_NAMES, values, velocity=[1.0] * 6),
        encode_joint_state(0, STATE_NAMES, values, effort=[1.0] * 6),
        encode_joint_state(0, STATE_NAMES, values)[:-1],
        b"\x00\x00" + encode_joint_state(0, STATE_NAMES, values)[2:],  # big endian header
    ]
    for other in others:
        assert read_named_values(other, STATE_NAMES) is None
    # padding is not compared (serializers need not zero it), nor are bytes after the end
    padded = bytearray(data)
    assert padded[12:20] == b"\x01\x00\x00\x00\x00\x00\x00\x00"  # frame id "", 3 pad bytes
    padded[17:20] = b"ZZZ"
    padded += b"\x7f" * 8
    assert read_named_values(bytes(padded), STATE_NAMES)[1].tolist() == values


def test_parse_named_values_bytes_reads_every_encoding():
    from sensor_msgs.msg import JointState

    from degwec_ros.cdr import encode_joint_state
    from degwec_ros.messages import (
        parse_named_values_bytes,
        parse_state_bytes,
        parse_weights_bytes,
    )

    values = [0.1, -0.2, 3e2, 4e2, 5e2, 600.0]
    fast = encode_joint_state(1_000_000_000, STATE_NAMES, values)
    framed = encode_joint_state(1_000_000_000, STATE_NAMES, values, frame_id="flap")
    assert parse_state_bytes(fast)[1].tolist() == values
    assert parse_state_bytes(framed)[0] == 1_000_000_000
    assert parse_state_bytes(framed)[1].tolist() == values
    assert parse_weights_bytes(encode_joint_state(5, ["w1", "w2"], [0.25, 0.75])) == \
        (5, (0.25, 0.75))
    with pytest.raises(MessageError, match="expected values in"):
        parse_weights_bytes(encode_joint_state(5, ["w1", "w2"], [1.5, -0.5]))
    for bad, match in [
        (encode_joint_state(0, STATE_NAMES, [1.0, np.inf, 0, 0, 0, 0]), "non-finite"),
        (encode_joint_state(0, STATE_NAMES, [1.0, np.nan, 0, 0, 0, 0], frame_id="f"),
         "non-finite"),
        (encode_joint_state(0, STATE_NAMES[::-1], values), "joint names"),
        (encode_joint_state(0, STATE_NAMES, values[:3]), "3 values: expected 6"),
        (b"\x00\x07junk", "not a serialized JointState"),
        (encode_joint_state(0, STATE_NAMES, values, frame_id="f")[:40],
         "not a serialized JointState"),
    ]:
        with pytest.raises(MessageError, match=match):
            parse_named_values_bytes(bad, STATE_NAMES)
    msg = JointState(name=STATE_NAMES, position=values)
    assert parse_state_bytes(serialize_message(msg))[1].tolist() == values
    # other layouts go to the middleware: a frame id, velocities, a big-endian encapsulation
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 500_000_001
    msg.header.frame_id, msg.velocity = "base", [1.0] * 6
    assert parse_state_bytes(serialize_message(msg)) == (12_500_000_001, pytest.approx(values))
    empty = JointState()
    empty.header.stamp.sec = 4
    assert parse_named_values_bytes(serialize_message(empty), []) == (4_000_000_000,
                                                                       pytest.approx([]))


def test_costs_of_the_layout_without_the_sea_state_read_as_not_known():
    from degwec_ros.cdr import encode_joint_state
    from degwec_ros.messages import parse_costs_bytes
    from degwec_ros.topics import COST_JOINT_NAMES

    now = [-1.0, -0.9, 0.01, 120.0, 3000.0, 0.35]
    assert parse_costs_bytes(encode_joint_state(7, COST_JOINT_NAMES, now)) == \
        (7, pytest.approx(now))
    older = encode_joint_state(7, COST_JOINT_NAMES[:-1], now[:-1])   # an older recording
    assert parse_costs_bytes(older) == (7, pytest.approx([*now[:-1], 0.0]))
    with pytest.raises(MessageError, match="joint names"):   # the error names the layout now
        parse_costs_bytes(encode_joint_state(7, ["a", "b"], [1.0, 2.0]))
    with pytest.raises(MessageError, match="non-finite"):
        parse_costs_bytes(encode_joint_state(7, COST_JOINT_NAMES[:-1], [np.nan] * 5))


def test_read_trajectory_accepts_exactly_the_encoders_layout():
    from degwec_ros.cdr import read_trajectory

    u = np.linspace(-1.0, 1.0, 121)
    data = encode_trajectory(3_000_000_000, ["deg_input_u"], 500_000_000, u)
    stamp_ns, got = read_trajectory(data, ["deg_input_u"], "positions", 500_000_000)
    assert stamp_ns == 3_000_000_000 and np.array_equal(got[:, 0], u)
    xi = np.random.default_rng(3).normal(size=(121, 7))
    names = [f"j{i}" for i in range(7)]
    data7 = encode_trajectory(0, names, 500_000_000, xi, "effort")
    assert np.array_equal(read_trajectory(data7, names, "effort", 500_000_000)[1], xi)
    msg = trajectory_msg(stamp_from_seconds(3.0), ["deg_input_u"], 0.5, u, "positions")
    assert np.array_equal(read_trajectory(serialize_message(msg), ["deg_input_u"],
                                          "positions", 500_000_000)[1][:, 0], u)
    others = [
        (data, ["other_joint"], "positions", 500_000_000),
        (data, ["deg_input_u"], "effort", 500_000_000),
        (data, ["deg_input_u"], "positions", 250_000_000),
        (data[:-4], ["deg_input_u"], "positions", 500_000_000),
        (encode_trajectory(0, ["deg_input_u"], 500_000_000, u, frame_id="f"), ["deg_input_u"],
         "positions", 500_000_000),
        (data7, names[:6], "effort", 500_000_000),
    ]
    for args in others:
        assert read_trajectory(*args) is None
    # one point with another time or count is no longer the layout
    shifted = bytearray(data)
    shifted[-8:-4] = (61).to_bytes(4, "little")  # the last point's seconds
    assert read_trajectory(bytes(shifted), ["deg_input_u"], "positions", 500_000_000) is None
    # a point count that does not fit the length is refused before any template is built
    huge = bytearray(data)
    at = len(data) - 121 * 32 - 4 - 4
    assert int.from_bytes(huge[at:at + 4], "little") == 121
    huge[at:at + 4] = (1 << 24).to_bytes(4, "little")
    assert read_trajectory(bytes(huge), ["deg_input_u"], "positions", 500_000_000) is None


def test_clock_wrench_and_header_stamp_bytes():
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock

    from degwec_ros.cdr import encode_clock, encode_wrench_stamped, read_header_stamp
    from degwec_ros.messages import header_stamp_ns

    clock = deserialize_message(encode_clock(12_500_000_001), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (12, 500_000_001)
    wrench = deserialize_message(encode_wrench_stamped(2_000_000_000, "flap_hinge",
                                                       torque=(0.0, -1.5e6, 0.0)),
                                 WrenchStamped)
    assert wrench.header.frame_id == "flap_hinge" and wrench.header.stamp.sec == 2
    assert wrench.wrench.torque.y == -1.5e6 and wrench.wrench.force.x == 0.0
    msg = WrenchStamped()
    msg.header.stamp.sec = 9
    assert read_header_stamp(serialize_message(msg)) == 9_000_000_000
    assert header_stamp_ns(serialize_message(msg), WrenchStamped) == 9_000_000_000
    big_endian = b"\x00\x00\x00\x00" + (-2).to_bytes(4, "big", signed=True) + \
        (5).to_bytes(4, "big")
    assert read_header_stamp(big_endian) == -2 * 10**9 + 5
    for other in (b"\x00\x07" + serialize_message(msg)[2:], serialize_message(msg)[:11]):
        assert read_header_stamp(other) is None
    with pytest.raises(MessageError, match="not a serialized WrenchStamped"):
        header_stamp_ns(b"\x00\x07junk", WrenchStamped)


def test_status_values_bytes_read_what_the_middleware_serializes():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from degwec_ros.cdr import encode_diagnostic_array
    from degwec_ros.messages import status_bytes, status_values, status_values_bytes

    msg = DiagnosticArray()
    msg.header.frame_id = "frame"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 7
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name="mpc", message="m ü",
                                   hardware_id="hw",
                                   values=[KeyValue(key="a", value=""),
                                           KeyValue(key="solve_ms", value="4.25")]),
                  DiagnosticStatus(name="empty")]
    assert status_values_bytes(serialize_message(msg)) == (3_000_000_007,
                                                          {"a": "", "solve_ms": "4.25"})
    values = {"step_index": 12, "w2": 0.25, "fallback": "none"}
    data = status_bytes(6_000_000_000, "mpc", "degwec_mpc", 0, "solved", values)
    assert status_values_bytes(data) == (6_000_000_000, {k: str(v) for k, v in values.items()})
    assert status_values_bytes(encode_diagnostic_array(0, [])) == (0, {})
    assert status_values(deserialize_message(data, DiagnosticArray)) == status_values_bytes(
        data)[1]
    for bad in (data[:10], data[:40], data[:-3], b"\x00\x07junk"):  # (40: inside "solved")
        with pytest.raises(MessageError, match="not a serialized DiagnosticArray"):
            status_values_bytes(bad)

