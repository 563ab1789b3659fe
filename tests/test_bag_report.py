"""Report on a synthetic run written with the bag writer: arrays, summary JSON, plots."""

from __future__ import annotations

import json

import numpy as np
import pytest

from degwec_bringup.bag import BagWriter
from degwec_bringup.report import load_bag, summarize, write_report
from degwec_plant import interfaces

pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

NS = interfaces.DEFAULT_NAMESPACE
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def header(t):
    sec = int(t)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)))
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id="")


def joint_state(t, names, position):
    return T["sensor_msgs/msg/JointState"](
        header=header(t), name=list(names), position=np.asarray(position, dtype=float),
        velocity=np.zeros(0), effort=np.zeros(0))


def plan(t, u):
    duration = T["builtin_interfaces/msg/Duration"]
    point = T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array([u]), velocities=np.zeros(0), accelerations=np.zeros(0),
        effort=np.zeros(0), time_from_start=duration(sec=0, nanosec=0))
    return T["trajectory_msgs/msg/JointTrajectory"](
        header=header(t), joint_names=[interfaces.INPUT_JOINT], points=[point])


def status(t, solve_ms, iterations, text):
    kv = T["diagnostic_msgs/msg/KeyValue"]
    st = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name="mpc", message="", hardware_id="",
        values=[kv(key="solve_ms", value=f"{solve_ms:.3f}"),
                kv(key="iterations", value=str(iterations)), kv(key="status", value=text)])
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=header(t), status=[st])


def excitation(t, d):
    vec = T["geometry_msgs/msg/Vector3"]
    wrench = T["geometry_msgs/msg/Wrench"](force=vec(x=0.0, y=0.0, z=0.0),
                                           torque=vec(x=0.0, y=d, z=0.0))
    return T["geometry_msgs/msg/WrenchStamped"](header=header(t), wrench=wrench)


@pytest.fixture
def synthetic_bag(tmp_path):
    """60 s of a fake run at 0.5 s steps; the weight index changes once at 30 s."""
    bag = tmp_path / "synthetic"
    steps = 120
    with BagWriter(bag) as writer:
        def put(name, type_name, msg, t):
            data = bytes(STORE.serialize_cdr(msg, type_name))
            writer.write(interfaces.topic(NS, name), type_name, data, int(t * 1e9))

        for k in range(steps):
            t = 0.5 * k
            theta = 0.1 * np.sin(0.5 * t)
            u = 600.0 if k % 4 == 0 else 100.0
            if k in (0, 60):
                put(interfaces.TOPIC_WEIGHT_INDEX, "std_msgs/msg/Int32",
                    T["std_msgs/msg/Int32"](data=6 if k == 0 else 5), t)
            put(interfaces.TOPIC_EXCITATION, "geometry_msgs/msg/WrenchStamped",
                excitation(t, 1e6 * np.cos(0.5 * t)), t)
            put(interfaces.TOPIC_STATE, "sensor_msgs/msg/JointState",
                joint_state(t, interfaces.STATE_JOINT_NAMES,
                            [theta, 0.0, 0.0, 0.0, 0.0, u]), t)
            put(interfaces.TOPIC_PLAN, "trajectory_msgs/msg/JointTrajectory", plan(t, u), t)
            put(interfaces.TOPIC_COSTS, "sensor_msgs/msg/JointState",
                joint_state(t, interfaces.COST_JOINT_NAMES,
                            [-0.01 * k, -0.01 * k + 0.001, 1e-3 * k, u, u * (k + 1)]), t)
            put(interfaces.TOPIC_MPC_STATUS, "diagnostic_msgs/msg/DiagnosticArray",
                status(t, 20.0 + k % 5, 10 + k % 3, "Solve_Succeeded"), t)
    return bag, steps


def test_load_bag_gives_arrays_per_topic(synthetic_bag):
    bag, steps = synthetic_bag
    data = load_bag(bag)
    costs = data[interfaces.topic(NS, interfaces.TOPIC_COSTS)]
    assert costs.names == list(interfaces.COST_JOINT_NAMES)
    assert costs.fields["position"].shape == (steps, 5)
    np.testing.assert_allclose(costs.t, 0.5 * np.arange(steps))
    assert costs.fields["position"][-1, 2] == pytest.approx(1e-3 * (steps - 1))
    status = data[interfaces.topic(NS, interfaces.TOPIC_MPC_STATUS)]
    assert status.fields["solve_ms"][:5].tolist() == [20.0, 21.0, 22.0, 23.0, 24.0]
    assert status.text["status"][0] == "Solve_Succeeded"
    excitation = data[interfaces.topic(NS, interfaces.TOPIC_EXCITATION)]
    assert excitation.fields["torque"][0, 1] == pytest.approx(1e6)
    plan = data[interfaces.topic(NS, interfaces.TOPIC_PLAN)]
    assert plan.fields["first_positions"][:4, 0].tolist() == [600.0, 100.0, 100.0, 100.0]


def test_summary_and_plots(synthetic_bag, tmp_path):
    bag, steps = synthetic_bag
    out = tmp_path / "report"
    summary = write_report(bag, out)
    assert (out / "overview.png").stat().st_size > 10_000
    assert (out / "mpc_solve_time.png").is_file()
    stored = json.loads((out / "summary.json").read_text())
    assert stored["final_costs"]["J2"] == pytest.approx(1e-3 * (steps - 1))
    assert stored["input"]["fraction_above_damage_threshold"] == pytest.approx(0.25)
    assert stored["mpc"]["solve_ms"]["max"] == pytest.approx(24.0)
    assert stored["mpc"]["status_counts"] == {"Solve_Succeeded": steps}
    assert stored["weight_index"] == {"initial": 6.0, "final": 5.0, "changes": 1}
    assert summary["message_count"] == 5 * steps + 2


def test_report_tolerates_missing_topics(tmp_path):
    bag = tmp_path / "sparse"
    with BagWriter(bag) as writer:
        msg = T["std_msgs/msg/Int32"](data=3)
        writer.write(interfaces.topic(NS, interfaces.TOPIC_WEIGHT_INDEX), "std_msgs/msg/Int32",
                     bytes(STORE.serialize_cdr(msg, "std_msgs/msg/Int32")), 0)
    summary = summarize(load_bag(bag))
    assert "final_costs" not in summary and summary["weight_index"]["final"] == 3.0
    result = write_report(bag, tmp_path / "out")
    assert (tmp_path / "out" / "summary.json").is_file()
    assert any(f.endswith("overview.png") for f in result["files"])
