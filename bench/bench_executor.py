#!/usr/bin/env python3
"""CPU and wall time per delivered message: LeanExecutor against rclpy's executor.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/bench_executor.py ...``)::

    bench/bench_executor.py [--messages 3000]

One process, one node shaped like the MPC node (three publishers, four subscriptions, a
timer, the parameter services, the QoS event handlers that come with every publisher and
subscription).  A publisher of the same process sends a small message, the executor spins
until its callback has run, and so on: the figure is the cost of one publish + one
wake-up + one callback, in microseconds, for each executor in turn (interleaved rounds, the
median of them).  Compare the ratio, not the absolute values (shared machines are noisy).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import _env  # noqa: F401 - first: a clear message outside the project's environment

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from degwec_ros.executor import LeanExecutor  # noqa: E402

EXECUTORS = {"lean": LeanExecutor, "rclpy": SingleThreadedExecutor}


def _round(kind: str, messages: int) -> tuple[float, float]:
    """(CPU us, wall us) per message for one executor, in a fresh context."""
    context = Context()
    rclpy.init(context=context)
    try:
        node = Node(f"bench_{kind}", context=context)
        for i in range(3):
            node.create_publisher(Int32, f"out_{i}", 10)
        received: list[int] = []
        for i in range(4):
            node.create_subscription(Int32, f"in_{i}", lambda m: received.append(m.data), 10)
        node.create_timer(10.0, lambda: None)
        source = node.create_publisher(Int32, "in_0", 10)
        executor = EXECUTORS[kind](context=context)
        executor.add_node(node)
        while source.get_subscription_count() < 1:
            executor.spin_once(timeout_sec=0.01)

        def send(n: int) -> None:
            for i in range(n):
                target = len(received) + 1
                source.publish(Int32(data=i))
                while len(received) < target:
                    executor.spin_once(timeout_sec=1.0)

        send(100)  # warm-up
        cpu, wall = time.process_time(), time.perf_counter()
        send(messages)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        executor.shutdown()
        node.destroy_node()
        return 1e6 * cpu / messages, 1e6 * wall / messages
    finally:
        context.try_shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=3000, help="messages per round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    args = parser.parse_args()
    figures: dict[str, list[tuple[float, float]]] = {kind: [] for kind in EXECUTORS}
    for _ in range(args.rounds):
        for kind in EXECUTORS:
            figures[kind].append(_round(kind, args.messages))
    print(f"{'executor':<10} {'CPU us':>8} {'wall us':>8}   [per message: publish + wake-up "
          "+ callback]")
    medians = {}
    for kind, rows in figures.items():
        cpu = statistics.median(r[0] for r in rows)
        wall = statistics.median(r[1] for r in rows)
        medians[kind] = cpu
        print(f"{kind:<10} {cpu:8.0f} {wall:8.0f}")
    print(f"CPU ratio rclpy / lean: {medians['rclpy'] / medians['lean']:.2f}")


if __name__ == "__main__":
    main()
