"""A single-threaded rclpy executor with less Python per wake-up than SingleThreadedExecutor.

rclpy's SingleThreadedExecutor rebuilds its wait set from every node's entities on
every spin, wraps each callback in a Task coroutine and yields it through a generator;
at 500 Hz that bookkeeping, not the callbacks, is most of a node's CPU. This executor
keeps the same semantics for what the package's nodes use (subscriptions, timers,
services, clients, guard conditions, waitables such as QoS event handlers, tasks and
futures) and differs in four ways:

- The entity lists and the wait set are rebuilt only when a node gains or loses an
  entity (or a node is added or removed), not on every spin.
- A ready subscription is drained (up to `drain` messages), not taken once per wait.
- QoS event handlers are waited on at most every `event_period` seconds.
- Callbacks run directly; a coroutine callback becomes a Task of this executor.

Callback groups are not consulted: one thread runs one callback at a time, so every
group's exclusion holds trivially.
"""

from __future__ import annotations

import inspect
import time
from typing import Any

from rclpy.event_handler import EventHandler
from rclpy.executors import Executor, ExternalShutdownException, ShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec


class _Entities:
    """(handle, entity) pairs of the executor's nodes, and a wait set sized for them."""

    def __init__(self, executor: LeanExecutor, nodes: list[Any]) -> None:
        def pairs(kind: str) -> list[tuple[Any, Any]]:
            return [(e.handle, e) for node in nodes for e in getattr(node, kind)]

        self.subs, self.timers = pairs("subscriptions"), pairs("timers")
        self.services, self.clients = pairs("services"), pairs("clients")
        self.guards = pairs("guards")
        self.waitables: list[Any] = [w for node in nodes for w in node.waitables]
        # QoS event handlers (one or two per publisher and subscription) are polled at most
        # every event_period: they report incompatible QoS or lost messages, nothing urgent,
        # and adding them all to every wait is most of a busy recorder's executor time.
        self.other_waitables = [w for w in self.waitables if not isinstance(w, EventHandler)]
        own = [g.handle for g in (executor._guard, executor._sigint_gc) if g is not None]
        self.guard_handles = [h for h, _g in self.guards] + own
        counts = [len(self.subs), len(self.guard_handles), len(self.timers), len(self.clients), len(self.services), 0]
        for w in self.waitables:
            n = w.get_num_entities()
            counts[0] += n.num_subscriptions
            counts[1] += n.num_guard_conditions
            counts[2] += n.num_timers
            counts[3] += n.num_clients
            counts[4] += n.num_services
            counts[5] += n.num_events
        self.wait_set = _rclpy.WaitSet(*counts, executor.context.handle)


def _ready(wait_set: Any, kind: str, entities: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
    """The (handle, entity) pairs the wait set reports ready, in their order."""
    pointers = wait_set.get_ready_entities(kind)
    return [(h, e) for h, e in entities if h.pointer in pointers] if pointers else []


def _signature(nodes: list[Any]) -> tuple[int, ...]:
    """Entity counts per node: a cross-check, since rclpy nodes wake their executor on every change."""
    sig: list[int] = []
    for node in nodes:
        sig += [id(node), len(node._subscriptions), len(node._timers), len(node._services), len(node._clients),
                len(node._guards), sum(1 for _ in node.waitables)]
    return tuple(sig)


class LeanExecutor(Executor):
    """Single-threaded executor that rebuilds its wait set only when the graph of entities changes."""

    def __init__(self, *, context: Any = None, drain: int = 64, event_period: float = 0.1) -> None:
        super().__init__(context=context)
        self.drain = drain
        self.event_period = event_period
        self._next_event_poll = 0.0
        self._entities: _Entities | None = None
        self._sig: tuple[int, ...] = ()

    def _current(self) -> _Entities:
        nodes = self.get_nodes()
        sig = _signature(nodes)
        if self._entities is None or sig != self._sig:
            self._entities = _Entities(self, nodes)
            self._sig = sig
        return self._entities

    def wake(self) -> None:
        self._entities = None
        super().wake()

    def add_node(self, node: Any) -> bool:
        self._entities = None
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        self._entities = None
        super().remove_node(node)

    def _run(self, callback: Any, *args: Any) -> None:
        result = callback(*args)
        if inspect.iscoroutine(result):
            self.create_task(result)

    def _run_tasks(self) -> None:
        with self._tasks_lock:
            tasks = [t for t, _e, _n in self._tasks]
        if not tasks:
            return
        for task in tasks:
            if not task.done():
                task()
        with self._tasks_lock:
            self._tasks = [ten for ten in self._tasks if not ten[0].done()]

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if self._is_shutdown:
            raise ShutdownException()
        self._run_tasks()
        ent = self._current()
        ws = ent.wait_set
        ws.clear_entities()
        for add, entities in ((ws.add_subscription, ent.subs), (ws.add_timer, ent.timers),
                              (ws.add_client, ent.clients), (ws.add_service, ent.services)):
            for handle, _e in entities:
                add(handle)
        for handle in ent.guard_handles:
            ws.add_guard_condition(handle)
        now = time.monotonic()
        polled = ent.waitables if now >= self._next_event_poll else ent.other_waitables
        if polled is ent.waitables:
            self._next_event_poll = now + self.event_period
        for w in polled:
            w.add_to_wait_set(ws)
        with self._tasks_lock:
            pending = bool(self._tasks)
        ws.wait(0 if pending else timeout_sec_to_nsec(timeout_sec))
        if self._is_shutdown:
            raise ShutdownException()
        if not self._context.ok():
            raise ExternalShutdownException()
        # Waitables first, while the wait set still describes them.
        for w in [w for w in polled if w.is_ready(ws)]:
            data = w.take_data()
            for future in w._futures:
                future._set_executor(self)
            self.create_task(w.execute, data)
        for handle, tmr in _ready(ws, "timer", ent.timers):
            if handle.is_timer_ready():
                handle.call_timer()
                self._run(tmr.callback)
        for handle, sub in _ready(ws, "subscription", ent.subs):
            self._drain(handle, sub)
        for _h, gc in _ready(ws, "guard_condition", ent.guards):
            if gc.callback is not None:
                self._run(gc.callback)
        for handle, client in _ready(ws, "client", ent.clients):
            self._answer(handle, client)
        for handle, srv in _ready(ws, "service", ent.services):
            self._serve(handle, srv)
        self._run_tasks()

    def _answer(self, handle: Any, client: Any) -> None:
        """A response arrived: complete the future of its request."""
        header, response = handle.take_response(client.srv_type.Response)
        if header is None:
            return
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:
            return  # the request was cancelled
        future._set_executor(self)
        future.set_result(response)

    def _serve(self, handle: Any, srv: Any) -> None:
        """A request arrived: call the service and send its response (later, for a coroutine)."""
        request, header = handle.service_take_request(srv.srv_type.Request)
        if header is None:
            return
        response = srv.callback(request, srv.srv_type.Response())
        if inspect.iscoroutine(response):
            self.create_task(self._respond(srv, response, header))
        else:
            srv.send_response(response, header)

    @staticmethod
    async def _respond(srv: Any, pending: Any, header: Any) -> None:
        srv.send_response(await pending, header)

    def _drain(self, handle: Any, sub: Any) -> None:
        message_only = sub._callback_type is Subscription.CallbackType.MessageOnly
        for _ in range(self.drain):
            taken = handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            if message_only:
                self._run(sub.callback, taken[0])
            else:
                self._run(sub.callback, *taken)

    def spin_once_until_future_complete(self, future: Any, timeout_sec: Any = None) -> None:
        future.add_done_callback(lambda _f: self.wake())
        self.spin_once(timeout_sec)

