"""
What every sdbm_ros node shares: parameters from the spec table, QoS, inputs, timing health.

Parameters
----------
Declared once from :data:`sdbm_ros.core.param_specs.NODE_PARAMS` with a
description, unit and a real FloatingPointRange/IntegerRange, so rclpy itself
refuses out-of-range values.  Cross-parameter rules are checked in the on-set
callback by the same core builder the node uses (``build``), which names the
reason; an accepted change is committed in the post-set callback as a new
immutable snapshot ``self.cfg`` that the next cycle reads (atomic).

Scheduling
----------
The chain is event driven (:mod:`sdbm_ros.core.schedule`): only the plant
has a timer at the rate; every other node computes when the input that
triggers it arrives.  Inputs are raw CDR (:mod:`sdbm_ros.core.interface`),
checked by an :class:`~sdbm_ros.core.schedule.InputSlot` (non-finite,
implausible and badly stamped samples are rejected and counted).  With
``lockstep`` (simulated time) a node computes tick k only once every input
stamped t_k is in, which makes a run reproducible bit for bit.  A slow
steady-clock timer runs the watchdogs and publishes ``/diagnostics``.

QoS (docs/interface.md): periodic topics are published reliable, transient
local, keep last 400 (a recorder that matches late or falls behind catches
up); the nodes subscribe reliable and volatile, so any publisher can feed a
node.  State topics (mode, status) are transient-local, depth 1,
so a late subscriber gets the current state.

"""

from __future__ import annotations

import collections
import functools
import signal
import sys
import time
from typing import Any, Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import realtime
from .intra import BUS
from .middleware import use_package_dds_profile
from ..core.errors import ConfigError, SdbmError
from ..core.interface import PARAMETERS, StampedCodec
from ..core.param_specs import did_you_mean, NODE_PARAMS, ParamSpec, unknown_overrides
from ..core.schedule import InputSlot, SHUTDOWN_GRACE_S, TimingStats

# : publishers of periodic topics: transient local, so that a recorder that matches a little late
# (discovery
# : is not instant) still gets the run from its first sample; offering it refuses nobody (only a
# subscription
#: that asks for it refuses volatile publishers, and no node subscription asks for it)
#: depth 400 (2 s at 200 Hz, was 100): a reliable writer drops what a lagging reader has not yet
#: taken once its history is full; on a loaded 2-core machine the recorder of a 4-SDBM vehicle
#: fell 0.57 s behind and lost 3.7 % of the samples with 100
PERIODIC_PUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=400,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# : subscriptions of the nodes to periodic topics: reliable, volatile (any publisher can feed a
# node).
# : Best effort was tried for lossy links between hosts: on this machine it dropped 1.4 % of the
# plant's
# : samples at the controller even on localhost, idle (reliable: none), so the graph stays
# reliable.
#: Keep last 10: on a lossy link it bounds what a reliable reader holds back while it waits for
#: a lost sample's repair.  100 was tried (session 13): no valid sample lost beside junk from a
#: second writer (10 and 25 lost 6 % then, before the hostile sender stamped on the grid), but
#: the cross-host test then let the wheel slide (s 0.09-0.45 against s_R 0.03) in 2 of 4
#: clean-clone runs on a host that stole 6-27 % of the CPU: protection first, 10 stays
PERIODIC_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: what tools that must not lose a sample (recorders, tests) subscribe with
RELIABLE_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: state topics (controller/mode, driver/status): the last value reaches late subscribers
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
DIAG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: kept for tools that subscribe to graph topics
GRAPH_QOS = RELIABLE_SUB_QOS

STEADY = RclClock(clock_type=ClockType.STEADY_TIME)


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, description=spec.doc(), read_only=spec.read_only)
    if spec.type is float and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)
        ]
    elif spec.type is int and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(map(str, spec.choices))
    return d


def stamp_ns(msg) -> int:
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


def set_stamp(msg, ns: int) -> None:
    msg.header.stamp.sec = ns // 1_000_000_000
    msg.header.stamp.nanosec = ns % 1_000_000_000


FAILED = []  # (node name, traceback) of callbacks that raised; run() exits 1 then


#: how long a stopping process waits for its nodes' final /diagnostics to be acknowledged [s]:
#: a report that a busy reader (the recorder) has not acknowledged when the writer goes is not
#: sent again; 0.3 s lost a driver's final report to the bag once on a loaded CI host (the
#: launcher, a lighter reader, had it: its summary said t = 1.95 s, the bag 0.90 s); the
#: process's shutdown watchdog (SHUTDOWN_GRACE_S, 3 s) leaves room for this and the
#: recorder's drain (at most 1 s); this package's number
FINAL_ACK_S = 1.0


def guarded(fn):
    """
    Wrap a callback: quiet when the context is already shut down, fatal otherwise.

    An executor only logs what a callback raises and carries on; a node
    whose loop raised must instead stop, so its launcher sees it die.
    """
    import traceback

    @functools.wraps(fn)
    def wrapper(self, *a, **kw):
        try:
            return fn(self, *a, **kw)
        except KeyboardInterrupt:
            return None
        except Exception:  # noqa: BLE001
            if not self.context.ok():
                return None  # shutting down: the publishers' context is gone
            FAILED.append((self.get_name(), traceback.format_exc()))
            self.context.try_shutdown()
            return None

    return wrapper


#: composed processes: period [s] -> the watchdog looks of every node, run by one timer
_SHARED_WATCHDOGS: dict[float, list] = {}
#: composed processes: [next report (monotonic s), the node's report], one timer for all
_SHARED_DIAG: list[list] = []
#: composed processes: the reports' slot [s] (the k-th node reports in slot k mod 1/DIAG_SLOT_S)
DIAG_SLOT_S = 0.05


def refuse_unknown_overrides(nodes: list[Node]) -> None:
    """
    Refuse a parameter given to a process that none of its nodes has: a typo (exit 2).

    ``ros2 run ... --ros-args -p wsp.KR:=1.0`` or a params file with a misspelt name would
    otherwise run on the default without a word (``sdbm launch`` checks its files the same way).
    A global ``-p`` reaches every node of a composed process, so a name is a typo only when no
    node of the process declares it.
    """
    known = sorted({name for n in nodes for name in n._parameters})
    for n in nodes:
        # rclpy has no public accessor for the overrides a node was given
        bad = unknown_overrides(getattr(n, '_parameter_overrides', {}), known)
        if bad:
            raise ConfigError(
                f'{n.get_fully_qualified_name()}: no parameter {bad[0]!r}'
                + (f' (and {len(bad) - 1} more unknown)' if len(bad) > 1 else '')
                + (did_you_mean(bad[0], known) or f'; known: {", ".join(known)}')
            )


def floats_from_integers(node, specs) -> None:
    """
    Take an integer override of a float parameter (``-p s_ref:=1``, ``T_max: 9000``) as a float.

    rcl's parser makes ``1`` an integer and rclpy would refuse it for a double parameter, while
    ``sdbm param set`` and the launcher's check take it as 1.0: one rule on every path.  Before
    the parameters are declared (rclpy has no public accessor for the overrides).
    """
    ov = getattr(node, '_parameter_overrides', None)
    if not ov:
        return
    for sp in specs:
        p = ov.get(sp.name)
        if sp.type is float and p is not None and p.type_ == Parameter.Type.INTEGER:
            ov[sp.name] = Parameter(sp.name, Parameter.Type.DOUBLE, float(p.value))


def warm_logging() -> None:
    """
    Pay rclpy's first-log cost now, at start-up, not at a node's first warning.

    rclpy's logger finds its caller's source line with ``inspect.getframeinfo``; the first call
    in a process maps every imported module to its file (a ``realpath`` of each, ``inspect``
    caches them). Measured (2026-12-21): 30 ms idle, 50-130 ms beside a busy loop, paid by the
    brake and the drive at their first "rejected a sample" while junk arrived (issue #21): their
    readers, which keep 10 samples (5 of a valid stream beside a junk sender's), overflowed and
    the brake skipped 10-26 ticks. Later calls cost 0.3 ms; modules imported later are mapped
    one by one.
    """
    import inspect

    inspect.getframeinfo(sys._getframe())


class SdbmNode(Node):
    """Base of the plant, actuator, controller and driver nodes."""

    SPEC_KEY = ''  # key into NODE_PARAMS
    WATCHDOG_PERIOD = 0.025  # s, steady clock: the watchdogs look at the inputs this often
    #: a watchdog look this long after the last one follows a stall of the process [ns]
    STALL_NS = 100_000_000

    def __init__(self, name: str, **kw):
        super().__init__(name, **kw)
        warm_logging()
        self._specs = NODE_PARAMS[self.SPEC_KEY]
        floats_from_integers(self, self._specs)
        for sp in self._specs:
            self.declare_parameter(sp.name, sp.default, descriptor(sp))
        self._vals = {sp.name: self.get_parameter(sp.name).value for sp in self._specs}
        try:
            self.cfg = self.build(self._vals)
        except ConfigError as exc:
            raise ConfigError(f'{self.get_fully_qualified_name()}: {exc}') from None
        self._pending = None
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self.rate_hz = float(self._vals['rate_hz'])
        self.period_ns = int(round(1e9 / self.rate_hz))
        self.dt = self.period_ns / 1e9
        # simulated time: the lockstep (the plant as the clock master publishes the clock and is in
        # it too)
        self.lockstep = bool(self._vals.get('lockstep', self._vals.get('publish_clock', False)))
        # an external /clock (use_sim_time without the lockstep: `ros2 bag play --clock`, a
        # simulator's or a HIL rig's clock): the nodes follow it as any ROS node does.  The plant
        # ticks on it (its timer is on the node's clock), the stamps are on it and the inputs'
        # skew is checked against it; the watchdogs stay on the steady clock (an input silent
        # for its timeout in real time is a fault, whatever the clock says: a paused clock
        # brakes)
        self.external_clock = bool(self.get_parameter('use_sim_time').value) and not self.lockstep
        if self.external_clock:
            self.get_logger().info(
                'use_sim_time without the lockstep: following an external /clock'
            )
        self.skew_ns = int(self._vals.get('max_stamp_skew', 0.5) * 1e9)
        self.stats = TimingStats(self.period_ns)
        self.slots: dict[str, InputSlot] = {}
        self.faults: dict[str, str] = {}  # active fault -> reason (diagnostics, WARN logs)
        self._warned: dict[str, int] = {}
        self._diag = None
        self._final = False  # the report at shutdown says so ('final': 1)
        self.watchdog_stalls = 0  # watchdog looks skipped after a stall of this process
        self._diag_t = time.monotonic_ns()
        self._diag_ticks = 0
        self.k_next = 0  # lockstep: the next tick to compute
        # publisher -> the bytes of its last RESEND_DEPTH samples (the lockstep re-sends them)
        self._last_out: dict = {}
        self._progress_ns = time.monotonic_ns()
        from rcl_interfaces.msg import ParameterEvent

        # the parameters as the node uses them, at start and after every change (interface:
        # <node>/parameters)
        self._pub_params = self.create_publisher(ParameterEvent, f'~/{PARAMETERS}', STATE_QOS)
        self._publish_parameters(first=True)

    def node_time_ns(self) -> int:
        """Return the node's time: the next tick (lockstep), the external clock or the system's."""
        if self.lockstep:
            return self.k_next * self.period_ns
        return self.get_clock().now().nanoseconds if self.external_clock else time.time_ns()

    def _publish_parameters(self, first: bool = False) -> None:
        """
        Publish a full snapshot of the node's parameters.

        Stamped with the time from which they apply.
        """
        from rcl_interfaces.msg import ParameterEvent

        ev = ParameterEvent()
        t = self.node_time_ns()
        ev.stamp.sec, ev.stamp.nanosec = t // 1_000_000_000, t % 1_000_000_000
        ev.node = self.get_fully_qualified_name()
        snap = [self.get_parameter(sp.name).to_parameter_msg() for sp in self._specs]
        if first:
            ev.new_parameters = snap
        else:
            ev.changed_parameters = snap
        self._pub_params.publish(ev)

    def subscribers(self, topic: str) -> int:
        """
        ``count_subscribers``, plus the nodes of this process served in-process (:mod:`.intra`).

        Those have no DDS reader, so no graph query sees them.
        """
        n = self.count_subscribers(topic)
        if BUS.enabled:
            n += BUS.local_subscribers(self.resolve_topic_name(topic))
        return n

    def emit(self, pub, data: bytes) -> None:
        """
        Publish raw CDR; the lockstep keeps the last sample of each publisher to re-send it.

        In a composed process the nodes beside get it from the bus; a topic the process's own
        recorder takes from the bus goes out on DDS only while a DDS reader is matched (looked
        at every ``intra.READERS_CHECK_NS``; a reader that joins late, asking for transient
        local, then gets the samples from the last time one listened, or none).
        """
        if BUS.enabled:
            if BUS.dds_readers(pub):
                pub.publish(data)
            BUS.deliver(pub, data)
        else:
            pub.publish(data)
        if self.lockstep:
            last = self._last_out.get(pub)
            if last is None:
                last = self._last_out[pub] = collections.deque(maxlen=self.RESEND_DEPTH)
            last.append(data)
        self._progress_ns = time.monotonic_ns()

    #: lockstep: with no progress for this long, re-send the last outputs [ns]
    RESEND_NS = 300_000_000
    #: lockstep: how many samples of each output are re-sent: a controller waits for the torques
    #: of t_(k-2) while the actuators have already sent t_(k-1) (a reader that matched between the
    #: two would otherwise wait for ever: seen in CI, a vehicle's second controller at t = 0.01 s)
    RESEND_DEPTH = 4

    def _lockstep_resend(self) -> None:
        """
        Volatile topics lose what was sent before a subscriber matched (start-up).

        In the lockstep a lost sample would stop the clock for good, so a node that has not moved
        for a while re-sends its last samples; receivers take a stamp once (duplicates are
        ignored), so the run stays bit-exact.
        """
        now = time.monotonic_ns()
        if self._last_out and now - self._progress_ns > self.RESEND_NS:
            for pub, last in self._last_out.items():
                for data in last:
                    pub.publish(data)
            self._progress_ns = now

    def start_supervision(self, watchdog: Callable[[], None] | None = None) -> None:
        """
        Diagnostics at 1 Hz and (optionally) a watchdog, both on the steady clock.

        (they run in sim time too).
        """
        from diagnostic_msgs.msg import DiagnosticArray

        self._diag = self.create_publisher(DiagnosticArray, '/diagnostics', DIAG_QOS)
        if BUS.enabled:
            # a composed process: the nodes' reports spread over the second, the k-th node's
            # in the slot k (mod 20) of DIAG_SLOT_S (18 reports at once, each with its graph
            # look, made a tick 3-5 ms late every second: measured on a wall-time vehicle, the
            # late ticks at x.525 s). Every node reports once a second, however many there are
            # (a vehicle of 8 SDBMs has 34 nodes: two in a slot)
            if not _SHARED_DIAG:
                def report_due():
                    now = time.monotonic()
                    for entry in _SHARED_DIAG:
                        if now >= entry[0]:
                            entry[0] += 1.0
                            if entry[0] <= now:  # the process stalled: from now on
                                entry[0] = now + 1.0
                            entry[1]()

                self.create_timer(DIAG_SLOT_S, report_due, clock=STEADY)
            first = time.monotonic() + 1.0 + (len(_SHARED_DIAG) * DIAG_SLOT_S) % 1.0
            _SHARED_DIAG.append([first, self._publish_diagnostics])
        else:
            self.create_timer(1.0, self._publish_diagnostics, clock=STEADY)

        last = {'ns': None, 'skipped': False}

        def supervise(self_):
            if self.lockstep:
                self._lockstep_resend()
            elif watchdog is not None:
                # a look that comes far too late comes after a stall of this process (a busy
                # or stolen CPU): the samples that arrived meanwhile still wait in the readers,
                # so an input looks silent that is not (seen in CI: a 6 ms measurement fault
                # while the plant's samples never paused). That look is skipped, once: the next,
                # a period later, judges after they are taken; a process that is always late
                # still looks every other time
                now = time.monotonic_ns()
                prev, last['ns'] = last['ns'], now
                if prev is not None and now - prev > self.STALL_NS and not last['skipped']:
                    last['skipped'] = True
                    self.watchdog_stalls += 1
                    return
                last['skipped'] = False
                watchdog()

        look = guarded(supervise).__get__(self)
        if BUS.enabled:
            # a composed process: one timer for every node's watchdog (a vehicle has 18 nodes:
            # 18 timers of 25 ms out of phase were 720 wake-ups a second of the one loop)
            shared = _SHARED_WATCHDOGS.get(self.WATCHDOG_PERIOD)
            if shared is None:
                shared = _SHARED_WATCHDOGS[self.WATCHDOG_PERIOD] = []

                def look_all():
                    for fn in shared:
                        fn()

                self.create_timer(self.WATCHDOG_PERIOD, look_all, clock=STEADY)
            shared.append(look)
        else:
            self.create_timer(self.WATCHDOG_PERIOD, look, clock=STEADY)

    # ------------------------------------------------------------ parameters
    def build(self, vals: dict[str, Any]) -> Any:
        """Turn parameter values into the node's immutable config (raise ConfigError)."""
        raise NotImplementedError

    def _on_set(self, params) -> SetParametersResult:
        cand = dict(self._vals)
        for p in params:
            if p.name in cand:
                cand[p.name] = p.value
        try:
            cfg = self.build(cand)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (cand, cfg)
        return SetParametersResult(successful=True)

    def _post_set(self, params) -> None:
        if self._pending is not None:
            self._vals, self.cfg = (
                self._pending
            )  # one assignment: the next cycle sees all or nothing
            self._pending = None
            self.skew_ns = int(self._vals.get('max_stamp_skew', 0.5) * 1e9)
            for slot in self.slots.values():
                slot.max_skew_ns = self.skew_ns
            self.get_logger().info(
                'parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in params)
            )
            self._publish_parameters()

    # ---------------------------------------------------------------- inputs
    def add_input(
        self,
        name: str,
        msgtype,
        topic: str,
        fields: tuple[str, ...],
        bounds,
        on_sample: Callable[[int], None] | None = None,
    ) -> InputSlot:
        """
        Add a raw subscription whose samples (``fields`` of the message) go through an InputSlot.

        ``on_sample(stamp_ns)`` runs after an accepted sample (the event-driven trigger).
        """
        slot = InputSlot(name, tuple(bounds), max_skew_ns=self.skew_ns)
        self.slots[name] = slot
        codec = StampedCodec(f'{msgtype.__module__.split(".")[0]}/msg/{msgtype.__name__}')
        idx = tuple(codec.index(f) for f in fields)
        unpack = codec.unpack
        mono = time.monotonic_ns
        wall = self.lockstep is False
        # the node's clock in wall time is the system clock (ROS time without use_sim_time):
        # time.time_ns
        # is the same reading without rclpy's Time object (a tenth of this callback's cost)
        clock = self.get_clock()
        # the node's clock follows /clock: read it
        now_ns = (lambda: clock.now().nanoseconds) if self.external_clock else time.time_ns

        def cb(data, self=self):
            try:
                stamp, dbl = unpack(data)
            except ValueError:
                slot.reject('malformed')
                self._note_reject(slot)
                return
            now = now_ns() if wall else None
            why = slot.offer(stamp, tuple(dbl[i] for i in idx), mono(), now)
            if why == 'duplicate':  # a repeat of a stamp already taken: counted, nothing else
                return
            if why is not None:
                self._note_reject(slot)
                return
            if on_sample is not None:
                on_sample(stamp)

        handler = guarded(lambda self_, d: cb(d)).__get__(self)

        def dds(callback=handler):
            return self.create_subscription(msgtype, topic, callback, PERIODIC_SUB_QOS, raw=True)

        if BUS.enabled:  # a composed process: from the nodes beside it without DDS (intra.py)
            BUS.subscribe(self, self.resolve_topic_name(topic), handler, dds)
        else:
            dds()
        return slot

    def in_order(self, slot: InputSlot, fn: Callable[[int, tuple | None], None]) -> None:
        """
        Lockstep: ``fn(t_k, sample or None)`` for every next tick k that the slot has.

        In order.
        """
        while slot.has(self.k_next * self.period_ns):
            t = self.k_next * self.period_ns
            fn(t, slot.at(t))
            self.k_next += 1

    def _note_reject(self, slot: InputSlot) -> None:
        self.warn_limited(
            f'reject:{slot.name}',
            f'{slot.name}: rejected a sample ({slot.last_reject}); {slot.n_rejected} so far',
        )

    # ---------------------------------------------------------------- health
    def warn_limited(self, key: str, text: str, every_s: float = 5.0) -> None:
        """Log a WARN at most every ``every_s`` per key (faults can repeat at the full rate)."""
        now = time.monotonic_ns()
        if now - self._warned.get(key, -(10**18)) >= every_s * 1e9:
            self._warned[key] = now
            self.get_logger().warning(text)

    def set_fault(self, key: str, reason: str | None) -> None:
        """Raise (reason) or clear (None) a named fault; changes are logged."""
        if reason is None:
            if self.faults.pop(key, None) is not None:
                self.get_logger().info(f'fault cleared: {key}')
        elif key not in self.faults:
            self.faults[key] = reason
            self.get_logger().warning(f'fault: {key}: {reason}')

    def diagnostic_values(self) -> dict[str, Any]:
        """Node-specific figures for /diagnostics (override)."""
        return {}

    def final_report(self) -> None:
        """
        Publish the last /diagnostics, at shutdown (``final``: 1).

        The launcher's summary and the bag then hold the node's final counts, not those of the
        last periodic report, up to a second old.
        """
        if self._diag is not None:
            self._final = True
            self._publish_diagnostics()

    def final_acked(self, timeout: float) -> bool:
        """
        Wait up to ``timeout`` [s] until the final report is acknowledged (best effort).

        Return False if a reliable reader had not acknowledged it by then.
        """
        if self._diag is None:
            return True
        from rclpy.duration import Duration

        try:
            # delivered before the node goes (a writer deleted at once can drop what it sent)
            return bool(self._diag.wait_for_all_acked(Duration(seconds=max(timeout, 0.0))))
        except Exception:  # noqa: BLE001 - the context is going: the report is best effort
            return True

    def create_publisher(self, *args, **kwargs):
        """Create a publisher (registered for in-process delivery in a composed process)."""
        pub = super().create_publisher(*args, **kwargs)
        if BUS.enabled:
            # the periodic topics go out through emit as CDR: an in-process recorder can take
            # them from the bus (intra.IntraBus.tap)
            qos = kwargs.get('qos_profile', args[2] if len(args) > 2 else None)
            BUS.add_publisher(pub, emitted=qos is PERIODIC_PUB_QOS)
        return pub

    @guarded
    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        if BUS.enabled:
            BUS.connect(self)  # a publisher elsewhere appeared: take that input from DDS

        now = time.monotonic_ns()
        w = self.stats.window()
        rate = (w['ticks'] - self._diag_ticks) / max(1e-9, (now - self._diag_t) * 1e-9)
        self._diag_t, self._diag_ticks = now, w['ticks']
        vals = {'rate_hz': rate, **w}
        for name, slot in self.slots.items():
            age = slot.age_ns(now)
            vals[f'{name}.age_ms'] = float('nan') if age is None else age / 1e6
            vals[f'{name}.rejected'] = slot.n_rejected
        vals.update(self.diagnostic_values())
        vals['scheduling'] = realtime.STATE
        if self.watchdog_stalls:
            vals['watchdog_stalls'] = self.watchdog_stalls
        if self._final:
            vals['final'] = 1
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus()
        st.name = f'{self.get_fully_qualified_name()}: health'
        st.hardware_id = self.get_namespace().strip('/') or 'sdbm'
        if self.faults:
            st.level = DiagnosticStatus.WARN
            st.message = '; '.join(f'{k}: {v}' for k, v in self.faults.items())
        else:
            st.level = DiagnosticStatus.OK
            st.message = 'ok'
        st.values = [KeyValue(key=k, value=diag_value(v)) for k, v in vals.items()]
        msg.status = [st]
        self._diag.publish(msg)


def node_help(prog: str) -> str:
    """Usage of a node executable and its parameters (from the one parameter table)."""
    import os

    name = os.path.basename(prog)
    keys = {
        'sdbm_graph': ('plant', 'brake', 'drive', 'controller', 'driver'),
        'vehicle_graph': ('vehicle', 'estimator', 'brake', 'drive', 'controller', 'driver'),
    }.get(name, (name,))
    opts = {
        'sdbm_graph': '[--no-intra-process] ',
        'vehicle_graph': '[--sdbms N] [--estimator] [--record DIR [--log-time receive|stamp]] '
        '[--no-intra-process] ',
    }.get(name, '')
    lines = [
        f'usage: {name} {opts}[--ros-args -r __ns:=/sdbm1 --params-file FILE -p NAME:=VALUE ...]',
        '',
        'An sdbm_ros node (docs/interface.md: topics, QoS, timing, watchdogs).',
    ]
    if opts:
        lines += [
            'The nodes of this process also hand their samples to each other in-process '
            '(docs/interface.md#qos);',
            '--no-intra-process sends them through DDS only, as between processes.',
        ]
    lines.append(
        f'Environment: {realtime.ENV}=N (1-99) puts the process on SCHED_FIFO at priority N, '
        'for wall time (docs/interface.md#timing).'
    )
    lines.append('Parameters (docs/parameters.md; `sdbm param describe` on a running node):')
    for key in keys:
        for sp in NODE_PARAMS.get(key, []):
            lines.append(
                f'  {key + "." if len(keys) > 1 else ""}{sp.name} = {sp.default!r}: {sp.doc()}'
                + (' (read-only)' if sp.read_only else '')
            )
    return '\n'.join(lines)


def diag_value(v) -> str:
    """
    Format a diagnostics value: six significant digits, a clock reading to the microsecond.

    In wall time ``t`` is seconds since the epoch (1.8e9): six digits would be 10^4 s.
    """
    if isinstance(v, float):
        return f'{v:.6g}' if abs(v) < 1e5 else f'{v:.6f}'
    return str(v)


def arm_shutdown_watchdog() -> None:
    """
    End the process with SIGALRM in ``SHUTDOWN_GRACE_S`` unless the shutdown is over by then.

    The alarm is the kernel's, with the default action: it needs neither the GIL nor the main
    thread, which a middleware call that does not return may hold (never a leftover process).
    """
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(SHUTDOWN_GRACE_S)


def run(
    node_factory: Callable[[], Node | list[Node]], args=None, *, intra_process: bool = False
) -> int:
    """
    Start rclpy, spin the node(s) with the :class:`~.executor.LeanExecutor`, shut down cleanly.

    ``intra_process`` (composed processes): the nodes' periodic inputs come from the nodes
    beside them without DDS (:mod:`.intra`; ``--no-intra-process`` turns it off).

    SIGINT, SIGTERM and SIGHUP end the spin (exit code 0); a ConfigError at start-up is
    printed as one line naming the parameter (exit code 2); a callback that
    raised stops the process with exit code 1.
    """
    from rclpy.signals import SignalHandlerOptions

    argv = list(args if args is not None else sys.argv)
    ours = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if (
        '-h' in ours or '--help' in ours
    ):  # before rclpy: a node executable answers --help without starting
        print(node_help(argv[0]))
        return 0
    try:
        rt_priority = realtime.requested()  # wall time's real-time priority (nodes/realtime.py)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    use_package_dds_profile()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stopping = []

    def on_signal(signum, _frame):
        # only a flag: rclpy calls here could re-enter rclpy's own shutdown (a second signal during
        # the first one's clean-up deadlocked on its lock); the loop wakes at least every 50 ms
        # and sees it
        if not stopping:
            arm_shutdown_watchdog()
        stopping.append(signum)

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    from .executor import LeanExecutor

    BUS.enabled = intra_process and '--no-intra-process' not in ours
    try:
        nodes = node_factory()
    except SdbmError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except (
        rclpy.exceptions.ParameterException,
        rclpy.exceptions.InvalidParameterTypeException,
        rclpy.exceptions.InvalidParameterValueException,
        TypeError,
        ValueError,
    ) as exc:
        # e.g. an integer in a params file where a float goes: rclpy refuses it at declaration
        print(f'error: {" ".join(str(exc).split())}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    nodes = nodes if isinstance(nodes, list) else [nodes]
    try:
        refuse_unknown_overrides(nodes)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return 2
    if BUS.enabled:
        BUS.connect()  # inputs no node of this process publishes come from DDS
    # a node that needs no low latency (the recorder) lets the executor batch its takes
    batch = min(getattr(n, 'BATCH_PERIOD', 0.0) for n in nodes)
    ex = LeanExecutor(nodes, batch_period=batch)
    rc = 0
    # every thread of the process, the middleware's too, once they all exist; a process whose
    # nodes need no low latency (the recorder) one priority below, so a plant's tick preempts it
    realtime.enter(max(1, rt_priority - 1) if batch and rt_priority else rt_priority)
    try:
        ex.spin_until(lambda: bool(stopping))
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if not stopping and rclpy.ok():
            import traceback

            traceback.print_exc()
            rc = 1
    finally:
        realtime.leave()  # the shutdown (a bag to close) runs on the default scheduler
        if stopping:
            # the final counts, while the context is up (a signal only set a flag): every
            # node's report first, then one wait for their delivery, FINAL_ACK_S in all (a
            # vehicle's process has 22 nodes, and its shutdown watchdog allows 3 s)
            finals = [n for n in nodes if hasattr(n, 'final_report')]
            for n in finals:
                n.final_report()
            deadline = time.monotonic() + FINAL_ACK_S
            late = [n for n in finals if not n.final_acked(deadline - time.monotonic())]
            if late:
                # said, so a bag without the final counts can be told from one that lost them
                print(
                    f'warning: {", ".join(n.get_fully_qualified_name() for n in late)}: the final '
                    f'report was not acknowledged by every reader within {FINAL_ACK_S} s',
                    file=sys.stderr, flush=True,
                )
            # what arrived and was not taken yet (the signal ended the loop between two takes):
            # a node that keeps everything (the recorder) takes it now
            keep = [n for n in nodes if getattr(n, 'DRAIN_AT_SHUTDOWN', False)]
            if keep:
                try:
                    ex.drain(keep)
                except Exception:  # noqa: BLE001 - the context may be going: the bag closes
                    pass
        for n in nodes:
            try:
                # the recorder closes its bag here: nothing below may cut that short
                n.on_shutdown()
            except AttributeError:
                pass
        # Fast DDS can block for good in a DataWriter's deletion or a publish when its peers stop
        # at the same moment (seen when every node gets the signal at once), and rclpy holds the
        # GIL there, so no Python timer can end it: the kernel's alarm does (arm_shutdown_watchdog)
        if not stopping:
            arm_shutdown_watchdog()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        signal.alarm(0)
    for name, tb in FAILED:
        print(f'error: node {name} stopped: a callback raised\n{tb}', file=sys.stderr)
        rc = 1
    return rc
