#!/usr/bin/env python3
"""Benchmark of the bag recorder: sustained message rate without drops, and memory over time.

A publisher process sends the system's message mix (one lockstep step = /clock, excitation,
forecast, joint states, state, costs, plant status, plan, prediction, MPC status, weights,
weight index, weight status: 13 messages, about 20 kB, with the horizon of 121 samples) at a
target total message rate; the recorder (``degwec-recorder``, a separate process as in
``degwec run --bag``) records it.  For each rate the script prints the rate the publisher
reached, the messages recorded vs published, and the recorder's CPU time and peak RSS.
A soak run then samples the recorder's RSS once per second.

The system's own rate in lockstep at full speed is about 2000 messages/s; the target is to
record at least 10x that without drops, with flat memory.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_recorder.py ...``)::

    bench/bench_recorder.py                      # rates 2k..40k msg/s, 4 s each, 30 s soak
    bench/bench_recorder.py --rates 20000 --seconds 10 --soak-seconds 120
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _env  # noqa: F401 - first: a clear message outside the project's environment

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

NS = "/degwec_bench"
HORIZON = 121


def _step_messages():
    """(relative topic, message class, QoS, message) of one lockstep step."""
    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Int32
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from degwec_ros import topics as itf

    def trajectory(names, positions=None, effort=None):
        msg = JointTrajectory(joint_names=list(names))
        for k in range(HORIZON):
            point = JointTrajectoryPoint(time_from_start=Duration(sec=k // 2,
                                                                  nanosec=(k % 2) * 500000000))
            if positions is not None:
                point.positions = [0.123456789 * (k + 1)] * positions
            if effort is not None:
                point.effort = [1.0e6 + k] * effort
            msg.points.append(point)
        return msg

    def status(name, n):
        return DiagnosticArray(status=[DiagnosticStatus(
            name=name, message="ok",
            values=[KeyValue(key=f"key_{i}", value=f"{i * 1.2345:.4f}") for i in range(n)])])

    return [
        (itf.TOPIC_CLOCK, Clock, itf.CLOCK, Clock()),
        (itf.TOPIC_EXCITATION, WrenchStamped, itf.STREAM, WrenchStamped()),
        (itf.TOPIC_FORECAST, JointTrajectory, itf.STREAM,
         trajectory([itf.EXCITATION_JOINT], effort=1)),
        (itf.TOPIC_JOINT_STATES, JointState, itf.STREAM,
         JointState(name=[itf.FLAP_JOINT], position=[0.1], velocity=[0.2], effort=[0.3])),
        (itf.TOPIC_STATE, JointState, itf.STREAM,
         JointState(name=list(itf.STATE_JOINT_NAMES),
                    position=[0.1] * len(itf.STATE_JOINT_NAMES))),
        (itf.TOPIC_COSTS, JointState, itf.STREAM,
         JointState(name=list(itf.COST_JOINT_NAMES), position=[0.1] * 5)),
        (itf.TOPIC_PLANT_STATUS, DiagnosticArray, itf.STATUS, status("plant", 6)),
        (itf.TOPIC_PLAN, JointTrajectory, itf.STREAM,
         trajectory([itf.INPUT_JOINT], positions=1)),
        (itf.TOPIC_PREDICTION, JointTrajectory, itf.STREAM,
         trajectory(itf.PREDICTION_JOINT_NAMES, positions=len(itf.PREDICTION_JOINT_NAMES))),
        (itf.TOPIC_MPC_STATUS, DiagnosticArray, itf.STATUS, status("mpc", 8)),
        (itf.TOPIC_WEIGHTS, JointState, itf.LATCHED,
         JointState(name=list(itf.WEIGHT_JOINT_NAMES), position=[0.5, 0.5])),
        (itf.TOPIC_WEIGHT_INDEX, Int32, itf.LATCHED, Int32(data=6)),
        (itf.TOPIC_WEIGHT_STATUS, DiagnosticArray, itf.STATUS, status("weight_ctrl", 5)),
    ]


# -- publisher process ----------------------------------------------------------------
def run_publisher(rate: float, seconds: float) -> None:
    """Publish the step mix at ``rate`` messages/s for ``seconds``; print counts as JSON."""
    import rclpy
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from degwec_ros import topics as itf

    rclpy.init()
    node = Node("bench_publisher")
    mix = []
    for name, cls, qos, msg in _step_messages():
        topic = itf.topic(NS, name) if not name.startswith("/") else NS + name
        # Large publisher queues: the benchmark measures the recorder, not a publisher queue
        # that overflows (latched topics keep depth 1 in the system, but there they are
        # published once per weight change, not every step).
        from rclpy.qos import QoSProfile
        depth_qos = QoSProfile(history=qos.history, depth=1000,
                               reliability=qos.reliability, durability=qos.durability)
        mix.append((node.create_publisher(cls, topic, depth_qos), serialize_message(msg)))
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p, _ in mix):
        if time.monotonic() > deadline:
            raise SystemExit("publisher: recorder did not subscribe within 30 s")
        rclpy.spin_once(node, timeout_sec=0.05)
    print("start", flush=True)
    step_period = len(mix) / rate
    published = 0
    nbytes = 0
    start = time.monotonic()
    next_step = start
    end = start + seconds
    while time.monotonic() < end:
        for publisher, data in mix:
            publisher.publish(data)
            nbytes += len(data)
        published += len(mix)
        next_step += step_period
        delay = next_step - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    elapsed = time.monotonic() - start
    for publisher, _ in mix:
        publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    print(json.dumps({"published": published, "elapsed_s": elapsed, "bytes": nbytes}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


# -- recorder process and measurements ------------------------------------------------
def _idle_cpu(workdir: Path, seconds: float = 5.0) -> float:
    """CPU share of a recorder subscribed to nothing (its polling and housekeeping) [-]."""
    recorder = _start_recorder(workdir / "idle", "none")
    try:
        time.sleep(2.0)  # start-up
        _, cpu0 = _proc_stats(recorder.pid)
        time.sleep(seconds)
        _, cpu1 = _proc_stats(recorder.pid)
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.communicate(timeout=60)
    return (cpu1 - cpu0) / seconds


def _proc_stats(pid: int) -> tuple[float, float]:
    """(RSS [MiB], CPU user+system [s]) of a process, from /proc."""
    rss = 0.0
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1]) / 1024.0
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return rss, (int(fields[11]) + int(fields[12])) / ticks


def _start_recorder(bag: Path, compression: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "degwec_bag.nodes.recorder_node", "--ros-args",
           "-p", f"bag_path:={bag}", "-p", f"namespace:={NS}", "-p", "include_clock:=true",
           "-p", f"compression:={compression}", "--log-level", "warn"]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _recorded(bag: Path) -> int:
    from degwec_bag import read_metadata

    return read_metadata(bag).message_count


def measure(rate: float, seconds: float, compression: str, workdir: Path,
            sample_rss: bool = False) -> dict:
    bag = workdir / f"bench_{int(rate)}_{compression}_{int(time.time() * 1000)}"
    recorder = _start_recorder(bag, compression)
    samples = []
    try:
        publisher = subprocess.Popen(
            [sys.executable, __file__, "--publish", "--rate", str(rate),
             "--seconds", str(seconds)], stdout=subprocess.PIPE, text=True)
        publisher.stdout.readline()  # "start": subscriptions matched, publishing begins
        _, cpu0 = _proc_stats(recorder.pid)
        t0 = time.monotonic()
        while publisher.poll() is None:
            if sample_rss:
                samples.append((time.monotonic() - t0, *_proc_stats(recorder.pid)))
            time.sleep(1.0 if sample_rss else 0.2)
        out = publisher.stdout.read().strip().splitlines()
        if publisher.returncode != 0 or not out:
            raise RuntimeError(f"publisher failed (status {publisher.returncode})")
        result = json.loads(out[-1])
        peak_rss, cpu = _proc_stats(recorder.pid)
        cpu -= cpu0
    finally:
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=60)
    if recorder.returncode != 0:
        raise RuntimeError(f"recorder failed: {err}")
    result.update(rate_target=rate, recorded=_recorded(bag), recorder_cpu_s=cpu,
                  recorder_rss_mib=peak_rss, bag_mib=sum(
                      p.stat().st_size for p in bag.glob("*.mcap")) / 2**20,
                  rss_samples=samples)
    return result


def main(argv=None) -> int:
    from degwec_bag import COMPRESSIONS, DEFAULT_COMPRESSION

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="2000,10000,20000,30000,40000",
                        help="comma-separated total message rates [msg/s]")
    parser.add_argument("--seconds", type=float, default=4.0, help="duration per rate [s]")
    parser.add_argument("--soak-seconds", type=float, default=30.0,
                        help="duration of the memory soak run [s] (0: skip)")
    parser.add_argument("--soak-rate", type=float, default=2000.0,
                        help="message rate of the soak run [msg/s]")
    parser.add_argument("--compression", default=DEFAULT_COMPRESSION, choices=COMPRESSIONS)
    parser.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, default=2000.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        run_publisher(args.rate, args.seconds)
        return 0
    with tempfile.TemporaryDirectory(prefix="degwec_bench_") as tmp:
        workdir = Path(tmp)
        print(f"recorder benchmark: 13-message lockstep mix, compression={args.compression}, "
              f"{args.seconds:g} s per rate")
        print(f"{'target':>8} {'published':>10} {'pub rate':>10} {'recorded':>9} "
              f"{'dropped':>8} {'MB/s':>6} {'rec CPU':>8} {'RSS MiB':>8}")
        for rate in (float(r) for r in args.rates.split(",")):
            r = measure(rate, args.seconds, args.compression, workdir)
            pub_rate = r["published"] / r["elapsed_s"]
            print(f"{rate:8.0f} {r['published']:10d} {pub_rate:10.0f} {r['recorded']:9d} "
                  f"{r['published'] - r['recorded']:8d} "
                  f"{r['bytes'] / r['elapsed_s'] / 1e6:6.1f} "
                  f"{100 * r['recorder_cpu_s'] / r['elapsed_s']:7.0f}% "
                  f"{r['recorder_rss_mib']:8.1f}", flush=True)
        print(f"idle recorder (no topics): {100 * _idle_cpu(workdir):.1f}% CPU")
        if args.soak_seconds > 0:
            r = measure(args.soak_rate, args.soak_seconds, args.compression, workdir,
                        sample_rss=True)
            rss = [s[1] for s in r["rss_samples"]]
            half = len(rss) // 2
            print(f"soak: {args.soak_rate:.0f} msg/s for {args.soak_seconds:g} s, "
                  f"{r['published']} published, {r['recorded']} recorded, "
                  f"bag {r['bag_mib']:.0f} MiB")
            if rss:
                print(f"  recorder RSS [MiB]: first {rss[0]:.1f}, min {min(rss):.1f}, "
                      f"max {max(rss):.1f}, last {rss[-1]:.1f}; mean of first half "
                      f"{sum(rss[:half]) / max(half, 1):.1f}, of second half "
                      f"{sum(rss[half:]) / max(len(rss) - half, 1):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
