"""The report's fast read of a bag equals the generic decoder's, message layout by layout.

:func:`degwec_experiments.report_data.load_bag` reads the per-step messages from their CDR
bytes (:mod:`degwec_ros.cdr`'s readers of any layout, blocks of one fixed layout at once)
and falls back to mcap-ros2-support's decoder for anything else; these tests compare every
array of both paths on a bag with the layouts the nodes write, the ones another serializer
writes, layouts that change within a topic and messages that are cut off.
"""

from __future__ import annotations

import numpy as np
import pytest

from degwec_bag import BagReader, BagWriter
from degwec_experiments import bag_data, report_data
from degwec_experiments.report_data import load_bag
from degwec_ros import cdr, cdr_any
from degwec_ros import topics as itf

NS = itf.DEFAULT_NAMESPACE
STEPS = 600  # more than two blocks of one layout
TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
JOINT_STATE = "sensor_msgs/msg/JointState"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
WRENCH = "geometry_msgs/msg/WrenchStamped"


def _write(bag):
    """A bag with the nodes' layouts, odd ones among them (see the module docstring)."""
    rng = np.random.default_rng(7)
    with BagWriter(bag) as writer:
        def put(name, type_name, data, k):
            writer.write(itf.topic(NS, name), type_name, data, 500_000_000 * k + 1000)

        for k in range(STEPS):
            stamp = 500_000_000 * k + 123
            put(itf.TOPIC_STATE, JOINT_STATE, cdr.encode_named_values(
                stamp, itf.STATE_JOINT_NAMES, rng.normal(size=6)), k)
            # another frame id for a while: the same length, another layout
            put(itf.TOPIC_JOINT_STATES, JOINT_STATE, cdr.encode_joint_state(
                stamp, [itf.FLAP_JOINT], [0.1 * k], [0.2], [0.3 * k],
                frame_id="abcd" if 300 <= k < 310 else "wxyz"), k)
            put(itf.TOPIC_PLAN, TRAJECTORY, cdr.encode_trajectory(
                stamp, [itf.INPUT_JOINT], 500_000_000, rng.uniform(0, 700, size=(121, 1))), k)
            put(itf.TOPIC_PREDICTION, TRAJECTORY, cdr.encode_trajectory(
                stamp, itf.PREDICTION_JOINT_NAMES, 500_000_000,
                rng.normal(size=(121 if k % 97 else 5, 7))), k)
            put(itf.TOPIC_FORECAST, TRAJECTORY, cdr.encode_trajectory(
                stamp, [itf.EXCITATION_JOINT], 500_000_000, rng.normal(size=(121, 1)),
                field="effort"), k)
            n = 10 - (k % 50 == 0)  # a lost sample now and then
            put(itf.TOPIC_ESTIMATED_EXCITATION, TRAJECTORY, cdr.encode_timed_trajectory(
                stamp, itf.ESTIMATED_EXCITATION_JOINT_NAMES,
                np.arange(n) * 50_000_000 + 7, rng.normal(size=(n, 2))), k)
            put(itf.TOPIC_EXCITATION, WRENCH, cdr.encode_wrench_stamped(
                stamp, "flap_hinge", torque=(0.0, float(rng.normal()), 0.0)), k)
            put(itf.TOPIC_MPC_STATUS, DIAGNOSTICS, cdr.encode_diagnostic_array(stamp, [
                cdr.Status(k % 3, "mpc: solver", "", "degwec", (
                    ("status", "Solve_Succeeded" if k % 7 else "Maximum_Iterations"),
                    ("solve_ms", f"{rng.uniform(1, 30):.3f}"), ("iterations", str(k % 9)),
                    ("fallback", "none"), ("valid", "true" if k % 2 else "false"),
                    ("skill", "n/a"), ("solve_ms", "repeated key: not read"),
                    *((("late_key", "1.5"),) if k > 10 else ())))]), k)
            put(itf.TOPIC_CLOCK, "rosgraph_msgs/msg/Clock", cdr.encode_clock(stamp), k)
            if k % 100 == 0:
                put(itf.TOPIC_WEIGHT_INDEX, "std_msgs/msg/Int32",
                    b"\x00\x01\x00\x00" + int(k // 100).to_bytes(4, "little"), k)
        # odd messages: points of differing layouts, cut off, big endian, no status
        odd = cdr.encode_trajectory(10**9, ["a", "b"], 10**8, np.ones((3, 2)))
        put("odd/plan", TRAJECTORY, odd, STEPS)
        put("odd/plan", TRAJECTORY, odd[:-5], STEPS + 1)
        put("odd/plan", TRAJECTORY, _uneven_trajectory(), STEPS + 2)
        put("odd/plan", TRAJECTORY, cdr.encode_trajectory(10**9, ["a", "b"], 10**8,
                                                            np.ones((1, 2))), STEPS + 3)
        state = cdr.encode_named_values(10**9, ["x", "y"], [1.0, 2.0])
        put("odd/state", JOINT_STATE, state, STEPS)
        put("odd/state", JOINT_STATE, state[:-3], STEPS + 1)
        put("odd/state", JOINT_STATE, _big_endian_joint_state(), STEPS + 2)
        put("odd/status", DIAGNOSTICS, cdr.encode_diagnostic_array(10**9, []), STEPS)
        put("odd/status", DIAGNOSTICS,
            cdr.encode_diagnostic_array(10**9, [cdr.Status(1, "n", values=(("k", "2"),))])[:-2],
            STEPS + 1)
    return bag


def _uneven_trajectory() -> bytes:
    """A JointTrajectory whose two points carry positions and (only the second) velocities:
    a layout the strided reader does not take."""
    w = cdr._Writer()
    w.header(10**9, "")
    w.strings(["a"])
    w.count(2)
    for j, velocities in enumerate(([], [3.0])):
        w.doubles([1.0 + j])
        w.doubles(velocities)
        w.doubles([])
        w.doubles([])
        w.out += (j * 100).to_bytes(4, "little") + bytes(4)
    return bytes(w.out)


def _big_endian_joint_state() -> bytes:
    """``sensor_msgs/JointState`` in big-endian CDR: names x, y; position 5, 6."""
    out = bytearray(b"\x00\x00\x00\x00")
    out += (1).to_bytes(4, "big") + (2).to_bytes(4, "big")  # stamp
    out += (1).to_bytes(4, "big") + b"\x00" + bytes(3)  # empty frame id, padded
    out += (2).to_bytes(4, "big")
    for name in (b"x", b"y"):
        out += (2).to_bytes(4, "big") + name + b"\x00" + bytes(2)
    out += (2).to_bytes(4, "big")  # count (the doubles are aligned to 8 after it)
    out += np.array([5.0, 6.0], dtype=">f8").tobytes()
    out += bytes(8)  # empty velocity and effort
    return bytes(out)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("fast") / "bag")


def _generic(monkeypatch, bag):
    """``load_bag`` with every message through the generic decoder."""
    with monkeypatch.context() as patch:
        for reader in bag_data._ROWS.values():
            patch.setattr(reader, "fast", lambda self, raw: None)
            patch.setattr(reader, "learn", lambda self, raw: None)
        return load_bag(bag)


def _assert_same(got, want):
    assert got.keys() == want.keys()
    for name in want:
        a, b = got[name], want[name]
        assert (a.type, a.names, a.text) == (b.type, b.names, b.text), name
        np.testing.assert_array_equal(a.log_time, b.log_time, err_msg=name)
        np.testing.assert_array_equal(a.stamp, b.stamp, err_msg=name)
        assert a.fields.keys() == b.fields.keys(), name
        for key, values in b.fields.items():
            assert a.fields[key].shape == values.shape, (name, key)
            np.testing.assert_array_equal(a.fields[key], values, err_msg=f"{name} {key}")


def test_the_fast_read_equals_the_generic_decoder(bag, monkeypatch):
    fast = load_bag(bag)
    _assert_same(fast, _generic(monkeypatch, bag))
    plan = fast[itf.topic(NS, itf.TOPIC_PLAN)]
    assert plan.fields["first_positions"].shape == (STEPS, 1)
    np.testing.assert_array_equal(plan.fields["n_points"], 121.0)
    status = fast[itf.topic(NS, itf.TOPIC_MPC_STATUS)]
    assert status.names[-1] == "late_key" and np.isnan(status.fields["late_key"][0])
    assert status.text["fallback"] == ["none"] * STEPS
    assert status.fields["valid"][:2].tolist() == [0.0, 1.0]
    excitation = fast[itf.topic(NS, itf.TOPIC_ESTIMATED_EXCITATION)]
    assert excitation.fields["points_positions"].shape == (STEPS, 10, 2)
    assert np.isnan(excitation.fields["points_positions"][0, 9]).all()
    # the odd messages: cut off ones dropped, the others read
    odd = fast[itf.topic(NS, "odd/plan")]
    assert len(odd) == 3 and odd.text["_dropped"] == [""]
    np.testing.assert_array_equal(odd.fields["second_positions"],
                                  [[1.0, 1.0], [2.0, np.nan], [np.nan, np.nan]])
    np.testing.assert_array_equal(odd.fields["n_points"], [3.0, 2.0, 1.0])
    state = fast[itf.topic(NS, "odd/state")]
    assert len(state) == 2 and state.fields["position"][1].tolist() == [5.0, 6.0]


def test_times_only_topics_are_counted_not_decoded(bag):
    names = [itf.topic(NS, n) for n in report_data.COUNTED_ONLY]
    data = load_bag(bag, times_only=names)
    full = load_bag(bag)
    for name in names[:2] + names[3:]:  # (no measurements in this bag)
        assert data[name].fields == {} and len(data[name]) == len(full[name])
        np.testing.assert_array_equal(data[name].log_time, full[name].log_time)
        np.testing.assert_array_equal(data[name].stamp, full[name].stamp)
    assert report_data.summarize(data) == report_data.summarize(full)


def test_raw_messages_are_the_messages_in_file_order(bag):
    with BagReader(bag) as reader:
        want = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
        got = [(t, time, data) for t, time, data, _ in reader.raw_messages()]
        assert got == want  # written in time order
        plans = [m for m in reader.raw_messages(topics=[itf.topic(NS, itf.TOPIC_PLAN)])]
    assert len(plans) == STEPS and plans[0][3].name == TRAJECTORY


def _trajectory(frame_id: str, samples: np.ndarray, field: str) -> bytes:
    """A JointTrajectory with a frame id, as :func:`cdr.encode_trajectory` lays it out."""
    w = cdr._Writer()
    w.header(5 * 10**9 + 7, frame_id)
    w.strings(["p", "q", "r"][:samples.shape[1]])
    w.count(samples.shape[0])
    w.out += cdr._encoded_points(samples, cdr.TRAJECTORY_FIELDS.index(field), 10**8,
                                 len(w.out) - 4)
    return bytes(w.out)


def test_the_trajectory_reader_takes_any_uniform_layout():
    for width in (1, 2, 3):
        samples = np.arange(10.0 * width).reshape(10, width)
        for field in cdr.TRAJECTORY_FIELDS:
            for frame_id in ("", "a", "ab", "abc", "abcd"):  # every alignment of the points
                data = _trajectory(frame_id, samples, field)
                view = cdr_any.read_trajectory_points(data)
                assert view is not None and view.frame_id == frame_id
                assert view.joint_names == ["p", "q", "r"][:width]
                np.testing.assert_array_equal(view.values[field], samples)
                np.testing.assert_array_equal(view.sec * 10**9 + view.nanosec,
                                              np.arange(10) * 10**8)
                assert (view.stamp_sec, view.stamp_nanosec) == (5, 7)
                assert cdr_any.read_trajectory_points(data[:-1]) is None
    assert cdr_any.read_trajectory_points(_uneven_trajectory()) is None


def test_the_diagnostic_and_joint_state_readers_round_trip():
    status = cdr.Status(2, "name", "message", "hw", (("a", "1"), ("bb", ""), ("", "x")))
    data = cdr.encode_diagnostic_array(3 * 10**9 + 4, [status, cdr.Status(0, "second")])
    view = cdr_any.read_diagnostic_array(data)
    assert view.status == [status, cdr.Status(0, "second")]
    assert (view.stamp_sec, view.stamp_nanosec) == (3, 4)
    for cut in range(len(data) - 3, len(data)):
        assert cdr_any.read_diagnostic_array(data[:cut]) is None
    reader = cdr_any.JointStateReader()
    for names in (["a"], ["a"], ["bc", "d"], ["bc", "d"]):
        view = reader(cdr.encode_joint_state(10**9, names, np.arange(len(names)), [],
                                             np.ones(len(names))))
        assert view.name == names and view.position.tolist() == list(range(len(names)))
        assert view.velocity.size == 0 and view.effort.tolist() == [1.0] * len(names)
    assert reader(_big_endian_joint_state()) is None
    wrench = cdr.encode_wrench_stamped(10**9, "flap_hinge", (1, 2, 3), (4, 5, 6))
    assert cdr_any.read_wrench_stamped(wrench) == (1, 0, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    assert cdr_any.read_wrench_stamped(wrench[:-1]) is None
