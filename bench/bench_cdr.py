#!/usr/bin/env python3
"""Cost of building and reading the system's per-step messages: message classes vs CDR bytes.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_cdr.py ...``)::

    bench/bench_cdr.py [--repeat 200]

For the three JointTrajectory messages of every lockstep step (forecast and plan: 121 points
x 1 joint; prediction: 121 points x 7 joints) it times, in one process:

* ``objects``: build the message from the generated Python classes (one JointTrajectoryPoint
  and one Duration per point) and serialize it with rclpy, as a publisher does;
* ``bytes``: :func:`degwec_ros.messages.trajectory_bytes` (what the nodes publish);
* reading: rclpy's deserializer + :func:`parse_trajectory` against
  :func:`parse_trajectory_bytes` (what the nodes do with a raw subscription: the bytes the
  nodes publish are read at their known offsets, see :mod:`degwec_ros.cdr`);
* the same for the state (JointState, 6 named values) and the MPC's status (DiagnosticArray,
  two dozen key/values): :func:`named_values_bytes` / :func:`parse_state_bytes` and
  :func:`status_bytes` / :func:`status_values_bytes`.

Figures are medians in microseconds per message; compare the ratios, not the absolute
values (shared machines are noisy).
"""

from __future__ import annotations

import argparse
import statistics
import time

import _env  # noqa: F401 - first: a clear message outside the project's environment
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_ros import topics as itf
from degwec_ros.messages import (
    named_values_bytes,
    named_values_msg,
    parse_state,
    parse_state_bytes,
    parse_trajectory,
    parse_trajectory_bytes,
    stamp_from_seconds,
    status_bytes,
    status_msg,
    status_values,
    status_values_bytes,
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
    print(f"{'message':<11} {'build objects':>14} {'build bytes':>12} {'ratio':>7} "
          f"{'read objects':>13} {'read bytes':>11} {'ratio':>7}   [us per message]")
    for name, joints, field, width in CASES:
        samples = np.random.default_rng(1).normal(size=(args.points, width))
        stamp = stamp_from_seconds(12.5)
        data = trajectory_bytes(12_500_000_000, joints, step, samples, field)

        def build_objects(joints=joints, samples=samples, field=field, stamp=stamp):
            serialize_message(trajectory_msg(stamp, joints, step, samples, field))

        def build_bytes(joints=joints, samples=samples, field=field):
            trajectory_bytes(12_500_000_000, joints, step, samples, field)

        def read_objects(joints=joints, data=data, field=field):
            parse_trajectory(deserialize_message(data, JointTrajectory), joints, step, 2, field)

        def read_bytes(joints=joints, data=data, field=field):
            parse_trajectory_bytes(data, joints, step, 2, field)

        b_obj, b_raw = _median_us(build_objects, args.repeat), _median_us(build_bytes, args.repeat)
        r_obj, r_raw = _median_us(read_objects, args.repeat), _median_us(read_bytes, args.repeat)
        _row(name, b_obj, b_raw, r_obj, r_raw)
    stamp = stamp_from_seconds(12.5)
    state = [0.1, -0.02, 1.0, 2.0, 3.0, 450.0]
    data = named_values_bytes(12_500_000_000, itf.STATE_JOINT_NAMES, state)
    _row("state",
         _median_us(lambda: serialize_message(
             named_values_msg(stamp, itf.STATE_JOINT_NAMES, state)), args.repeat),
         _median_us(lambda: named_values_bytes(12_500_000_000, itf.STATE_JOINT_NAMES, state),
                    args.repeat),
         _median_us(lambda: parse_state(deserialize_message(data, JointState)), args.repeat),
         _median_us(lambda: parse_state_bytes(data), args.repeat))
    data = status_bytes(12_500_000_000, "mpc", "degwec_mpc", 0, "solved", MPC_STATUS)
    _row("mpc status",
         _median_us(lambda: serialize_message(
             status_msg(stamp, "mpc", "degwec_mpc", 0, "solved", MPC_STATUS)), args.repeat),
         _median_us(lambda: status_bytes(12_500_000_000, "mpc", "degwec_mpc", 0, "solved",
                                         MPC_STATUS), args.repeat),
         _median_us(lambda: status_values(deserialize_message(data, DiagnosticArray)),
                    args.repeat),
         _median_us(lambda: status_values_bytes(data), args.repeat))


def _row(name: str, b_obj: float, b_raw: float, r_obj: float, r_raw: float) -> None:
    print(f"{name:<11} {b_obj:14.0f} {b_raw:12.0f} {b_obj / b_raw:7.1f} "
          f"{r_obj:13.0f} {r_raw:11.0f} {r_obj / r_raw:7.1f}")


if __name__ == "__main__":
    main()
