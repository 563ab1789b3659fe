#!/usr/bin/env python3
"""Cost of building and reading the system's per-step messages: message classes vs CDR bytes.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_cdr.py ...``)::

    bench/bench_cdr.py [--repeat 200]

For every fast path of :mod:`degwec_ros.cdr` it times, in one process, what a node would do
without it (``objects``: build the message from the generated Python classes and serialize
it with rclpy, or deserialize it with rclpy and parse the message) against what the nodes do
(``bytes``):

* the three JointTrajectory messages of every lockstep step (forecast and plan: 121 points
  x 1 joint; prediction: 121 points x 7 joints): :func:`trajectory_bytes` /
  :func:`parse_trajectory_bytes`;
* the state (JointState, 6 named values): :func:`named_values_bytes` /
  :func:`parse_state_bytes`;
* the MPC's status (DiagnosticArray, two dozen key/values): :func:`status_bytes` (it is read
  through rclpy's deserializer either way);
* ``/clock``, the excitation (WrenchStamped) and the flap's joint state: built only;
* ``stamp``: the header stamp of a state, read without the rest (:func:`header_stamp_ns`).

Figures are medians in microseconds per message ("-": no such path); compare the ratios,
not the absolute values (shared machines are noisy).
"""

from __future__ import annotations

import argparse
import statistics
import time

import _env  # noqa: F401 - first: a clear message outside the project's environment
import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_ros import topics as itf
from degwec_ros.cdr import encode_clock, encode_joint_state, encode_wrench_stamped
from degwec_ros.messages import (
    header_stamp_ns,
    named_values_bytes,
    named_values_msg,
    parse_named_values,
    parse_state_bytes,
    parse_trajectory,
    parse_trajectory_bytes,
    stamp_from_seconds,
    status_bytes,
    status_msg,
    trajectory_bytes,
    trajectory_msg,
)

#: A per-step status of the MPC node (the keys it publishes, typical values).
MPC_STATUS = {"status": "Solve_Succeeded", "success": True, "iterations": 5, "solve_ms": 3.61,
              "fallback": "none", "retried_cold": False, "w1": 0.05, "w2": 0.95,
              "step_index": 1234, "weights_stale": False, "weights_step_index": 1234,
              "objective": -0.0123, "time_limit_hits": 0, "solves": 1235, "failures": 0,
              "fallbacks": 0, "dropped_states": 0, "dropped_forecasts": 0,
              "dropped_weights": 0, "repeated_states": 0, "plans_published": 1235,
              "stale_weight_solves": 0, "solver_exceptions": 0}

CASES = (
    ("forecast", [itf.EXCITATION_JOINT], "effort", 1),
    ("plan", [itf.INPUT_JOINT], "positions", 1),
    ("prediction", list(itf.PREDICTION_JOINT_NAMES), "positions", len(itf.PREDICTION_JOINT_NAMES)),
)


def _median_us(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="timed repetitions per case")
    parser.add_argument("--points", type=int, default=121, help="points per trajectory")
    args = parser.parse_args()
    step = 0.5
    stamp_ns = 12_500_000_000
    stamp = stamp_from_seconds(12.5)

    def timed(fn) -> float:
        return _median_us(fn, args.repeat)

    print(f"{'message':<11} {'build objects':>14} {'build bytes':>12} {'ratio':>7} "
          f"{'read objects':>13} {'read bytes':>11} {'ratio':>7}   [us per message]")
    for name, joints, field, width in CASES:
        samples = np.random.default_rng(1).normal(size=(args.points, width))
        data = trajectory_bytes(stamp_ns, joints, step, samples, field)
        _row(name,
             timed(lambda j=joints, s=samples, f=field: serialize_message(
                 trajectory_msg(stamp, j, step, s, f))),
             timed(lambda j=joints, s=samples, f=field: trajectory_bytes(stamp_ns, j, step, s,
                                                                         f)),
             timed(lambda j=joints, d=data, f=field: parse_trajectory(
                 deserialize_message(d, JointTrajectory), j, step, 2, f)),
             timed(lambda j=joints, d=data, f=field: parse_trajectory_bytes(d, j, step, 2, f)))
    names, state = itf.STATE_JOINT_NAMES, [0.1, -0.02, 1.0, 2.0, 3.0, 450.0]
    data = named_values_bytes(stamp_ns, names, state)
    _row("state",
         timed(lambda: serialize_message(named_values_msg(stamp, names, state))),
         timed(lambda: named_values_bytes(stamp_ns, names, state)),
         timed(lambda: parse_named_values(deserialize_message(data, JointState), names)),
         timed(lambda: parse_state_bytes(data)))
    _row("status",
         timed(lambda: serialize_message(
             status_msg(stamp, "mpc", "degwec_mpc", 0, "solved", MPC_STATUS))),
         timed(lambda: status_bytes(stamp_ns, "mpc", "degwec_mpc", 0, "solved", MPC_STATUS)))

    def clock_msg() -> Clock:
        msg = Clock()
        msg.clock = stamp
        return msg

    def wrench_msg() -> WrenchStamped:
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = stamp, itf.FLAP_JOINT
        msg.wrench.torque.y = -1.5e6
        return msg

    def joint_msg() -> JointState:
        return JointState(header=wrench_msg().header, name=[itf.FLAP_JOINT], position=[0.1],
                          velocity=[-0.02], effort=[1.5e6])

    _row("clock", timed(lambda: serialize_message(clock_msg())),
         timed(lambda: encode_clock(stamp_ns)))
    _row("excitation", timed(lambda: serialize_message(wrench_msg())),
         timed(lambda: encode_wrench_stamped(stamp_ns, itf.FLAP_JOINT,
                                             torque=(0.0, -1.5e6, 0.0))))
    _row("joint_state", timed(lambda: serialize_message(joint_msg())),
         timed(lambda: encode_joint_state(stamp_ns, [itf.FLAP_JOINT], [0.1], [-0.02],
                                          [1.5e6])))
    data = named_values_bytes(stamp_ns, names, state)
    _row("stamp", None, None,
         timed(lambda: deserialize_message(data, JointState).header.stamp),
         timed(lambda: header_stamp_ns(data, JointState)))


def _row(name: str, b_obj: float | None, b_raw: float | None, r_obj: float | None = None,
         r_raw: float | None = None) -> None:
    print(f"{name:<11} {_pair(b_obj, b_raw, 14, 12)} {_pair(r_obj, r_raw, 13, 11)}")


def _pair(obj: float | None, raw: float | None, width_obj: int, width_raw: int) -> str:
    """``objects bytes ratio`` columns, or dashes where there is no such path."""
    if obj is None or raw is None:
        return f"{'-':>{width_obj}} {'-':>{width_raw}} {'-':>7}"
    return f"{_us(obj):>{width_obj}} {_us(raw):>{width_raw}} {obj / raw:7.1f}"


def _us(value: float) -> str:
    return f"{value:.0f}" if value >= 10 else f"{value:.1f}"


if __name__ == "__main__":
    main()
