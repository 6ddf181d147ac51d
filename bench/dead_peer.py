"""
A peer that stops at the wrong moment: shared memory against loopback UDP; printed, not asserted.

    python bench/dead_peer.py [--stops N] [--rounds R] [--out DIR]

Issue #21.  One SDBM as processes (started as ``sdbm launch`` does, wall time, a long slide on
fig6) runs once with each Fast DDS profile: ``config/fastdds.xml`` (user data on shared memory,
rmw_fastrtps's choice on localhost) and ``config/fastdds_localhost.xml`` (user data on UDP over
loopback, what the package's processes use with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).
In each run:

* the graph's CPU (user + system of every node process) over 10 s of slide protection;
* the controller is SIGSTOPped N times at seeded random moments for 0.25 s each: a stop that
  lands while the controller holds its shared-memory port's mutex blocks every writer towards it;
  counted is every stop after which the brake had published nothing for 0.2 s;
* then the controller is stopped until the brake falls silent (at most 200 times) and
  SIGKILLed while stopped, as a crash at the wrong moment: on shared memory the lock is never
  given back, Fast DDS waits 1 s for it per sample; the brake's longest silence in the 4 s
  after the kill (its fail-safe publishes at 40 Hz).

The rounds alternate the profiles so that a change of the host's load (steal) hits both.
Writes ``dead_peer.md`` and ``dead_peer.json`` to --out (default out/bench).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from sdbm_ros.nodes.middleware import PROFILES  # the package's two: shared memory, UDP on loopback

DOMAIN = int(os.environ.get('SDBM_BENCH_DOMAIN') or 75)
SCENARIO = """name: long_slide
creep: fig6
initial: {v: 30.0}
demand:
  - {t: 0.0, torque: -4000.0}
end: {standstill_hold: 1.0, max_duration: 90.0}
"""
LABEL = {'fastdds.xml': 'shared memory', 'fastdds_localhost.xml': 'UDP on loopback'}


def _cpu(pids) -> float:
    tot = 0
    for p in pids:
        try:
            st = Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        tot += int(st[11]) + int(st[12])
    return tot / os.sysconf('SC_CLK_TCK')


def one(profile: str, stops: int, seed: int) -> dict:
    """One run with ``profile`` (in a process of its own: Fast DDS reads the profile once)."""
    from sdbm_ros.core.config import config_path

    tmp = Path(tempfile.mkdtemp(prefix='sdbm_dead_peer_'))
    # a copy: the package's own path would be chosen again by the nodes for their settings
    prof = tmp / profile
    shutil.copy(config_path(profile), prof)
    os.environ.update(
        ROS_DOMAIN_ID=str(DOMAIN),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_LOG_DIR=str(tmp / 'ros_log'),
        FASTDDS_DEFAULT_PROFILES_FILE=str(prof),
    )
    sc = tmp / 'sc.yaml'
    sc.write_text(SCENARIO)
    import rclpy
    from rclpy.node import Node

    from sdbm_ros.nodes.base import GRAPH_QOS
    from geometry_msgs.msg import WrenchStamped

    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Node('dead_peer_observer', enable_rosout=False, start_parameter_services=False)
    stamps = []
    node.create_subscription(
        WrenchStamped, '/sdbm1/brake/torque',
        lambda m: stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), GRAPH_QOS,
    )
    stop = threading.Event()
    th = threading.Thread(target=lambda: [rclpy.spin_once(node, timeout_sec=0.05)
                                          for _ in iter(stop.is_set, True)], daemon=True)
    th.start()
    # the nodes of /sdbm1 as `sdbm launch` starts them, without its supervision (which would end
    # the graph when the controller dies), as the kill tests of test_failsafe.py do
    import argparse

    from sdbm_ros.tools.launch import build_commands

    args = argparse.Namespace(sdbms=1, scenario=str(sc), params=None, sim_time=False,
                              real_time_factor=1.0, record=None, composed=False)
    (tmp / 'nodes').mkdir()
    nodes = {}
    for label, argv in build_commands(args, tmp / 'nodes'):
        nodes[label.rsplit('/', 1)[-1]] = subprocess.Popen(
            argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    res = {'profile': profile}
    try:
        t0 = time.monotonic()
        while len(stamps) < 600 and time.monotonic() - t0 < 60:
            time.sleep(0.1)
        pids = [p.pid for p in nodes.values()]
        a = _cpu(pids)
        time.sleep(10.0)
        res['graph_cores'] = round((_cpu(pids) - a) / 10.0, 3)
        rng = random.Random(seed)
        ctl = nodes['controller'].pid
        stalls, longest = 0, 0.0
        for _ in range(stops):
            time.sleep(rng.uniform(0.05, 0.15))
            os.kill(ctl, signal.SIGSTOP)
            time.sleep(0.25)
            silent = time.time() - stamps[-1]
            if silent > 0.2:
                stalls += 1
                # how long the brake stays silent once the controller goes on again
                os.kill(ctl, signal.SIGCONT)
                n = len(stamps)
                t1 = time.time()
                while len(stamps) == n and time.time() - t1 < 3.0:
                    time.sleep(0.005)
                longest = max(longest, silent + time.time() - t1)
            os.kill(ctl, signal.SIGCONT)
        res.update(stops=stops, brake_stalls=stalls, longest_silence_s=round(longest, 3))
        # then the kill: stopped until the brake falls silent (the controller holds the lock),
        # at most 200 times, and SIGKILLed stopped; the brake's longest silence in the 4 s after
        held = False
        for _ in range(200):
            time.sleep(rng.uniform(0.05, 0.15))
            os.kill(ctl, signal.SIGSTOP)
            time.sleep(0.25)
            if time.time() - stamps[-1] > 0.2:
                held = True
                break
            os.kill(ctl, signal.SIGCONT)
        t_kill = time.time()
        os.kill(ctl, signal.SIGKILL)
        time.sleep(4.0)
        st = [x for x in stamps if x > t_kill - 0.5]
        gaps = [b - a for a, b in zip(st, st[1:])]
        res.update(kill_while_holding=held, kill_silence_s=round(max(gaps, default=4.0), 3))
    finally:
        for p in nodes.values():
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.send_signal(signal.SIGINT)
        for p in nodes.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        stop.set()
        th.join(2)
        node.destroy_node()
        rclpy.try_shutdown()
        shutil.rmtree(tmp, ignore_errors=True)
    return res


def main() -> int:
    """Alternate the profiles over the rounds, each run in a process of its own."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--stops', type=int, default=100)
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--out', default='out/bench')
    ap.add_argument('--one', choices=PROFILES, help=argparse.SUPPRESS)
    ap.add_argument('--seed', type=int, default=1, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.one, a.stops, a.seed)))
        return 0
    runs = []
    for r in range(a.rounds):
        for prof in PROFILES if r % 2 == 0 else PROFILES[::-1]:
            out = subprocess.run(
                [sys.executable, __file__, '--one', prof, '--stops', str(a.stops),
                 '--seed', str(r + 1)],
                capture_output=True, text=True, timeout=600,
            )
            line = (out.stdout.strip().splitlines() or ['{}'])[-1]
            if line.startswith('{'):
                res = json.loads(line)
            else:
                res = {'profile': prof, 'error': out.stderr[-300:]}
            print(json.dumps(res), flush=True)
            runs.append(res)
    rows = ['| profile | user data | graph CPU [cores] | brake stalls / SIGSTOPs | '
            "brake's longest silence after the controller's SIGKILL [s] |",
            '|---|---|---|---|---|']
    for prof in PROFILES:
        rs = [x for x in runs if x.get('profile') == prof and 'error' not in x]
        if not rs:
            continue
        rows.append(
            f'| `{prof}` | {LABEL[prof]} | '
            + ', '.join(f'{x["graph_cores"]:.3f}' for x in rs) + ' | '
            + f'{sum(x["brake_stalls"] for x in rs)} / {sum(x["stops"] for x in rs)} | '
            + ', '.join(
                f'{x["kill_silence_s"]:.2f}' + ('' if x['kill_while_holding'] else ' (not held)')
                for x in rs
            )
            + ' |'
        )
    md = '\n'.join(rows) + '\n'
    print(md)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'dead_peer.md').write_text(md)
    (out / 'dead_peer.json').write_text(json.dumps(runs, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
