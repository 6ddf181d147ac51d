"""
What one message hop costs in rclpy here, by executor and message path; printed, never asserted.

    python bench/executors.py

A source process publishes a WrenchStamped at 200 Hz; an echo process
answers each with one publish.  The echo's CPU (user + system, all threads,
over 10 s) is measured for: rclpy's EventsExecutor (``spin_once`` loop) and
the package's LeanExecutor, each with Python message objects and with raw
CDR (the path the nodes use).  Then, inside one echo with raw CDR, the CPU
time of the main thread per message split into wait, take and publish
(``time.thread_time_ns``): where a node's time goes.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

ECHO = r"""
import sys, time, rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
from geometry_msgs.msg import WrenchStamped
mode = sys.argv[1]
rclpy.init()
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
n = Node("echo")
pub = n.create_publisher(WrenchStamped, "pong", qos)
if mode.startswith("raw"):
    n.create_subscription(WrenchStamped, "ping", lambda b: pub.publish(b), qos, raw=True)
else:
    out = WrenchStamped()
    def cb(m):
        out.header.stamp = m.header.stamp
        out.wrench.torque.y = m.wrench.torque.y
        pub.publish(out)
    n.create_subscription(WrenchStamped, "ping", cb, qos)
if mode == "split":
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    sub = n.create_subscription(WrenchStamped, "ping2", lambda b: None, qos, raw=True)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, n.context.handle)
    T = {"wait": 0, "take": 0, "publish": 0}
    k = 0
    end = time.monotonic() + 10
    tt = time.thread_time_ns
    while time.monotonic() < end:
        a = tt(); ws.clear_entities(); ws.add_subscription(sub.handle); ws.wait(50_000_000)
        r = ws.get_ready_entities("subscription"); b = tt(); T["wait"] += b - a
        if r:
            got = sub.handle.take_message(WrenchStamped, True); c = tt(); T["take"] += c - b
            if got:
                pub.publish(got[0]); k += 1; T["publish"] += tt() - c
    print(" ".join(f"{key}={v / max(k, 1) / 1000:.0f}us" for key, v in T.items()), flush=True)
    raise SystemExit
if mode.endswith("lean"):
    from sdbm_ros.nodes.executor import LeanExecutor
    ex = LeanExecutor([n])
    while rclpy.ok():
        ex.spin_once()
else:
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor()
    ex.add_node(n)
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
"""

SOURCE = r"""
import sys, rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
from rclpy.serialization import serialize_message
from geometry_msgs.msg import WrenchStamped
from sdbm_ros.nodes.executor import LeanExecutor
rclpy.init()
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
n = Node("source")
topic = sys.argv[1]
pub = n.create_publisher(WrenchStamped, topic, qos)
n.create_subscription(WrenchStamped, "pong", lambda b: None, qos, raw=True)
m = WrenchStamped(); m.header.frame_id = "wheel"; data = serialize_message(m)
n.create_timer(0.005, lambda: pub.publish(data))
ex = LeanExecutor([n])
while rclpy.ok():
    ex.spin_once()
"""


def _cpu(pid: int) -> float:
    st = Path(f'/proc/{pid}/stat').read_text().split()
    return (int(st[13]) + int(st[14])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_DOMAIN_ID=os.environ.get('SDBM_BENCH_DOMAIN', '74'),
        ROS_LOG_DIR=tempfile.mkdtemp(prefix='sdbm_bench_'),
    )
    py = sys.executable
    print('echo of one WrenchStamped at 200 Hz, CPU of the echo process (10 s):')
    for topic, modes in (
        ('ping', ('typed-events', 'raw-events', 'typed-lean', 'raw-lean')),
        ('ping2', ('split',)),
    ):
        src = subprocess.Popen([py, '-c', SOURCE, topic], env=env)
        try:
            for mode in modes:
                e = subprocess.Popen(
                    [py, '-c', ECHO, mode], env=env, stdout=subprocess.PIPE, text=True
                )
                time.sleep(3.0)
                if mode == 'split':
                    print(
                        '  raw CDR, main thread CPU per message: '
                        f'{e.communicate(timeout=30)[0].strip()}'
                    )
                    continue
                a = _cpu(e.pid)
                time.sleep(10.0)
                b = _cpu(e.pid)
                e.terminate()
                e.wait()
                print(
                    f'  {mode:<13} {(b - a) / 10.0:.3f} cores = {(b - a) / 10.0 / 200 * 1e6:.0f} '
                    'us per message'
                )
        finally:
            src.terminate()
            src.wait()
    return 0


if __name__ == '__main__':
    sys.exit(main())
