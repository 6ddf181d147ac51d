"""
A separate process that plays the plant and the driver of /sdbm1 at 200 Hz, and a hostile sender.

    python hostile_sender.py MODE PRE HOSTILE POST

MODE ``junk``: for HOSTILE seconds, beside every valid sample, garbage payloads on every input of
the controller, brake and drive (empty, truncated, random, wrong-endian, and well-framed
non-finite or absurd samples of the valid sample's own stamp). MODE ``flood``: valid samples at
ten times the rate, each sample again, and one 20 ms old. It prints one JSON line: the wall times
[s] of the hostile phase and the largest gap between two of its own valid samples [s], so a test
can tell a stalled sender from a node that failed. Its own process, so that the test's observer
cannot stall the plant it plays; it asks for SCHED_FIFO where it may.
"""

import json
import math
import os
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node


def main() -> None:
    mode, pre, hostile, post = sys.argv[1], *map(float, sys.argv[2:5])
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except (PermissionError, AttributeError, OSError):
        pass
    from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
    from sdbm_ros.core.interface import StampedCodec
    from sdbm_ros.nodes.base import PERIODIC_PUB_QOS

    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Node('hostile_sender', enable_rosout=False, start_parameter_services=False)
    types = {'twist': TwistStamped, 'vector': Vector3Stamped, 'wrench': WrenchStamped}
    codecs = {k: StampedCodec(f'geometry_msgs/msg/{t.__name__}') for k, t in types.items()}
    n_fields = {'twist': 6, 'vector': 3, 'wrench': 6}
    targets = [
        ('/sdbm1/driver/torque_demand', 'wrench'),
        ('/sdbm1/vehicle/velocity', 'twist'),
        ('/sdbm1/wheel/creep', 'vector'),
        ('/sdbm1/brake/torque_ref', 'wrench'),
        ('/sdbm1/drive/torque_ref', 'wrench'),
    ]
    pubs = {t: node.create_publisher(types[k], t, PERIODIC_PUB_QOS) for t, k in targets}
    # the hostile sender is another publisher (another DDS writer) beside the plant and the
    # driver: a writer that sends an empty payload stalls its own reliable stream at the readers
    # (measured: Fast DDS delivers nothing more from that writer for 0.5 s), so junk from the
    # plant's own writer would be a broken plant, which the watchdogs are there to catch
    bad = Node('hostile_sender_2', enable_rosout=False, start_parameter_services=False)
    evil = {t: bad.create_publisher(types[k], t, PERIODIC_PUB_QOS) for t, k in targets}
    v, s, demand = 15.0, 0.35, -4000.0
    good = {
        '/sdbm1/vehicle/velocity': lambda st: codecs['twist'].pack(st, (v, 0, 0, 0, 0, 0)),
        '/sdbm1/wheel/creep': lambda st: codecs['vector'].pack(st, (s, s * v, 0.0)),
        '/sdbm1/driver/torque_demand': lambda st: codecs['wrench'].pack(
            st, (0, 0, 0, 0, demand, 0)
        ),
    }
    rng = np.random.default_rng(2112)
    kinds = [int(x) for x in os.environ.get('JUNK_KINDS', '0,1,2,3,4,5,6').split(',')]
    time.sleep(1.0)  # discovery
    t_start = time.time()
    t_h0, t_h1 = t_start + pre, t_start + pre + hostile
    nxt, k, last, gap = time.monotonic(), 0, None, 0.0
    # stamped on the period's grid, as the plant stamps its ticks (PeriodicSchedule.slot_ns):
    # the controller computes at most one sample pair per period, so stamps of the send time,
    # whose jitter on a busy 2-core machine puts two samples less than 0.9 periods apart, would
    # drop one tick in five (measured) and make the loop's rate the sender's jitter
    grid0 = time.time_ns()
    while time.time() < t_h1 + post:
        st = grid0 + k * 5_000_000
        for topic, f in good.items():
            pubs[topic].publish(f(st))
        now = time.monotonic()
        gap = gap if last is None else max(gap, now - last)
        last = now
        k += 1
        if t_h0 <= st * 1e-9 < t_h1:
            if mode == 'junk':
                for i, (topic, typ) in enumerate(targets):
                    n = n_fields[typ]
                    ok = codecs[typ].pack(st, (0.1,) * n)
                    payload = (
                        b'',
                        ok[: len(ok) // 2],
                        rng.bytes(len(ok)),
                        b'\x00\x00' + ok[2:],
                        codecs[typ].pack(st, (math.nan,) * n),
                        codecs[typ].pack(st, (1e30,) * n),
                        codecs[typ].pack(int(rng.integers(0, 2**60)), (math.inf,) * n),
                    )[kinds[(k + i) % len(kinds)]]
                    evil[topic].publish(payload)
            else:
                for j in range(1, 10):
                    for topic in ('/sdbm1/vehicle/velocity', '/sdbm1/wheel/creep'):
                        evil[topic].publish(good[topic](st + j * 500_000))
                for back in (0, 20_000_000):
                    for topic in ('/sdbm1/vehicle/velocity', '/sdbm1/wheel/creep'):
                        evil[topic].publish(good[topic](st - back))
        nxt += 0.005
        time.sleep(max(0.0, nxt - time.monotonic()))
    print(json.dumps({'hostile_from': t_h0, 'hostile_to': t_h1, 'max_gap_s': gap, 'sent': k}))
    sys.stdout.flush()
    os._exit(0)  # no finalization: nothing of the DDS clean-up matters to the test


if __name__ == '__main__':
    main()
