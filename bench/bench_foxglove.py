#!/usr/bin/env python3
"""CPU cost of the Foxglove bridge (degwec-foxglove) per step, with and without a client.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_foxglove.py ...``)::

    bench/bench_foxglove.py [--steps 2000] [--rate 200]

The bridge runs as its own process (``degwec-foxglove``, port 0). This process publishes the
system's message mix of one lockstep step (plant/state, plant/costs, /clock, mpc/plan and
wave/forecast with 121 points, mpc/status) ``--steps`` times at ``--rate`` steps per second
of wall time, first with no client, then with a WebSocket client subscribed to every channel
(it reads and drops what arrives). The figures are the CPU seconds of the bridge process
(user + system, from ``/proc``) per 1000 steps and per 1000 forwarded messages, and the
messages the client received.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time

import _env  # noqa: F401 - first: a clear message outside the project's environment

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

import rclpy  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from degwec_foxglove import SUBPROTOCOL  # noqa: E402
from degwec_ros import topics as itf  # noqa: E402

PREFIX = "/degwec_bench_fox"
#: points of a plan or forecast (60 s horizon at 0.5 s)
POINTS = 121


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s]."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _trajectory(joint: str, k: int, effort: bool) -> JointTrajectory:
    msg = JointTrajectory(joint_names=[joint])
    for j in range(POINTS):
        point = JointTrajectoryPoint(time_from_start=Duration(sec=j // 2,
                                                              nanosec=(j % 2) * 500_000_000))
        if effort:
            point.effort = [float(k + j)]
        else:
            point.positions = [float(k + j)]
        msg.points.append(point)
    return msg


class Source:
    """Publishers of one step's message mix under :data:`PREFIX`."""

    def __init__(self, node: Node) -> None:
        t = lambda name: itf.topic(PREFIX, name)  # noqa: E731
        self.state = node.create_publisher(JointState, t(itf.TOPIC_STATE), itf.STREAM)
        self.costs = node.create_publisher(JointState, t(itf.TOPIC_COSTS), itf.STREAM)
        self.clock = node.create_publisher(Clock, f"{PREFIX}/clock_bench", itf.CLOCK)
        self.plan = node.create_publisher(JointTrajectory, t(itf.TOPIC_PLAN), itf.STREAM)
        self.forecast = node.create_publisher(JointTrajectory, t(itf.TOPIC_FORECAST), itf.STREAM)
        self.status = node.create_publisher(DiagnosticArray, t(itf.TOPIC_MPC_STATUS),
                                            itf.STATUS)
        self.per_step = 6

    def step(self, k: int) -> None:
        self.clock.publish(Clock())
        self.state.publish(JointState(name=list(itf.STATE_JOINT_NAMES), position=[0.1 * k] * 6))
        self.costs.publish(JointState(name=list(itf.COST_JOINT_NAMES), position=[0.2 * k] * 6))
        self.forecast.publish(_trajectory(itf.EXCITATION_JOINT, k, effort=True))
        self.plan.publish(_trajectory(itf.INPUT_JOINT, k, effort=False))
        values = [KeyValue(key=f"key_{i}", value=f"{k * i}") for i in range(14)]
        self.status.publish(DiagnosticArray(status=[DiagnosticStatus(name="mpc: solver",
                                                                     values=values)]))


class Client(threading.Thread):
    """A WebSocket client that subscribes to every advertised channel and counts frames."""

    def __init__(self, port: int, topics: int) -> None:
        super().__init__(daemon=True)
        self.port, self.topics = port, topics
        self.received = 0
        self.subscribed = threading.Event()
        self.stop = threading.Event()

    def run(self) -> None:
        from websockets.sync.client import connect

        with connect(f"ws://127.0.0.1:{self.port}", subprotocols=[SUBPROTOCOL]) as ws:
            channels: dict[str, int] = {}
            while len(channels) < self.topics:
                frame = ws.recv(timeout=30.0)
                if isinstance(frame, str) and json.loads(frame).get("op") == "advertise":
                    channels.update({c["topic"]: c["id"] for c in json.loads(frame)["channels"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": cid} for i, cid in enumerate(channels.values())]}))
            self.subscribed.set()
            while not self.stop.is_set():
                try:
                    frame = ws.recv(timeout=0.1)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[:1] == b"\x01":
                    self.received += 1


def _publish(source: Source, steps: int, rate: float) -> float:
    """Publish ``steps`` steps paced at ``rate`` per second; returns the wall time [s]."""
    start = time.monotonic()
    for k in range(steps):
        source.step(k)
        delay = start + (k + 1) / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return time.monotonic() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per phase")
    parser.add_argument("--rate", type=float, default=200.0, help="steps per second")
    args = parser.parse_args()

    rclpy.init()
    node = Node("bench_foxglove_source")
    source = Source(node)
    bridge = subprocess.Popen(
        [sys.executable, "-m", "degwec_foxglove.nodes.foxglove_node", "--ros-args",
         "-p", "port:=0", "-p", f"topic_prefix:={PREFIX}", "--log-level", "info"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "RCUTILS_LOGGING_BUFFERED_STREAM": "0"})
    try:
        port = 0
        while not port:
            line = bridge.stderr.readline()
            if not line:
                raise SystemExit(f"bridge ended (exit {bridge.wait()}) before its address")
            match = re.search(r"Foxglove: ws://[\d.]+:(\d+)", line)
            port = int(match.group(1)) if match else 0
        threading.Thread(target=lambda: [None for _ in bridge.stderr], daemon=True).start()
        _publish(source, 50, args.rate)  # the bridge discovers the topics
        time.sleep(1.0)
        rows = []
        for phase in ("no client", "client subscribed to every topic"):
            client = None
            if phase != "no client":
                client = Client(port, topics=source.per_step)
                client.start()
                if not client.subscribed.wait(30.0):
                    raise SystemExit("the client did not subscribe within 30 s")
                time.sleep(1.0)  # the bridge subscribes on its next discovery pass
            cpu0 = _cpu_s(bridge.pid)
            wall = _publish(source, args.steps, args.rate)
            time.sleep(0.2)
            cpu = _cpu_s(bridge.pid) - cpu0
            received = 0
            if client is not None:
                client.stop.set()
                client.join(5.0)
                received = client.received
            messages = args.steps * source.per_step
            rows.append((phase, wall, cpu, received, messages))
        print(f"bridge CPU, {args.steps} steps of {source.per_step} messages at "
              f"{args.rate:g} steps/s:")
        for phase, wall, cpu, received, messages in rows:
            line = (f"  {phase:34s} {cpu:6.2f} s CPU over {wall:5.1f} s "
                    f"({100 * cpu / wall:4.1f} % of a core) = {1e3 * cpu / args.steps:6.3f} ms "
                    "per step")
            if received:
                line += (f", {1e3 * cpu / received:6.3f} s per 1000 forwarded messages "
                         f"(client received {received} of {messages})")
            print(line)
    finally:
        bridge.terminate()
        bridge.wait(10.0)
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
