"""``degwec report`` of a run with the estimator node: estimated against true excitation, θ
and δ, and the errors in the summary, on a synthetic bag written with the bag writer; a bag
without the estimator's topics is reported as before."""

from __future__ import annotations

import json

import numpy as np
import pytest

from degwec_bag import BagWriter
from degwec_experiments.figure_style import DEG_PER_RAD, style_faults
from degwec_experiments.report import load_bag, summarize, write_report
from degwec_experiments.report_data import (
    ESTIMATE_NAMES,
    TOPIC_ESTIMATE,
    TOPIC_ESTIMATED_EXCITATION,
    topic_series,
)
from degwec_experiments.report_figures import estimation_figure
from degwec_ros import topics as itf

pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

NS = itf.DEFAULT_NAMESPACE
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
STEP = 0.5
PER_STEP = 10  # sensor samples per period (20 Hz)
STEPS = 200  # 100 s: the scores start 60 s after the first estimate
D_ERROR = 0.02  # the estimated excitation is 2 % too large
THETA_ERROR = 1e-4  # [rad]


def _time(t):
    sec = int(np.floor(t))
    return sec, int(round((t - sec) * 1e9))


def _header(t):
    sec, nanosec = _time(t)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="")


def _joint_state(t, names, position, effort=()):
    return T["sensor_msgs/msg/JointState"](
        header=_header(t), name=list(names), position=np.asarray(position, dtype=float),
        velocity=np.zeros(0), effort=np.asarray(effort, dtype=float))


def _excitation(t, d):
    vec = T["geometry_msgs/msg/Vector3"]
    wrench = T["geometry_msgs/msg/Wrench"](force=vec(x=0.0, y=0.0, z=0.0),
                                           torque=vec(x=0.0, y=d, z=0.0))
    return T["geometry_msgs/msg/WrenchStamped"](header=_header(t), wrench=wrench)


def _period_excitation(t, offsets, d_hat, std):
    duration = T["builtin_interfaces/msg/Duration"]
    points = []
    for dt, value, sigma in zip(offsets, d_hat, std, strict=True):
        sec, nanosec = _time(dt)
        points.append(T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array([value, sigma]), velocities=np.zeros(0),
            accelerations=np.zeros(0), effort=np.zeros(0),
            time_from_start=duration(sec=sec, nanosec=nanosec)))
    return T["trajectory_msgs/msg/JointTrajectory"](header=_header(t),
                                                   joint_names=["d", "d_std"], points=points)


def d_true(t):
    return 1e6 * np.cos(0.6 * t)


def theta_true(t):
    return 0.1 * np.sin(0.5 * t)


def delta_true(t):
    return 0.05 * np.cos(0.5 * t)


def write_run(bag, estimator=True):
    """A fake 100 s run: plant state, costs and true excitation at every MPC instant and,
    with ``estimator``, the estimator's state and the excitation estimated at every sensor
    sample of each period (stamped with the period's start, points at its samples)."""
    with BagWriter(bag) as writer:
        def put(name, type_name, msg, t):
            writer.write(itf.topic(NS, name), type_name,
                         bytes(STORE.serialize_cdr(msg, type_name)), int(round(t * 1e9)))

        for k in range(STEPS):
            t = STEP * k
            theta, delta = theta_true(t), delta_true(t)
            put(itf.TOPIC_STATE, "sensor_msgs/msg/JointState",
                _joint_state(t, itf.STATE_JOINT_NAMES, [theta, delta, 0.0, 0.0, 0.0, 100.0]),
                t)
            put(itf.TOPIC_EXCITATION, "geometry_msgs/msg/WrenchStamped",
                _excitation(t, d_true(t)), t)
            put(itf.TOPIC_COSTS, "sensor_msgs/msg/JointState",
                _joint_state(t, itf.COST_JOINT_NAMES,
                             [-0.01 * k, -0.01 * k, 1e-4 * k, 100.0, 100.0 * (k + 1), 0.0]),
                t)
            if not estimator:
                continue
            valid = 0.0 if k < 4 else 1.0
            put(TOPIC_ESTIMATE, "sensor_msgs/msg/JointState",
                _joint_state(t, ESTIMATE_NAMES,
                             [theta + THETA_ERROR, delta, 0.0, 0.0, 0.0, 100.0,
                              (1 + D_ERROR) * d_true(t), valid],
                             [1e-4, 1e-3, 0.0, 0.0, 0.0, 0.0, 2e4, 0.0]), t)
            offsets = STEP * np.arange(1, PER_STEP + 1) / PER_STEP
            put(TOPIC_ESTIMATED_EXCITATION, "trajectory_msgs/msg/JointTrajectory",
                _period_excitation(t, offsets, (1 + D_ERROR) * d_true(t + offsets),
                                   np.full(PER_STEP, 2e4)), t)
    return bag


def test_the_series_hold_the_estimates_at_every_sensor_sample(tmp_path):
    series = topic_series(load_bag(write_run(tmp_path / "bag")), NS)
    t, d_hat = series["d_hat_Nm"]
    assert t.size == STEPS * PER_STEP
    np.testing.assert_allclose(t, STEP * np.arange(1, STEPS * PER_STEP + 1) / PER_STEP,
                               atol=1e-9)
    np.testing.assert_allclose(d_hat, (1 + D_ERROR) * d_true(t), rtol=1e-12)
    np.testing.assert_allclose(series["d_hat_std_Nm"][1], 2e4)
    np.testing.assert_allclose(series["theta_hat_rad"][1] - series["theta_rad"][1],
                               THETA_ERROR, atol=1e-15)
    np.testing.assert_allclose(series["theta_hat_std_rad"][1], 1e-4)
    np.testing.assert_allclose(series["delta_rad_s"][1], delta_true(STEP * np.arange(STEPS)))


def test_report_of_an_estimator_run_scores_and_draws_the_estimates(tmp_path):
    bag = write_run(tmp_path / "bag")
    out = tmp_path / "report"
    write_report(bag, out)
    stored = json.loads((out / "summary.json").read_text())
    est = stored["estimation"]
    assert est["scored_from_s"] == pytest.approx(60.0)
    assert est["excitation_nrmse"] == pytest.approx(D_ERROR, rel=1e-9)
    assert est["theta_rmse_rad"] == pytest.approx(THETA_ERROR, rel=1e-6)
    assert est["delta_rmse_rad_s"] == pytest.approx(0.0, abs=1e-15)
    assert est["invalid_steps"] == 4
    assert (out / "estimation.png").stat().st_size > 10_000
    assert str(out / "estimation.png") in stored["files"]

    fig = estimation_figure(load_bag(bag), NS)
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert {"excitation_Nm_true", "d_hat_Nm", "d_hat_Nm_error", "theta_rad_true",
            "theta_hat_rad", "theta_hat_rad_error", "delta_rad_s_true",
            "delta_hat_rad_s"} <= gids
    labels = [t.get_text() for ax in fig.axes if ax.get_legend()
              for t in ax.get_legend().get_texts()]
    assert f"error, NRMSE {D_ERROR:.3g} after 60 s" in labels  # scored as the summary scores
    # angles in degrees, as in every figure; the labels no smaller than the ticks
    theta, = [line for ax in fig.axes for line in ax.get_lines()
              if line.get_gid() == "theta_hat_rad"]
    series = topic_series(load_bag(bag), NS)
    np.testing.assert_allclose(theta.get_ydata(),
                               series["theta_hat_rad"][1] * DEG_PER_RAD)
    assert theta.axes.get_ylabel().endswith("[deg]")
    assert style_faults(fig) == []


def test_a_run_without_the_estimator_is_reported_as_before(tmp_path):
    bag = write_run(tmp_path / "bag", estimator=False)
    out = tmp_path / "report"
    summary = write_report(bag, out)
    assert "estimation" not in summary
    assert not (out / "estimation.png").exists()
    assert (out / "overview.png").is_file()
    assert estimation_figure(load_bag(bag), NS) is None
    assert "estimation" not in summarize(load_bag(bag), NS)
