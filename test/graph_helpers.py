"""
Test helpers for tier (c).

Run the real graph as a user does and watch it from outside over DDS.
"""

from __future__ import annotations

from collections import defaultdict
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np

BIN = Path(sys.executable).parent

TOPICS = {  # relative name -> (type, fields to keep)
    'vehicle/velocity': ('geometry_msgs/msg/TwistStamped', lambda m: (m.twist.linear.x,)),
    'wheel/velocity': (
        'geometry_msgs/msg/TwistStamped',
        lambda m: (m.twist.angular.y, m.twist.linear.x),
    ),
    'wheel/creep': (
        'geometry_msgs/msg/Vector3Stamped',
        lambda m: (m.vector.x, m.vector.y, m.vector.z),
    ),
    'driver/torque_demand': ('geometry_msgs/msg/WrenchStamped', lambda m: (m.wrench.torque.y,)),
    'drive/torque_ref': ('geometry_msgs/msg/WrenchStamped', lambda m: (m.wrench.torque.y,)),
    'brake/torque_ref': ('geometry_msgs/msg/WrenchStamped', lambda m: (m.wrench.torque.y,)),
    'drive/torque': ('geometry_msgs/msg/WrenchStamped', lambda m: (m.wrench.torque.y,)),
    'brake/torque': ('geometry_msgs/msg/WrenchStamped', lambda m: (m.wrench.torque.y,)),
    'controller/reference': (  # s_R, v_s,R and the mode's number (docs/interface.md)
        'geometry_msgs/msg/Vector3Stamped',
        lambda m: (m.vector.x, m.vector.y, m.vector.z),
    ),
}


class Observer:
    """
    An rclpy node in the test process that records the graph's topics.

    (stamp, values) and modes.
    """

    def __init__(self, namespaces, domain_id: int, topics=None):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
        import rclpy
        from rclpy.node import Node
        from sdbm_ros.nodes.base import DIAG_QOS, GRAPH_QOS, STATE_QOS
        from std_msgs.msg import String

        types = {
            'geometry_msgs/msg/TwistStamped': TwistStamped,
            'geometry_msgs/msg/Vector3Stamped': Vector3Stamped,
            'geometry_msgs/msg/WrenchStamped': WrenchStamped,
        }
        from rclpy.qos import QoSProfile

        # every mode change, not only the latest: the publisher's latched depth-1 state, read
        # with a deeper history so a burst of changes is not overwritten before the callback
        mode_qos = QoSProfile(
            history=STATE_QOS.history, depth=100, reliability=STATE_QOS.reliability,
            durability=STATE_QOS.durability,
        )
        self.ctx = rclpy.Context()
        # no rosout and no parameter services: the recorder under test records /rosout, and
        # Fast DDS can block for good deleting a writer whose matched reader was SIGKILLed (seen
        # once, in rcl_logging_rosout_fini, when a test killed the recorder)
        rclpy.init(
            context=self.ctx, domain_id=domain_id, args=['--ros-args', '--disable-rosout-logs']
        )
        self.node = Node(
            'test_observer', context=self.ctx, enable_rosout=False, start_parameter_services=False
        )
        self.data = defaultdict(list)  # (ns, topic) -> [(stamp_s, *values)]
        self.modes = defaultdict(list)  # ns -> [(rx wall time, mode)]
        self.status = {}
        self.lock = threading.Lock()
        for ns in namespaces:
            for topic, (tname, conv) in TOPICS.items():
                if topics is not None and topic not in topics:
                    continue  # not asked for (a test that floods an input keeps off it)

                def cb(m, key=(ns, topic), conv=conv):
                    st = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                    with self.lock:
                        self.data[key].append((st, *conv(m)))

                self.node.create_subscription(types[tname], f'{ns}/{topic}', cb, GRAPH_QOS)
            self.node.create_subscription(
                String,
                f'{ns}/controller/mode',
                lambda m, ns=ns: self.modes[ns].append((time.time(), m.data)),
                mode_qos,
            )
            self.node.create_subscription(
                String,
                f'{ns}/driver/status',
                lambda m, ns=ns: self.status.__setitem__(ns, m.data),
                STATE_QOS,
            )
        self.diag = defaultdict(list)  # node -> [(rx time, level, message, {key: value})]

        def on_diag(msg):
            for st in msg.status:
                with self.lock:
                    self.diag[st.name.split(':')[0]].append(
                        (
                            time.monotonic(),
                            int.from_bytes(st.level, 'little')
                            if isinstance(st.level, bytes)
                            else int(st.level),
                            st.message,
                            {kv.key: kv.value for kv in st.values},
                        )
                    )

        self.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, DIAG_QOS)
        from rclpy.experimental import EventsExecutor

        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._run = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self._run and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def wait_for(self, cond, timeout: float, what: str):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if cond():
                return
            time.sleep(0.05)
        raise AssertionError(f'timed out after {timeout} s waiting for {what}')

    def sync(self, ns: str, topic: str = 'vehicle/velocity', timeout: float = 20.0) -> None:
        """
        Wait until this observer holds ``topic``'s samples up to now (stamped now or later).

        The observer is one Python thread taking every topic of the SDBM at 200 Hz; on a loaded
        host it can fall behind the graph, so a test that slept and then reads what it holds
        first syncs.  The topic's stamps must be the wall clock (a wall-time graph's plant).
        """
        t = time.time() - 0.01  # the plant's newest tick is at most a period old

        def seen():
            with self.lock:
                rows = self.data[(ns, topic)][-50:]
            return any(r[0] >= t for r in rows)

        self.wait_for(seen, timeout, f'the observer to hold {ns}/{topic} up to now')

    def array(self, ns, topic) -> np.ndarray:
        with self.lock:
            rows = sorted(
                set(self.data[(ns, topic)])
            )  # transient-local history can repeat samples
        return np.array(rows) if rows else np.zeros((0, 2))

    def close(self):
        self._run = False
        self.thread.join(timeout=2)
        self.node.destroy_node()
        self.ctx.try_shutdown()


def env_for(domain_id: int, tmp: Path) -> dict:
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_LOG_DIR=str(tmp / 'ros_log'),
        PYTHONUNBUFFERED='1',
    )
    return env


def launch(args, domain_id: int, tmp: Path, *, start_delay: float = 2.0, **kw) -> subprocess.Popen:
    """
    `sdbm launch` as a user runs it.

    The driver waits ``start_delay`` s after the graph is connected, so that the test's observer
    (discovered a little later than the nodes) sees the scenario from t = 0.
    """
    extra = []
    tmp.mkdir(parents=True, exist_ok=True)
    if start_delay and '--params' not in args:
        pf = tmp / 'test_params.yaml'
        pf.write_text(f'/**/driver:\n  ros__parameters:\n    start_delay: {float(start_delay)}\n')
        extra = ['--params', str(pf)]
    return subprocess.Popen(
        [str(BIN / 'sdbm'), 'launch', '--log-dir', str(tmp / 'launch'), *extra, *args],
        env=env_for(domain_id, tmp),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        **kw,
    )


class LaunchOutput:
    """
    The lines an ``sdbm launch`` prints, read as they come (a thread), and when it said running.

    ``running`` is set once the launcher itself says ``/sdbm1 connected, scenario running`` (or
    its output ends): what a user waits for before looking at the graph or pressing Ctrl-C.
    """

    def __init__(self, p: subprocess.Popen):
        self.lines: list[str] = []
        self.running = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(p,), daemon=True)
        self._thread.start()

    def _read(self, p):
        for line in p.stdout:
            self.lines.append(line)
            if '/sdbm1 connected, scenario running' in line:
                self.running.set()
        self.running.set()

    def said_running(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s]; True if the launcher said the scenario runs."""
        self.running.wait(timeout)
        return any('/sdbm1 connected, scenario running' in x for x in self.lines)

    def text(self, timeout: float = 10.0) -> str:
        """Everything it printed (after its end: waits up to ``timeout`` [s] for the rest)."""
        self._thread.join(timeout)
        return ''.join(self.lines)


def aligned(obs: Observer, ns: str, topics: list[str]) -> dict[str, np.ndarray]:
    """Join topics on their stamps (the samples of one tick carry one stamp per node)."""
    arrs = {t: obs.array(ns, t) for t in topics}
    out = {}
    base = arrs[topics[0]]
    for t, a in arrs.items():
        if a.shape[0] == 0:
            out[t] = np.full((base.shape[0], 2), np.nan)
            continue
        # nearest earlier sample of each topic (zero-order hold) at the base topic's stamps
        idx = np.clip(np.searchsorted(a[:, 0], base[:, 0], side='right') - 1, 0, a.shape[0] - 1)
        out[t] = a[idx]
    return out


def start_nodes(
    tmp: Path,
    domain_id: int,
    scenario: str,
    *,
    nodes=('plant', 'brake', 'drive', 'controller', 'driver'),
    params: str | None = None,
    sim_time: bool = False,
) -> dict[str, subprocess.Popen]:
    """
    Start the nodes of /sdbm1 as separate processes, started as `sdbm launch` would.

    (its own command lines), but without the launcher, so a test can kill one node or be the driver
    itself.
    """
    import argparse

    from sdbm_ros.tools.launch import build_commands

    args = argparse.Namespace(
        sdbms=1,
        scenario=scenario,
        params=params,
        sim_time=sim_time,
        real_time_factor=1.0,
        record=None,
        composed=False,
    )
    run_dir = tmp / 'nodes'
    run_dir.mkdir(exist_ok=True)
    procs = {}
    for label, argv in build_commands(args, run_dir):
        name = label.rsplit('/', 1)[-1]
        if name in nodes:
            log = open(run_dir / f'{name}.log', 'w')
            procs[name] = subprocess.Popen(
                argv, env=env_for(domain_id, tmp), stdout=log, stderr=subprocess.STDOUT
            )
    return procs


def stop_nodes(procs: dict) -> None:
    import signal as _signal

    for p in procs.values():
        if p.poll() is None:
            p.send_signal(_signal.SIGINT)
    for p in procs.values():
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


class Injector:
    """
    Raw publishers of the interface types in the test process.

    Plays a driver or a hostile sender.
    """

    def __init__(self, obs: Observer):
        from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
        from sdbm_ros.core.interface import StampedCodec
        from sdbm_ros.nodes.base import PERIODIC_PUB_QOS

        self.obs = obs
        self.types = {
            'geometry_msgs/msg/TwistStamped': TwistStamped,
            'geometry_msgs/msg/Vector3Stamped': Vector3Stamped,
            'geometry_msgs/msg/WrenchStamped': WrenchStamped,
        }
        self.codecs = {k: StampedCodec(k) for k in self.types}
        self.pubs = {}
        self.qos = PERIODIC_PUB_QOS
        self.lock = threading.Lock()

    def now_ns(self) -> int:
        return self.obs.node.get_clock().now().nanoseconds

    def publish(self, topic: str, typ: str, values, stamp_ns: int | None = None) -> None:
        with self.lock:
            if topic not in self.pubs:
                self.pubs[topic] = self.obs.node.create_publisher(self.types[typ], topic, self.qos)
            pub = self.pubs[topic]
        pub.publish(self.codecs[typ].pack(self.now_ns() if stamp_ns is None else stamp_ns, values))

    def torque(self, topic: str, value: float, stamp_ns: int | None = None) -> None:
        self.publish(
            topic, 'geometry_msgs/msg/WrenchStamped', (0.0, 0.0, 0.0, 0.0, value, 0.0), stamp_ns
        )

    def wait_matched(self, topic: str, timeout: float = 20.0) -> None:
        self.obs.wait_for(
            lambda: topic in self.pubs and self.pubs[topic].get_subscription_count() > 0,
            timeout,
            f'a subscriber of {topic}',
        )


class DemandLoop:
    """
    The test as the driver.

    A demand at 200 Hz (wall-clock stamps) that the test can change at any time.
    """

    def __init__(
        self, inj: Injector, topic: str = '/sdbm1/driver/torque_demand', rate: float = 200.0
    ):
        self.inj, self.topic, self.period = inj, topic, 1.0 / rate
        self.value = 0.0
        self.stamp_offset_ns = 0
        self.sent: list[float] = []  # when each demand went out (monotonic s): the test's pauses
        self._run = True
        inj.torque(topic, 0.0)
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self):
        nxt = time.monotonic()
        while self._run and self.inj.obs.ctx.ok():
            try:
                self.inj.torque(self.topic, self.value, self.inj.now_ns() + self.stamp_offset_ns)
                self.sent.append(time.monotonic())
            except Exception:  # noqa: BLE001 - the observer is closing
                return
            nxt += self.period
            time.sleep(max(0.0, nxt - time.monotonic()))

    def longest_pause(self, t0: float, t1: float) -> float:
        """Return the longest time [s] between two demands sent within [t0, t1] (monotonic)."""
        t = np.asarray([x for x in self.sent if t0 <= x <= t1])
        return float(np.diff(t).max()) if t.size > 1 else t1 - t0

    def stop(self):
        self._run = False
        self.thread.join(timeout=2)


#: watchdogs of 0.5 s for the wall-time tests that are not about the watchdogs: seen in CI, a
#: stall of the whole composed process on the 2-core machine (every node's 50 ms watchdog
#: tripped in the same millisecond, 8 ms of mode fault) under a loaded suite; and a
#: test that is the driver itself can pause its 200 Hz thread past a 50 ms demand watchdog (the
#: controller then brakes with failsafe_brake, 4000 N m: seen in CI on the future-stamps test)
RELAXED_WATCHDOGS = (
    '/**/driver:\n  ros__parameters:\n    start_delay: 2.0\n'
    '/**/controller:\n  ros__parameters:\n    stale_timeout: 0.5\n    demand_timeout: 0.5\n'
    '/**/brake:\n  ros__parameters:\n    ref_timeout: 0.5\n'
    '/**/drive:\n  ros__parameters:\n    ref_timeout: 0.5\n'
    '/**/plant:\n  ros__parameters:\n    torque_timeout: 0.5\n'
)


def cpu_ticks() -> tuple[int, int] | None:
    """Return (stolen, all) CPU ticks since boot from /proc/stat (None where there is none)."""
    try:
        with open('/proc/stat') as fh:
            vals = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (vals[7] if len(vals) > 7 else 0), sum(vals)


def steal_share(before, after) -> float | None:
    """Return the share of the CPU time the host stole between two :func:`cpu_ticks`."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1])
