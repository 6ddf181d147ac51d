"""
A lean single-threaded executor over rclpy's wait-set API.

Why not rclpy's executors (measured on the 2-core machine, rclpy 9.1.2 wheels;
``bench/executors.py``): ``SingleThreadedExecutor`` rebuilds a Python wait set
and a coroutine ``Task`` for every callback (2-2.5x this loop's CPU); the
``EventsExecutor``'s ``spin()`` busy-loops at ~0.9 cores and never runs
timers here.  Its ``spin_once`` loop is the one close rival: 165 us per echoed
message against this loop's 225 us in the bench, but only about 4 % on a
composed fig6 run, where ``publish`` dominates (README, "Timing"); this loop
stays because it is what the nodes' scheduling and the tests are built on.

This loop keeps one ``_rclpy.WaitSet`` sized for the nodes' entities, waits
on it, takes every ready message (raw CDR bytes for subscriptions created
with ``raw=True``) and calls the callback directly: no tasks, no coroutines,
no signature inspection.  Services (parameters), timers, guard conditions and
waitables (QoS event handlers) are served too, so a node stays a full ROS
citizen (``ros2 param``, incompatible-QoS warnings).

It does not patch rclpy: it only uses rclpy's public handles
(``Subscription.handle``, ``Timer.handle``, ``Service.handle``), the same
ones rclpy's own executors use.
"""

from __future__ import annotations

import inspect
import time
from typing import Callable, Iterable

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.timer import TimerInfo

from .intra import BUS


def _wants_info(cb: Callable) -> str | None:
    try:
        for p in inspect.signature(cb).parameters.values():
            if p.annotation is TimerInfo or p.annotation == 'TimerInfo':
                return p.name
    except (TypeError, ValueError):
        pass
    return None


class LeanExecutor:
    """
    Serve the entities of one or more nodes from one thread.

    ``spin_until(stop)`` returns when ``stop()`` is true or the context shuts
    down; it wakes at least every ``max_wait`` seconds to look at ``stop``
    (Python signal handlers only run between waits).
    """

    def __init__(
        self,
        nodes: Iterable,
        *,
        context=None,
        max_wait: float = 0.05,
        slow_period: float = 0.05,
        batch_period: float = 0.0,
    ):
        self.nodes = list(nodes)
        self.context = context or self.nodes[0].context
        self.max_wait_ns = int(max_wait * 1e9)
        self.slow_period_ns = int(slow_period * 1e9)
        # a node that needs no low latency (the recorder) waits at most this often and takes
        # what came meanwhile in one go: a wait on the wait set costs more than a take
        self.batch_ns = int(batch_period * 1e9)
        self._last_wait = 0
        self._next_slow = 0
        self._slow_n = -1  # the first slow pass looks at everything
        self._sig = None
        self._bus_gen = BUS.generation

    def _signature(self):
        # rclpy's Node keeps its entities in these lists (the public properties are generators);
        # a change (a subscription destroyed, a timer added) rebuilds the wait sets
        return tuple(
            (
                len(n._subscriptions),
                len(n._timers),
                len(n._services),
                len(n._clients),
                len(n._guards),
                # rclpy keeps them in a private list (the property is a generator, 10x slower)
                len(n._Node__waitables) if hasattr(n, '_Node__waitables')
                else sum(1 for _ in n.waitables),
            )
            for n in self.nodes
        )

    def _build(self) -> None:
        subs, timers, services, clients, guards, waitables = [], [], [], [], [], []
        for n in self.nodes:
            subs += list(n.subscriptions)
            timers += list(n.timers)
            services += list(n.services)
            clients += list(n.clients)
            guards += list(n.guards)
            waitables += list(n.waitables)
        # the fast set: what the loop runs on (data, timers, guards), waited on every time
        self._sub_list = [(s.handle, s.msg_type, s.raw, s.callback) for s in subs]
        self._timers = {t.handle.pointer: (t, _wants_info(t.callback)) for t in timers}
        self._guards = {g.handle.pointer: g for g in guards}
        self._fast = _rclpy.WaitSet(
            len(subs), len(guards), len(timers), 0, 0, 0, self.context.handle
        )
        # the slow set: parameter services, clients and QoS event handlers, polled every
        # slow_period
        # (a parameter set answers within it); attaching them to every wait would cost more than
        # the callbacks themselves at 200 Hz
        n_ev = n_subs = n_gc = n_tmr = n_cli = n_srv = 0
        for w in waitables:
            c = w.get_num_entities()
            n_subs += c.num_subscriptions
            n_gc += c.num_guard_conditions
            n_tmr += c.num_timers
            n_cli += c.num_clients
            n_srv += c.num_services
            n_ev += c.num_events
        self._services = {s.handle.pointer: s for s in services}
        self._clients = {c.handle.pointer: c for c in clients}
        self._waitables = waitables
        self._slow = _rclpy.WaitSet(
            n_subs,
            n_gc,
            n_tmr,
            len(clients) + n_cli,
            len(services) + n_srv,
            n_ev,
            self.context.handle,
        )
        self._sig = self._signature()
        self._bus_gen = BUS.generation

    def spin_once(self, timeout_ns: int | None = None) -> None:
        if self._sig is None:
            self._build()  # later changes are looked for in the slow pass (every slow_period)
        ws = self._fast
        if self.batch_ns:
            rest = self._last_wait + self.batch_ns - time.monotonic_ns()
            if rest > 0:
                time.sleep(rest * 1e-9)
            self._last_wait = time.monotonic_ns()
        ws.clear_entities()
        for h, *_ in self._sub_list:
            ws.add_subscription(h)
        for t, _ in self._timers.values():
            ws.add_timer(t.handle)
        for g in self._guards.values():
            ws.add_guard_condition(g.handle)
        wait = self.max_wait_ns if timeout_ns is None else timeout_ns
        wait = min(wait, max(0, self._next_slow - time.monotonic_ns()))
        bus = BUS.queue if BUS.enabled else None
        if bus:
            wait = 0  # samples from the nodes beside: look at DDS, then hand them over
        ws.wait(wait)
        if not self.context.ok():
            return
        for p in ws.get_ready_entities('timer'):
            t, info_arg = self._timers.get(p, (None, None))
            if t is None or not t.handle.is_timer_ready():
                continue
            try:
                info = t.handle.call_timer_with_info()
            except Exception:  # noqa: BLE001  (cancelled meanwhile)
                continue
            if t.callback is None:
                continue
            if info_arg is None:
                t.callback()
            else:
                t.callback(
                    **{
                        info_arg: TimerInfo(
                            expected_call_time=info['expected_call_time'],
                            actual_call_time=info['actual_call_time'],
                            clock_type=t.clock.clock_type,
                        )
                    }
                )
        ready = ws.get_ready_entities('subscription')
        if ready:
            for h, typ, raw, cb in self._sub_list:
                if h.pointer in ready:
                    # take every queued sample: one wait for a burst
                    while True:
                        got = h.take_message(typ, raw)
                        if got is None:
                            break
                        cb(got[0])
        if bus:
            BUS.drain()
        if BUS.generation != self._bus_gen:
            self._build()  # a subscriber of the bus took a DDS reader: wait on it from now on
        if time.monotonic_ns() >= self._next_slow:
            self._next_slow = time.monotonic_ns() + self.slow_period_ns
            self._slow_n += 1
            if self._sig != self._signature():
                self._build()  # a callback created or destroyed an entity
            self._spin_slow(self._slow_n % self.EVENTS_EVERY)

    #: each QoS event handler is looked at every this many slow passes (0.5 s), a tenth of
    #: them in each pass: a whole vehicle's 18 nodes have about 200 of them; adding them all to
    #: every slow pass took 1-2 ms of the one loop 20 times a second, and all of them every
    #: tenth pass took 2.5-2.9 ms at once, the last thing the loop did before 5 of the 9 late
    #: ticks of a traced wall-time vehicle run (issue #19)
    EVENTS_EVERY = 10

    def _spin_slow(self, part: int | None = None) -> None:
        """
        Serve services and clients; look at the QoS event handlers of slice ``part``.

        ``part`` k: the handlers k, k + EVENTS_EVERY, ...; None: every handler.
        """
        waitables = (
            self._waitables if part is None else self._waitables[part::self.EVENTS_EVERY]
        )
        ws = self._slow
        ws.clear_entities()
        for s in self._services.values():
            ws.add_service(s.handle)
        for c in self._clients.values():
            ws.add_client(c.handle)
        for w in waitables:
            w.add_to_wait_set(ws)
        ws.wait(0)
        if not self.context.ok():
            return
        for p in ws.get_ready_entities('service'):
            srv = self._services.get(p)
            if srv is None:
                continue
            req, header = srv.handle.service_take_request(srv.srv_type.Request)
            if header is not None:
                srv.send_response(srv.callback(req, srv.srv_type.Response()), header)
        for p in ws.get_ready_entities('client'):
            cli = self._clients.get(p)
            if cli is None:
                continue
            header, response = cli.handle.take_response(cli.srv_type.Response)
            if header is not None:
                try:
                    fut = cli.get_pending_request(header.request_id.sequence_number)
                except KeyError:
                    pass
                else:
                    fut.set_result(response)
        for w in waitables:
            if w.is_ready(ws):
                coro = w.execute(w.take_data())
                try:
                    coro.send(None)
                except StopIteration:
                    pass

    def drain(self, nodes: Iterable, quiet: float = 0.1, limit: float = 1.0) -> int:
        """
        Take every sample still queued for ``nodes``' subscriptions (or arriving meanwhile).

        For a node that must not lose what arrived when it is told to stop (the recorder: a
        signal ends the loop between two takes, and the nodes' final reports come just before
        it). Returns when no sample came for ``quiet`` seconds, or after ``limit``; the number
        of samples taken.
        """
        want = {id(n) for n in nodes}
        subs = [
            (s.handle, s.msg_type, s.raw, s.callback)
            for n in self.nodes if id(n) in want
            for s in n.subscriptions
        ]
        if not subs or not self.context.ok():
            return 0
        ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, self.context.handle)
        taken = 0
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline and self.context.ok():
            ws.clear_entities()
            for h, *_ in subs:
                ws.add_subscription(h)
            ws.wait(int(quiet * 1e9))
            ready = ws.get_ready_entities('subscription')
            if not ready:
                break
            for h, typ, raw, cb in subs:
                if h.pointer in ready:
                    while (got := h.take_message(typ, raw)) is not None:
                        cb(got[0])
                        taken += 1
        return taken

    def spin_until(self, stop: Callable[[], bool]) -> None:
        while not stop() and self.context.ok():
            self.spin_once()
