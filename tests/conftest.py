"""Shared fixtures: isolated ROS 2 contexts, executors and condition waits.

Every test that touches ROS gets its own :class:`rclpy.context.Context` and executor, DDS
discovery stays on this host, and each pytest process uses its own domain id so that
parallel test runs never see each other's nodes.
"""

from __future__ import annotations

import os
import time
from typing import Callable, Iterator

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))


@pytest.fixture
def ros_context() -> Iterator[object]:
    """A fresh, initialised rclpy Context that is shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context) -> Iterator[object]:
    """The nodes' executor (``$DEGWEC_EXECUTOR``: the LeanExecutor unless ``rclpy``),
    bound to ``ros_context``."""
    from degwec_ros.executor import make_executor

    ex = make_executor(ros_context)
    try:
        yield ex
    finally:
        ex.shutdown(timeout_sec=1.0)


def spin_until(executor, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or the steady-clock timeout expires.

    Returns the final value of ``condition()``; never sleeps for a fixed time.
    """
    deadline = time.monotonic() + timeout_s
    while not condition():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return bool(condition())
        executor.spin_once(timeout_sec=min(0.05, remaining))
    return True


@pytest.fixture
def spin() -> Callable[..., bool]:
    """The :func:`spin_until` helper as a fixture."""
    return spin_until


class GatedSolver:
    """A solver Function that does not start until the test opens the gate (a 'hang')."""

    def __init__(self, solver, gate):
        self.solver, self.gate, self.calls = solver, gate, 0

    def __call__(self, **kwargs):
        self.calls += 1
        self.gate.wait()
        return self.solver(**kwargs)

    def stats(self):
        return self.solver.stats()
