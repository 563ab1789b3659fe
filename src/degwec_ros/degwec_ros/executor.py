"""A single-threaded rclpy executor that costs little per wake-up (the lockstep loop's nodes).

Why: in the lockstep loop every step wakes each node a few times (state, forecast, plan,
weights, ``/clock``), and rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` spends
about half a millisecond of CPU per wake-up here: it rebuilds its entity lists and a wait set
through Python generators, wraps each callback in a :class:`~rclpy.task.Task`, and after
every callback triggers its own guard condition, which costs one more, empty, wake-up.  With
six processes on two cores that overhead, not the solver, set the pace of ``degwec run``.

:class:`LeanExecutor` runs the same callbacks with the same semantics for what these nodes
use, and keeps its entity lists between waits:

* The lists of subscriptions, timers, services, clients, guard conditions and waitables (QoS
  event handlers) are rebuilt only after :meth:`wake` (rclpy calls it whenever a node creates
  or destroys an entity, and on shutdown) or after a node is added or removed.  Callback
  groups are consulted at that rebuild: an entity whose group refuses execution is not
  waited on (the recorder's never-wait group relies on that).  One thread only: the default
  groups always allow execution.
* Per wait: the ``rcl`` wait set of the current lists (made once per rebuild and refilled),
  every ready entity taken once and its callback called directly, in rclpy's order (timers,
  subscriptions, guard conditions, clients, services; waitables first).  No self-wake after
  a callback.  As with rclpy, the entities' handles are held while a spin waits and takes
  (not while callbacks run).
* QoS event handlers (incompatible QoS or type, liveliness, ...: two per publisher and per
  subscription, so most of a node's entities) are in the wait set every
  :data:`EVENT_POLL_S` only, not on every wake-up; a wait never blocks past the next poll, so
  an event is handled within that period (and :meth:`spin_once` may return without work).
* Coroutine callbacks (``async def``), :meth:`create_task` tasks and futures work as in rclpy:
  they run as :class:`~rclpy.task.Task` objects and are resumed on each spin until done.
  One difference: a suspended coroutine does not hold its mutually exclusive callback group
  (rclpy's executor runs no other callback of that group until the coroutine finishes).
* Exceptions raised by a callback propagate out of :meth:`spin_once`, as with rclpy.

Built on the same ``rcl`` wait-set binding rclpy's own executors use (Jazzy); every rclpy
internal it needs is named in :mod:`degwec_ros._rclpy_private`.  Set the environment
variable ``DEGWEC_EXECUTOR=rclpy`` to run the nodes on rclpy's ``SingleThreadedExecutor``
instead (:func:`make_executor`).

Measured with ``bench/bench_executor.py`` (one publish + wake-up + callback on a node shaped
like the MPC's): about 70 us of CPU per message here against 280 us with rclpy's executor.
"""

from __future__ import annotations

import inspect
import os
import threading
import time

from rclpy.event_handler import EventHandler
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    SingleThreadedExecutor,
    TimeoutObject,
)
from rclpy.task import Task
from rclpy.waitable import NumberOfEntities

from degwec_ros import _rclpy_private as private
from degwec_ros.timegrid import nanoseconds_from_seconds

__all__ = ["EVENT_POLL_S", "EXECUTOR_ENV", "EXECUTORS", "LeanExecutor", "make_executor"]

#: Environment variable choosing the executor of the node entry points.
EXECUTOR_ENV = "DEGWEC_EXECUTOR"
#: Its accepted values.
EXECUTORS = ("lean", "rclpy")
#: Period at which the QoS event handlers (incompatible QoS, incompatible type, ...) are
#: polled [s]: they are in the wait set at most this often, not on every wake-up.
EVENT_POLL_S = 0.1


def make_executor(context=None) -> Executor:
    """The executor named by ``$DEGWEC_EXECUTOR`` (``lean``, the default, or ``rclpy``)."""
    name = os.environ.get(EXECUTOR_ENV, "lean").strip().lower() or "lean"
    if name == "lean":
        return LeanExecutor(context=context)
    if name == "rclpy":
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"{EXECUTOR_ENV}={name!r}: expected one of {', '.join(EXECUTORS)}")


def _timeout_ns(timeout_sec) -> int:
    """rcl's wait timeout: -1 blocks, 0 polls."""
    if isinstance(timeout_sec, TimeoutObject):
        timeout_sec = timeout_sec.timeout
    if timeout_sec is None or timeout_sec < 0:
        return -1
    return int(timeout_sec * 1e9)


def _ready(wait_set, kind: str, entities, pointers) -> list:
    """The ``entities`` (whose handles have these ``pointers``) that the wait found ready."""
    if not entities:
        return []
    ready = wait_set.get_ready_entities(kind)
    if not ready:
        return []
    return [entity for entity, pointer in zip(entities, pointers, strict=True)
            if pointer in ready]


class _Layout:
    """What one wait set holds: built at a rebuild, reused by every wait until the next.

    :meth:`hold` enters the handles of its entities for one spin, :meth:`unhold` exits them;
    :meth:`release` also lets the wait sets go.
    """

    __slots__ = ("nodes", "subscriptions", "timers", "clients", "services", "guards",
                 "waitables", "events", "own_guards", "handles", "count", "event_count",
                 "pointers", "wait_sets", "held")

    def __init__(self, executor: LeanExecutor, nodes) -> None:
        def allowed(entity) -> bool:
            group = entity.callback_group
            return group is None or group.can_execute(entity)

        self.nodes = list(nodes)
        self.subscriptions, self.timers, self.clients = [], [], []
        self.services, self.guards, self.waitables, self.events = [], [], [], []
        for node in self.nodes:
            for sub in node.subscriptions:
                if allowed(sub):
                    self.subscriptions.append((sub, private.is_message_only(sub)))
            self.timers.extend(t for t in node.timers if allowed(t))
            self.clients.extend(c for c in node.clients if allowed(c))
            self.services.extend(s for s in node.services if allowed(s))
            self.guards.extend(g for g in node.guards if allowed(g))
            for waitable in node.waitables:
                if allowed(waitable):
                    kind = self.events if isinstance(waitable, EventHandler) else self.waitables
                    kind.append(waitable)
        # The executor's own guard condition (wake) and the SIGINT one wake the wait only.
        self.own_guards = private.wake_guards(executor)
        self.handles = ([s.handle for s, _ in self.subscriptions]
                        + [t.handle for t in self.timers] + [c.handle for c in self.clients]
                        + [s.handle for s in self.services]
                        + [g.handle for g in self.guards + self.own_guards])
        self.count = NumberOfEntities(
            len(self.subscriptions), len(self.guards) + len(self.own_guards),
            len(self.timers), len(self.clients), len(self.services))
        for waitable in self.waitables:
            self.count += waitable.get_num_entities()
        self.event_count = NumberOfEntities()
        for event in self.events:
            self.event_count += event.get_num_entities()
        self.pointers: dict[str, list[int]] | None = None
        self.wait_sets: dict[bool, object] = {}  # with / without the event handlers
        self.held: list = []

    def hold(self) -> None:
        """Enter every handle (kept alive and valid until :meth:`unhold`)."""
        try:
            for handle in self.handles:
                handle.__enter__()
                self.held.append(handle)
        except BaseException:
            self.unhold()
            raise
        if self.pointers is None:
            self.pointers = {
                "subscription": [s.handle.pointer for s, _ in self.subscriptions],
                "timer": [t.handle.pointer for t in self.timers],
                "client": [c.handle.pointer for c in self.clients],
                "service": [s.handle.pointer for s in self.services],
                "guard_condition": [g.handle.pointer for g in self.guards]}

    def unhold(self) -> None:
        """Exit the handles entered by :meth:`hold` (idempotent)."""
        while self.held:
            self.held.pop().__exit__(None, None, None)

    def release(self) -> None:
        """Let the wait sets go (and the handles, if held)."""
        self.unhold()
        for wait_set in self.wait_sets.values():
            wait_set.destroy_when_not_in_use()
        self.wait_sets.clear()

    def wait_set(self, context, with_events: bool):
        """The wait set for these entities (with or without the event handlers), empty."""
        wait_set = self.wait_sets.get(with_events)
        if wait_set is None:
            count = self.count + self.event_count if with_events else self.count
            with context.handle:
                wait_set = private.WaitSet(
                    count.num_subscriptions, count.num_guard_conditions, count.num_timers,
                    count.num_clients, count.num_services, count.num_events, context.handle)
            self.wait_sets[with_events] = wait_set
        wait_set.clear_entities()
        return wait_set


class LeanExecutor(Executor):
    """Single-threaded executor with cached entity lists and direct callback calls."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self._layout: _Layout | None = None
        self._stale = False
        self._spinning = False
        self._layout_lock = threading.Lock()
        self._events_due_ns = 0

    # --- entity bookkeeping --------------------------------------------------------------
    def _invalidate(self) -> None:
        """The lists are out of date: release them now unless a spin holds them."""
        with self._layout_lock:
            self._stale = True
            if not self._spinning and self._layout is not None:
                self._layout.release()
                self._layout = None

    def wake(self) -> None:
        """Rebuild the entity lists before the next wait (rclpy calls this on every change)."""
        self._invalidate()
        super().wake()

    def add_node(self, node) -> bool:
        added = super().add_node(node)
        self._invalidate()
        return added

    def remove_node(self, node) -> None:
        super().remove_node(node)
        self._invalidate()

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        done = super().shutdown(timeout_sec)
        self._invalidate()
        return done

    # --- spinning --------------------------------------------------------------------------
    def spin_once(self, timeout_sec: float | None = None) -> None:
        self._spin_once_impl(_timeout_ns(timeout_sec))

    def spin_once_until_future_complete(self, future, timeout_sec=None) -> None:
        # (the guard trigger of rclpy's wake, without this class's rebuild of the lists)
        future.add_done_callback(lambda _future: Executor.wake(self))
        if future.done():
            return
        self._spin_once_impl(_timeout_ns(timeout_sec))

    def _run_tasks(self) -> None:
        """Resume pending tasks (coroutines, create_task) once, before the next wait."""
        for task, _entity, _node in private.pending_tasks(self):
            if not task.executing() and not task.done():
                task()
                if task.exception() is not None:
                    private.remove_task(self, task)
                    raise task.exception()

    def _call(self, callback, *args) -> None:
        """Call a callback; a coroutine callback becomes a task (resumed until done)."""
        if inspect.iscoroutinefunction(callback):
            task = Task(callback, args, executor=self)
            private.add_task(self, task)
            task()
            if task.exception() is not None:
                raise task.exception()
        else:
            callback(*args)

    def _spin_once_impl(self, timeout_ns: int) -> None:
        if private.is_shut_down(self):
            return
        if private.has_tasks(self):
            self._run_tasks()
        with self._layout_lock:
            if private.is_shut_down(self):
                return
            nodes = self.get_nodes()
            layout = self._layout
            if self._stale or layout is None or layout.nodes != nodes:
                if layout is not None:
                    layout.release()
                self._stale = False
                layout = self._layout = _Layout(self, nodes)
            layout.hold()
            self._spinning = True
        try:
            self._wait_and_run(layout, timeout_ns)
        finally:
            with self._layout_lock:
                self._spinning = False
                layout.unhold()
                if (self._stale or private.is_shut_down(self)) and self._layout is not None:
                    self._layout.release()
                    self._layout = None

    def _wait_and_run(self, layout: _Layout, timeout_ns: int) -> None:
        # QoS events are rare and only inform: in the wait set every EVENT_POLL_S, and the
        # wait never blocks past the next such poll.
        now_ns = time.monotonic_ns()
        events = layout.events if now_ns >= self._events_due_ns else ()
        if events:
            self._events_due_ns = now_ns + nanoseconds_from_seconds(EVENT_POLL_S)
        elif layout.events:
            due = self._events_due_ns - now_ns
            timeout_ns = due if timeout_ns < 0 else min(timeout_ns, due)
        waitables = [*layout.waitables, *events]
        entered = []
        try:
            for waitable in waitables:
                waitable.__enter__()
                entered.append(waitable)
            wait_set = layout.wait_set(self.context, bool(events))
            for sub, _ in layout.subscriptions:
                wait_set.add_subscription(sub.handle)
            for client in layout.clients:
                wait_set.add_client(client.handle)
            for service in layout.services:
                wait_set.add_service(service.handle)
            for timer in layout.timers:
                wait_set.add_timer(timer.handle)
            for guard in layout.guards:
                wait_set.add_guard_condition(guard.handle)
            for own in layout.own_guards:
                wait_set.add_guard_condition(own.handle)
            for waitable in waitables:
                waitable.add_to_wait_set(wait_set)
            with self.context.handle:
                wait_set.wait(timeout_ns)
            if private.is_shut_down(self):
                return
            if not self.context.ok():
                raise ExternalShutdownException()
            pointers = layout.pointers
            ready_waitables = [w for w in waitables if w.is_ready(wait_set)]
            ready_timers = [t for t in _ready(wait_set, "timer", layout.timers,
                                              pointers["timer"])
                            if t.handle.is_timer_ready()]
            ready_subs = _ready(wait_set, "subscription", layout.subscriptions,
                                pointers["subscription"])
            ready_guards = _ready(wait_set, "guard_condition", layout.guards,
                                  pointers["guard_condition"])
            ready_clients = _ready(wait_set, "client", layout.clients, pointers["client"])
            ready_services = _ready(wait_set, "service", layout.services, pointers["service"])
            # Take what is ready while the handles are held, as rclpy does.
            taken_waitables = [(w, w.take_data()) for w in ready_waitables]
            for timer in ready_timers:
                timer.handle.call_timer()
            taken_subs = []
            for sub, message_only in ready_subs:
                info = private.take_message(sub, sub.raw)
                if info is not None:
                    taken_subs.append((sub, info[:1] if message_only else info))
            taken_clients = [(c, c.handle.take_response(c.srv_type.Response))
                             for c in ready_clients]
            taken_services = [(s, s.handle.service_take_request(s.srv_type.Request))
                              for s in ready_services]
        finally:
            for waitable in reversed(entered):
                waitable.__exit__(None, None, None)
            layout.unhold()
        for waitable, data in taken_waitables:
            for future in private.waitable_futures(waitable):
                private.bind_future(future, self)
            self._call(waitable.execute, data)
        for timer in ready_timers:
            self._call(timer.callback)
        for sub, args in taken_subs:
            self._call(sub.callback, *args)
        for guard in ready_guards:
            if guard.callback is not None:
                self._call(guard.callback)
        for client, (header, response) in taken_clients:
            if header is None:
                continue
            try:
                future = client.get_pending_request(header.request_id.sequence_number)
            except KeyError:
                continue  # the request was cancelled
            private.bind_future(future, self)
            future.set_result(response)
        for service, (request, header) in taken_services:
            if header is None:
                continue
            if inspect.iscoroutinefunction(service.callback):
                self._call(self._serve_async, service, request, header)
            else:
                service.send_response(service.callback(request, service.srv_type.Response()),
                                      header)

    @staticmethod
    async def _serve_async(service, request, header) -> None:
        response = await service.callback(request, service.srv_type.Response())
        service.send_response(response, header)
