"""Shared fixtures of the system tests: isolated ROS 2 contexts, executors and condition waits.

Every test that touches ROS gets its own :class:`rclpy.context.Context` and executor; DDS
discovery stays on this host and each pytest process uses its own domain id (the repository's
``conftest.py``), so that parallel test runs never see each other's nodes. The helpers the test
modules import are in ``helpers.py``.
"""

from __future__ import annotations

from typing import Callable, Iterator

import pytest
from helpers import spin_until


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


@pytest.fixture
def spin() -> Callable[..., bool]:
    """The :func:`helpers.spin_until` helper as a fixture."""
    return spin_until
