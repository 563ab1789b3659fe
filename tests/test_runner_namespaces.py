"""Parallel ``--ros`` cases of an experiment share the exported domain and stay apart: each
case's nodes, topics and sim time (``/clock``) live in a namespace of its own, and a
``/clock`` of another system in the domain reaches none of them."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from degwec_bag import BagReader
from degwec_experiments import sweep
from degwec_plant.wave_spec import WaveSpec
from degwec_ros.timegrid import step_index
from degwec_system.scenario import Scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]

RECORD = str(Path(__file__).parent / "data" / "wave_records_excerpt.csv")
T0, STEP_S = 100.0, 0.5


class ForeignClock:
    """Another system's /clock in the domain, ticking from a thread while the cases run."""

    def __init__(self, context) -> None:
        self.node = Node(f"foreign_clock_{os.getpid()}", context=context)
        self.publisher = self.node.create_publisher(Clock, "/clock", 10)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._tick, daemon=True)
        self.thread.start()

    def _tick(self) -> None:
        t = 0
        while not self.stop.wait(0.05):
            t += 1
            self.publisher.publish(Clock(clock=Time(sec=10_000 + t)))

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.node.destroy_node()


def test_parallel_ros_cases_in_one_domain_give_the_offline_figures_and_separate_bags(
        ros_context, tmp_path):
    scenarios = [Scenario(wave=WaveSpec(record=RECORD, column=column), duration_s=4.0,
                          horizon_s=5.0, step_s=STEP_S, plant="nominal", t0=T0, w2=w2)
                 for column, w2 in (("seed_1_Nm", 0.1), ("seed_4_Nm", 0.6))]
    offline = [sweep.closed_loop_case(s, f"offline {i}") for i, s in enumerate(scenarios)]
    ros = [sweep.closed_loop_case(s, f"ros {i}", ros=True) for i, s in enumerate(scenarios)]
    expected = sweep.run_cases(offline, tmp_path / "offline", jobs=1)
    # Both ROS cases at once, in the domain of this test process (no domain id given), with
    # a third system's /clock there.
    foreign = ForeignClock(ros_context)
    try:
        results = sweep.run_cases(ros, tmp_path / "ros", jobs=2)
    finally:
        foreign.close()
    n = scenarios[0].n_steps
    namespaces = {sweep.ros_namespace(case) for case in ros}
    assert len(namespaces) == 2
    for off, case in zip(offline, ros, strict=True):
        a, b = expected[off.key]["result"], results[case.key]["result"]
        assert b["summary"]["complete"] and b["summary"]["mpc_steps"] == n
        assert b["summary"]["J1_MJ"] == a["summary"]["J1_MJ"]
        assert b["summary"]["J2"] == a["summary"]["J2"]
        assert b["trace"]["u_kV2"] == a["trace"]["u_kV2"]
        ns = sweep.ros_namespace(case)
        with BagReader(tmp_path / "ros" / "bags" / case.key) as reader:
            topics = {t.name for t in reader.topics}
            clock = [step_index(deserialize_message(m.data, Clock).clock, T0, STEP_S)
                     for m in reader.messages([f"{ns}/clock"])]
        # Only this case's topics, and only its own clock: one tick per instant.
        assert topics and all(t.startswith(ns + "/") for t in topics), topics
        assert clock == list(range(n + 1))
        assert b["summary"]["namespace"] == ns
        log = (tmp_path / "ros" / "logs" / case.key / "plant.log").read_text()
        assert f"[{ns.strip('/')}.plant]" in log, "the plant runs in the case's namespace"
