"""What every sdbm_ros node shares: parameters from the spec table, QoS, timing.

Parameters
----------
Declared once from :data:`sdbm_ros.core.param_specs.NODE_PARAMS` with a
description, unit and a real FloatingPointRange/IntegerRange, so rclpy itself
refuses out-of-range values.  Cross-parameter rules are checked in the on-set
callback by the same core builder the node uses (``build``), which names the
reason; an accepted change is committed in the post-set callback as a new
immutable snapshot ``self.cfg`` that the next cycle reads (atomic).

Timing
------
Every node runs on a timer at ``rate_hz``.

* Wall time: each tick uses the freshest input and stamps its outputs with
  the node's clock.
* Sim time (``use_sim_time``; the plant owns ``/clock``): a lockstep that
  makes runs reproducible.  Tick k has the time t_k = k / rate_hz; a node
  computes tick k once the clock has reached t_k *and* its inputs stamped
  t_(k-1) have arrived (one sample per hop, as in the design's loop delay),
  and stamps its outputs t_k.  The plant publishes t_k only after it has the
  actuator torques of t_(k-1), so every output is a fixed function of
  stamped inputs, whatever the scheduling.
"""
from __future__ import annotations

import functools
import inspect
import signal
import sys
import time
import types
from collections import OrderedDict
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..core.errors import ConfigError, SdbmError
from ..core.param_specs import NODE_PARAMS, ParamSpec

#: QoS of every graph topic: reliable, and transient-local so that a late
#: subscriber (a recorder, a node restarting) gets the last samples; 100
#: samples (0.5 s at 200 Hz) of history let a busy recorder catch up.
GRAPH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _cache_timer_signatures() -> None:
    """rclpy's executor inspects a timer callback's signature at every tick (~50 us here).

    The nodes never change their callbacks, so the executor module gets an
    ``inspect`` whose ``signature`` is cached; everything else is the real module.
    """
    import rclpy.executors as ex

    if getattr(ex.inspect, "_sdbm_cached", False):
        return
    shim = types.ModuleType("inspect")
    shim.__dict__.update(inspect.__dict__)
    shim.signature = functools.lru_cache(maxsize=1024)(inspect.signature)
    shim._sdbm_cached = True
    ex.inspect = shim


_cache_timer_signatures()


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, description=spec.doc(), read_only=spec.read_only)
    if spec.type is float and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif spec.type is int and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(map(str, spec.choices))
    return d


def stamp_ns(msg) -> int:
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


def set_stamp(msg, ns: int) -> None:
    msg.header.stamp.sec = ns // 1_000_000_000
    msg.header.stamp.nanosec = ns % 1_000_000_000


class Input:
    """Latest values of one input topic, kept by stamp for the sim-time lockstep."""

    def __init__(self, keep: int = 64):
        self._by_stamp: OrderedDict[int, Any] = OrderedDict()
        self._keep = keep
        self.latest: Any = None
        self.latest_stamp: int | None = None
        self.latest_rx_ns: int | None = None  # receive time (monotonic clock) of the latest

    def put(self, stamp: int, value: Any, rx_ns: int) -> None:
        self._by_stamp[stamp] = value
        while len(self._by_stamp) > self._keep:
            self._by_stamp.popitem(last=False)
        if self.latest_stamp is None or stamp >= self.latest_stamp:
            self.latest, self.latest_stamp, self.latest_rx_ns = value, stamp, rx_ns

    def at(self, stamp: int) -> Any:
        return self._by_stamp.get(stamp)

    def has(self, stamp: int) -> bool:
        return stamp in self._by_stamp


FAILED = []  # (node name, traceback) of callbacks that raised; run() exits 1 then


def guarded(fn):
    """Wrap a callback: quiet when the context is already shut down, fatal otherwise.

    The EventsExecutor only logs what a callback raises and carries on; a node
    whose loop raised must instead stop, so its launcher sees it die.
    """
    import traceback

    @functools.wraps(fn)
    def wrapper(self, *a, **kw):
        try:
            return fn(self, *a, **kw)
        except KeyboardInterrupt:
            return None  # SIGINT: rclpy's handler shuts the context down; run() returns
        except Exception:  # noqa: BLE001
            if not self.context.ok():
                return None  # shutting down: the publishers' context is gone
            FAILED.append((self.get_name(), traceback.format_exc()))
            self.context.try_shutdown()
            return None

    return wrapper


class SdbmNode(Node):
    """Base of the plant, actuator, controller and driver nodes."""

    SPEC_KEY = ""  # key into NODE_PARAMS

    def __init__(self, name: str, **kw):
        super().__init__(name, **kw)
        self._specs = NODE_PARAMS[self.SPEC_KEY]
        for sp in self._specs:
            self.declare_parameter(sp.name, sp.default, descriptor(sp))
        self._vals = {sp.name: self.get_parameter(sp.name).value for sp in self._specs}
        try:
            self.cfg = self.build(self._vals)
        except ConfigError as exc:
            raise ConfigError(f"{self.get_fully_qualified_name()}: {exc}") from None
        self._pending = None
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self.rate_hz = float(self._vals["rate_hz"])
        self.period_ns = int(round(1e9 / self.rate_hz))
        self.dt = self.period_ns / 1e9
        self.sim = bool(self.get_parameter("use_sim_time").value)
        self.k_next = 0
        self.clock_ns = -1
        self.inputs: dict[str, Input] = {}
        if self.sim:
            self.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)
        self.timer = self.create_timer(self.dt, self._on_timer)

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
            self._vals, self.cfg = self._pending  # one assignment: the next cycle sees all or nothing
            self._pending = None
            self.get_logger().info("parameters changed: " + ", ".join(f"{p.name}={p.value}" for p in params))

    # ---------------------------------------------------------------- inputs
    def add_input(self, name: str, msg_type, topic: str, convert: Callable[[Any], Any]) -> Input:
        inp = Input()
        self.inputs[name] = inp

        @guarded
        def cb(self, msg, inp=inp):
            inp.put(stamp_ns(msg), convert(msg), time.monotonic_ns())
            if self.sim:
                self._advance()

        self.create_subscription(msg_type, topic, lambda m: cb(self, m), GRAPH_QOS)
        return inp

    # ---------------------------------------------------------------- timing
    @guarded
    def _on_clock(self, msg: Clock) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if ns > self.clock_ns:
            self.clock_ns = ns
            self._advance()

    @guarded
    def _on_timer(self) -> None:
        if self.sim:
            self._advance()
        else:
            self.tick(None, self.get_clock().now().nanoseconds)

    def _advance(self) -> None:
        while self.k_next * self.period_ns <= self.clock_ns and self.ready(self.k_next):
            k = self.k_next
            self.tick(k, k * self.period_ns)
            self.k_next = k + 1

    def prev_stamp(self, k: int) -> int:
        return (k - 1) * self.period_ns

    def ready(self, k: int) -> bool:
        """Sim time: are the inputs of tick k (stamped t_(k-1)) here?"""
        return k == 0 or all(inp.has(self.prev_stamp(k)) for inp in self.inputs.values())

    def value(self, name: str, k: int | None):
        """The input for tick k (sim time) or the freshest one (wall time, k=None)."""
        inp = self.inputs[name]
        if k is None:
            return inp.latest
        return inp.at(self.prev_stamp(k)) if k > 0 else None

    def tick(self, k: int | None, now_ns: int) -> None:
        raise NotImplementedError


def run(node_factory: Callable[[], Node | list[Node]], args=None) -> int:
    """Start rclpy, spin the node(s) with the EventsExecutor, shut down cleanly.

    SIGINT and SIGTERM end the spin (exit code 0); a ConfigError at start-up is
    printed as one line naming the parameter (exit code 2); a callback that
    raised stops the process with exit code 1.
    """
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stopping = []

    def on_signal(signum, _frame):
        stopping.append(signum)
        rclpy.try_shutdown()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    from rclpy.experimental import EventsExecutor

    try:
        nodes = node_factory()
    except SdbmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    nodes = nodes if isinstance(nodes, list) else [nodes]
    ex = EventsExecutor()
    for n in nodes:
        ex.add_node(n)
    rc = 0
    try:
        # EventsExecutor.spin() of rclpy 9.1.2 (the PyPI wheels) never runs a timer and
        # never returns here; a spin_once loop runs every callback and sees shutdown.
        while rclpy.ok() and not stopping:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if not stopping and rclpy.ok():
            import traceback

            traceback.print_exc()
            rc = 1
    finally:
        for n in nodes:
            try:
                n.on_shutdown()
            except AttributeError:
                pass
            n.destroy_node()
        rclpy.try_shutdown()
    for name, tb in FAILED:
        print(f"error: node {name} stopped: a callback raised\n{tb}", file=sys.stderr)
        rc = 1
    return rc

