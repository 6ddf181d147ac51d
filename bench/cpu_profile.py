"""
Where one SDBM's CPU goes in wall time (issue #8); measured and printed, never asserted.

    python bench/cpu_profile.py [--out DIR] [--seconds S]

Runs the deployed shape (``sdbm launch --wall-time --record``: five node processes and the
recorder, 200 Hz, low_adhesion_stop) and, in its steady part, measures every process:

* CPU from /proc over the window, split into the Python main thread and the other threads
  (Fast DDS's receive, event and shared-memory threads, which py-spy cannot see);
* with py-spy (``record --nonblocking``: the processes are never paused, so their watchdogs
  see no stall), how the main thread's busy time divides by the Python line it is in:
  publishing (rclpy into Fast DDS), the executor taking and dispatching messages, the node's
  own Python, the CDR codec, the physics and control, rclpy's Python, the rest; waiting in
  the wait set is idle and left out.

Writes ``profile.md`` and ``profile.json`` to --out (default out/bench).  Needs py-spy (the
``bench`` extra; `make bench` installs it) and permission to trace the node processes.
"""

from __future__ import annotations

import argparse
from collections import Counter
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from graph import _cpu_by_child  # bench/graph.py: the launcher's children by name

BIN = Path(sys.executable).parent
SDBM = str(BIN / 'sdbm')
DOMAIN = int(os.environ.get('SDBM_BENCH_DOMAIN') or os.environ.get('ROS_DOMAIN_ID') or 72)
EXECUTOR = Path(__file__).resolve().parents[1] / 'sdbm_ros' / 'nodes' / 'executor.py'
LAYERS = (
    'publish (rclpy + Fast DDS)',
    'executor: take and dispatch (rclpy + rmw + Fast DDS)',
    'node code (sdbm_ros/nodes, Python)',
    'CDR packing (sdbm_ros/core/interface.py)',
    'physics and control (rest of sdbm_ros/core)',
    'rclpy (Python)',
    'other',
)


def _lines(pattern: str) -> set[int]:
    """Return the executor's source lines that contain ``pattern``."""
    return {
        i for i, ln in enumerate(EXECUTOR.read_text().splitlines(), 1) if pattern in ln
    }


WAIT_LINES = _lines('ws.wait(')


def classify(stack: str) -> str:
    """Return the layer of one py-spy stack (frames joined by ';', outermost first)."""
    frames = stack.split(';')
    if any('Publisher.publish' in f or 'rclpy/publisher.py' in f for f in frames):
        return LAYERS[0]
    py = [f for f in frames if '.py:' in f]
    last = py[-1] if py else ''
    if 'sdbm_ros/nodes/executor.py' in last:
        line = int(last.rsplit(':', 1)[1].rstrip(')'))
        return 'idle' if line in WAIT_LINES else LAYERS[1]
    if 'sdbm_ros/core/interface.py' in last:
        return LAYERS[3]
    if 'sdbm_ros/core/' in last:
        return LAYERS[4]
    if 'sdbm_ros/nodes/' in last:
        return LAYERS[2]
    if '(rclpy/' in last:
        return LAYERS[5]
    return LAYERS[6]


def _cpu_threads(pid: int) -> tuple[int, int]:
    """Return (main thread, other threads) CPU ticks of a process."""
    main = other = 0
    for t in Path(f'/proc/{pid}/task').iterdir():
        try:
            st = (t / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        ticks = int(st[11]) + int(st[12])
        if int(t.name) == pid:
            main += ticks
        else:
            other += ticks
    return main, other


def measure(seconds: float, keep: str | None = None) -> dict:
    """Run the deployed shape and profile each process for ``seconds`` s; return the figures."""
    spy = shutil.which('py-spy', path=str(BIN)) or shutil.which('py-spy')
    if spy is None:
        raise SystemExit('py-spy is not installed: pip install py-spy (make bench does)')
    hz = os.sysconf('SC_CLK_TCK')
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(DOMAIN),
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
            ROS_LOG_DIR=str(tmp / 'ros_log'),
        )
        p = subprocess.Popen(
            [SDBM, 'launch', '--scenario', 'low_adhesion_stop', '--wall-time', '--quiet',
             '--record', str(tmp / 'bag'), '--log-dir', str(tmp / 'l'),
             '--duration', str(seconds + 12)],
            env=env,
        )
        try:
            time.sleep(7.0)  # start-up and the driver's start delay are over
            procs = {pid: name for pid, (_, name) in _cpu_by_child(p.pid).items()}
            cpu0 = {pid: _cpu_threads(pid) for pid in procs}
            spies = {
                pid: subprocess.Popen(
                    [spy, 'record', '-p', str(pid), '--nonblocking', '--rate', '200', '--format',
                     'raw', '-d', str(int(seconds)), '-o', str(tmp / f'{pid}.txt')],
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                )
                for pid in procs
            }
            t_end = time.monotonic() + seconds
            errors = {}
            for pid, s in spies.items():
                _, err = s.communicate(timeout=seconds + 60)
                if s.returncode != 0:
                    errors[procs[pid]] = ' '.join(err.split())[-200:]
            time.sleep(max(0.0, t_end - time.monotonic()))
            cpu1 = {pid: _cpu_threads(pid) for pid in procs}
        finally:
            p.wait(timeout=seconds + 120)
        out = {}
        for pid, name in sorted(procs.items(), key=lambda kv: kv[1]):
            (m0, o0), (m1, o1) = cpu0[pid], cpu1[pid]
            layers: Counter = Counter()
            f = tmp / f'{pid}.txt'
            if keep and f.exists():
                Path(keep).mkdir(parents=True, exist_ok=True)
                shutil.copy(f, Path(keep) / f'{name}.txt')
            if f.exists():
                for ln in f.read_text().splitlines():
                    stack, _, n = ln.rpartition(' ')
                    if n.isdigit():
                        layers[classify(stack)] += int(n)
            busy = sum(v for k, v in layers.items() if k != 'idle')
            out[name] = {
                'main_cores': (m1 - m0) / hz / seconds,
                'other_threads_cores': (o1 - o0) / hz / seconds,
                'samples': sum(layers.values()),
                'busy_split': {k: layers[k] / busy for k in LAYERS} if busy else {},
                'error': errors.get(name),
            }
        return out


def report(res: dict) -> str:
    """Return the markdown table of the figures."""
    head = (
        '| process | CPU [cores]: main thread + DDS threads | '
        + ' | '.join(LAYERS)
        + ' |\n|---|---|'
        + '---|' * len(LAYERS)
        + '\n'
    )
    rows = []
    for name, r in res['processes'].items():
        split = r['busy_split']
        cells = [f'{100 * split[k]:.0f} %' if split else '-' for k in LAYERS]
        if r.get('error'):
            cells[0] = f'py-spy: {r["error"]}'
        rows.append(
            f'| {name} | {r["main_cores"] + r["other_threads_cores"]:.3f}: '
            f'{r["main_cores"]:.3f} + {r["other_threads_cores"]:.3f} | ' + ' | '.join(cells) + ' |'
        )
    tot = sum(r['main_cores'] + r['other_threads_cores'] for r in res['processes'].values())
    return (
        f'One SDBM at 200 Hz in wall time, five processes and the recorder, '
        f'{res["seconds"]:.0f} s of low_adhesion_stop (`python bench/cpu_profile.py`, '
        f'{res["date"]}): {tot:.2f} cores in all. The columns after the CPU split the main '
        "thread's busy time (py-spy samples, waiting in the wait set left out).\n\n"
        + head + '\n'.join(rows) + '\n'
    )


def main() -> int:
    """Measure, write profile.md and profile.json, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--out', default='out/bench')
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--keep', metavar='DIR', help="also keep py-spy's raw stacks in DIR")
    a = ap.parse_args()
    res = {'seconds': a.seconds, 'date': time.strftime('%Y-%m-%d'),
           'processes': measure(a.seconds, a.keep)}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'profile.json').write_text(json.dumps(res, indent=2))
    md = report(res)
    (out / 'profile.md').write_text(md)
    print(md)
    return 0


if __name__ == '__main__':
    sys.exit(main())
