"""The rclpy internals that :mod:`degwec_ros.executor` and :mod:`degwec_ros.polling` use.

rclpy (Jazzy, 7.1) has no public API for a wait loop of one's own; its own executors use
the names below.  They are named here and nowhere else, each with what it is and what
breaks if rclpy changes it.  ``tests/test_executor.py`` runs every kind of entity through
the lean executor and rclpy's, so an rclpy that changes one of them fails there first;
``DEGWEC_EXECUTOR=rclpy`` runs the nodes without the lean executor (the polled
subscriptions still take their messages with :func:`take_message`).
"""

from __future__ import annotations

from rclpy.impl.implementation_singleton import rclpy_implementation as _implementation

__all__ = ["WaitSet", "take_message", "wake_guards", "is_shut_down", "has_tasks", "pending_tasks",
           "add_task", "remove_task", "is_message_only", "bind_future", "waitable_futures"]

#: The ``rcl`` wait set of the C extension (``rclpy_implementation.WaitSet``): made from the
#: entity counts and the context handle; ``clear_entities``, ``add_subscription`` /
#: ``add_timer`` / ``add_client`` / ``add_service`` / ``add_guard_condition`` (entity
#: handles), ``wait(timeout_ns)``, ``get_ready_entities(kind)`` (handle pointers),
#: ``destroy_when_not_in_use``.  If it is renamed or its signature changes, the lean
#: executor cannot wait: every node fails at its first spin.
#:
#: The entity handles (``entity.handle``, public) are used with their C-extension methods:
#: ``pointer``, the context manager that keeps a handle valid, and
#: ``take_message(msg_type, raw)`` (subscriptions), ``is_timer_ready()`` and
#: ``call_timer()`` (timers), ``take_response(type)`` (clients),
#: ``service_take_request(type)`` (services).  A change there breaks the entity kind
#: concerned (the executor tests name it).
WaitSet = _implementation.WaitSet


def take_message(subscription, raw: bool):
    """``(message, message_info)`` of the next queued message of ``subscription`` (bytes if
    ``raw``), None if none; the caller holds the handle.  Subscription handle method
    ``take_message``: if it changes, no subscription receives anything."""
    return subscription.handle.take_message(subscription.msg_type, raw)


def wake_guards(executor) -> list:
    """The executor's own guard conditions: ``Executor._guard`` (triggered by ``wake()``,
    i.e. when a node adds or removes an entity) and ``Executor._sigint_gc`` (Ctrl-C).
    If renamed, new entities and Ctrl-C no longer interrupt a blocking wait."""
    return [guard for guard in (executor._guard, executor._sigint_gc) if guard]


def is_shut_down(executor) -> bool:
    """``Executor._is_shutdown``, set by ``Executor.shutdown()``.  If renamed, a spin after
    shutdown raises AttributeError instead of returning."""
    return executor._is_shutdown


def has_tasks(executor) -> bool:
    """True if ``Executor._tasks`` holds any task (finished ones included; no lock taken)."""
    return bool(executor._tasks)


def pending_tasks(executor) -> list:
    """The executor's task list ``Executor._tasks`` (entries ``(task, entity, node)``, guarded
    by ``Executor._tasks_lock``) without the finished tasks, which are dropped from it.
    ``Executor.create_task`` appends there; if renamed, tasks and coroutine callbacks stop
    being resumed."""
    with executor._tasks_lock:
        executor._tasks = [entry for entry in executor._tasks if not entry[0].done()]
        return list(executor._tasks)


def add_task(executor, task) -> None:
    """Append ``task`` to ``Executor._tasks`` (as ``create_task`` does)."""
    with executor._tasks_lock:
        executor._tasks.append((task, None, None))


def remove_task(executor, task) -> None:
    """Drop ``task`` from ``Executor._tasks``."""
    with executor._tasks_lock:
        executor._tasks = [entry for entry in executor._tasks if entry[0] is not task]


def is_message_only(subscription) -> bool:
    """True if the callback takes the message only, False if also the message info
    (``Subscription._callback_type``).  If renamed, the executor cannot tell the two
    callback signatures apart: every subscription fails at its first message."""
    return subscription._callback_type is subscription.CallbackType.MessageOnly


def bind_future(future, executor) -> None:
    """``Future._set_executor``: the future's done callbacks are scheduled on ``executor``
    (as rclpy does for a client's response).  If renamed, service calls awaited in a
    coroutine callback never resume."""
    future._set_executor(executor)


def waitable_futures(waitable) -> list:
    """``Waitable._futures``: the futures a waitable completes (e.g. an action client's).
    If renamed, awaiting them in a coroutine callback never resumes."""
    return waitable._futures
