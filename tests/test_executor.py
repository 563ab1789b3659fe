"""LeanExecutor: the same callbacks, in the same way, as rclpy's SingleThreadedExecutor.

Every behaviour is checked on both executors (``kind``), so a difference shows up as a test
that passes on one and fails on the other.
"""

from __future__ import annotations

import os

import pytest
from helpers import spin_until
from rcl_interfaces.srv import GetParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Int32

from degwec_ros.executor import EXECUTOR_ENV, LeanExecutor, make_executor
from degwec_ros.polling import PolledGroup, never_called, take_all

KINDS = ("lean", "rclpy")


@pytest.fixture(params=KINDS)
def kind(request) -> str:
    return request.param


@pytest.fixture
def ex(kind, ros_context):
    executor = LeanExecutor(context=ros_context) if kind == "lean" \
        else SingleThreadedExecutor(context=ros_context)
    try:
        yield executor
    finally:
        executor.shutdown(timeout_sec=1.0)


def _node(ex, ros_context, name: str) -> Node:
    node = Node(name, context=ros_context)
    ex.add_node(node)
    return node


def _pub(node, topic="t", qos=10):
    return node.create_publisher(Int32, topic, qos)


def _send_until(ex, pub, received, n: int = 1, timeout_s: float = 10.0) -> bool:
    """Publish (again) until ``received`` holds ``n`` items: no sleep, no lost first message."""
    def condition() -> bool:
        if len(received) < n:
            pub.publish(Int32(data=len(received)))
        return len(received) >= n
    return spin_until(ex, condition, timeout_s)


def test_the_node_fixture_runs_on_the_executor_the_environment_names(executor):
    # CI runs the node tests a second time with DEGWEC_EXECUTOR=rclpy: there they must really
    # run on rclpy's executor
    expected = SingleThreadedExecutor if os.environ.get(EXECUTOR_ENV) == "rclpy" \
        else LeanExecutor
    assert type(executor) is expected


@pytest.mark.parametrize(("value", "expected"), [("rclpy", SingleThreadedExecutor),
                                                  ("", LeanExecutor), ("lean", LeanExecutor)])
def test_the_node_entry_point_spins_on_the_executor_the_environment_names(monkeypatch, value,
                                                                          expected):
    from degwec_ros.node_main import run_node

    spun = []

    def spin_once(self, timeout_sec=None) -> None:  # the entry point spins once at a time
        spun.append(type(self))
        raise KeyboardInterrupt  # a way out

    monkeypatch.setattr(SingleThreadedExecutor, "spin_once", spin_once)
    monkeypatch.setattr(LeanExecutor, "spin_once", spin_once)
    monkeypatch.setenv(EXECUTOR_ENV, value)
    run_node(lambda: Node("executor_probe"), "probe", args=["probe"])
    assert spun == [expected]


def test_make_executor_follows_the_environment(monkeypatch, ros_context):
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert isinstance(make_executor(ros_context), LeanExecutor)
    monkeypatch.setenv(EXECUTOR_ENV, "rclpy")
    assert type(make_executor(ros_context)) is SingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_ENV, "fancy")
    with pytest.raises(ValueError, match=r"DEGWEC_EXECUTOR='fancy': expected one of lean, rclpy"):
        make_executor(ros_context)


def test_subscriptions_plain_raw_and_with_message_info(ex, ros_context):
    node = _node(ex, ros_context, "subs")
    plain, raw, infos = [], [], []
    node.create_subscription(Int32, "t", lambda m: plain.append(m.data), 10)
    node.create_subscription(Int32, "t", lambda b: raw.append(b), 10, raw=True)
    node.create_subscription(Int32, "t", lambda m, info: infos.append((m.data, info)), 10)
    pub = _pub(node)
    assert spin_until(ex, lambda: pub.get_subscription_count() == 3)
    pub.publish(Int32(data=7))
    assert spin_until(ex, lambda: plain and raw and infos)
    assert plain == [7]
    assert deserialize_message(raw[0], Int32).data == 7
    assert infos[0][0] == 7 and infos[0][1]["received_timestamp"] > 0


def test_timer_fires_and_stops_when_cancelled(ex, ros_context):
    node = _node(ex, ros_context, "timers")
    ticks = []
    timer = node.create_timer(0.01, lambda: ticks.append(1))
    assert spin_until(ex, lambda: len(ticks) >= 3)
    timer.cancel()
    seen = len(ticks)
    for _ in range(5):
        ex.spin_once(timeout_sec=0.02)
    assert len(ticks) == seen


def test_service_and_client_through_spin_until_future_complete(ex, ros_context):
    server = _node(ex, ros_context, "server")
    client_node = _node(ex, ros_context, "client_node")

    def answer(request, response):
        response.values = []
        return response

    server.create_service(GetParameters, "ask", answer)
    client = client_node.create_client(GetParameters, "ask")
    assert spin_until(ex, client.service_is_ready)
    future = client.call_async(GetParameters.Request(names=["x"]))
    ex.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done() and future.result().values == []


def test_parameter_services_answer_as_for_ros2_param(ex, ros_context):
    """What ``ros2 param set/get`` does: the node's parameter services, from another node."""
    node = _node(ex, ros_context, "with_params")
    node.declare_parameter("gain", 1.0)
    other = _node(ex, ros_context, "param_client")
    client = AsyncParameterClient(other, "with_params")
    assert spin_until(ex, client.services_are_ready)
    future = client.set_parameters([Parameter("gain", value=2.5)])
    ex.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.result().results[0].successful
    assert node.get_parameter("gain").value == 2.5


def test_guard_condition_callback(ex, ros_context):
    node = _node(ex, ros_context, "guards")
    calls = []
    guard = node.create_guard_condition(lambda: calls.append(1))
    guard.trigger()
    assert spin_until(ex, lambda: calls)


def test_coroutine_callback_awaits_a_service_call(ex, ros_context):
    # Reentrant: with rclpy a suspended callback holds a mutually exclusive group (the
    # LeanExecutor does not model that; see its docstring).
    group = ReentrantCallbackGroup()
    node = _node(ex, ros_context, "coroutines")

    def answer(request, response):
        response.values = []
        return response

    node.create_service(GetParameters, "ask", answer, callback_group=group)
    client = node.create_client(GetParameters, "ask", callback_group=group)
    done = []

    async def on_message(msg) -> None:
        response = await client.call_async(GetParameters.Request(names=["x"]))
        done.append((msg.data, response.values))

    node.create_subscription(Int32, "t", on_message, 10, callback_group=group)
    pub = _pub(node)
    assert spin_until(ex, lambda: pub.get_subscription_count() == 1 and client.service_is_ready())
    pub.publish(Int32(data=3))
    assert spin_until(ex, lambda: done)
    assert done == [(3, [])]


def test_create_task_runs(ex, ros_context):
    _node(ex, ros_context, "tasks")
    task = ex.create_task(lambda a, b: a + b, 2, 3)
    assert spin_until(ex, task.done)
    assert task.result() == 5


def test_entities_created_and_destroyed_in_callbacks_take_effect(ex, ros_context):
    node = _node(ex, ros_context, "dynamic")
    first, second = [], []
    subs = {}

    def on_first(msg) -> None:
        first.append(msg.data)
        if "second" not in subs:
            node.destroy_subscription(subs.pop("first"))
            subs["second"] = node.create_subscription(
                Int32, "t", lambda m: second.append(m.data), 10)

    subs["first"] = node.create_subscription(Int32, "t", on_first, 10)
    pub = _pub(node)
    assert _send_until(ex, pub, first)
    assert _send_until(ex, pub, second)
    assert len(first) == 1  # destroyed: never called again


def test_polled_subscription_is_never_called_and_take_all_gets_its_queue(ex, ros_context):
    node = _node(ex, ros_context, "polled")
    sub = node.create_subscription(Int32, "t", never_called, 10, callback_group=PolledGroup())
    woke = []
    node.create_subscription(Int32, "t", lambda m: woke.append(m.data), 10)
    pub = _pub(node)
    assert spin_until(ex, lambda: pub.get_subscription_count() == 2)
    for i in range(3):
        pub.publish(Int32(data=i))
    assert spin_until(ex, lambda: len(woke) == 3)
    assert [m.data for m, _info in take_all(sub)] == [0, 1, 2]
    assert list(take_all(sub)) == []


def test_a_raising_callback_propagates_out_of_spin_once(ex, ros_context):
    node = _node(ex, ros_context, "raising")

    def boom() -> None:
        raise RuntimeError("callback failed")

    node.create_timer(0.01, boom)
    with pytest.raises(RuntimeError, match="callback failed"):
        for _ in range(200):
            ex.spin_once(timeout_sec=0.05)


def test_incompatible_qos_event_reaches_its_callback(ex, ros_context):
    node = _node(ex, ros_context, "events")
    events = []
    node.create_subscription(
        Int32, "q", lambda m: None, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    node.create_publisher(Int32, "q",
                          QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert spin_until(ex, lambda: events)
    assert events[0].total_count >= 1


def test_spin_ends_when_the_context_shuts_down(ex, ros_context):
    node = _node(ex, ros_context, "stopping")
    node.create_timer(0.02, ros_context.shutdown)
    try:
        ex.spin()
    except ExternalShutdownException:
        pass
    assert not ros_context.ok()
