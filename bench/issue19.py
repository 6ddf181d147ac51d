"""
Issue #19's figures against its targets, the old behaviour beside the new in one run.

Printed, never asserted.

    python bench/issue19.py [--out DIR] [--runs N] [--only CASE ...]

Every case is a real ``sdbm launch`` as a user runs it (own ROS_DOMAIN_ID, discovery on
localhost), judged by ``sdbm bag check`` where it records:

* ``startup``: fig6 in simulated time as fast as it goes, end to end as a user times it (the
  command to its exit) and the first line's delay: 1 SDBM composed, 1 SDBM as processes,
  4 SDBMs composed (targets: >= 12x, >= 5x, >= 4x real time);
* ``first_tick``: wall time, 1 SDBM composed with the recorder: the command to the first
  recorded ``wheel/creep`` stamp (target: <= 1 s);
* ``readme``: the README's wall-time example (``--scenario fig7 --wall-time --composed
  --record``) with an ``sdbm param get``, ``param set``, ``bag info`` and ``topic list`` alongside
  each run, ``--runs`` times, on the real-time scheduler and with ``--rt-priority 0`` (the
  scheduler before 0.14.0) (target: 10 of 10 pass);
* ``four``: 4 SDBMs composed with the recorder (fig6), both schedulers (target: >= 99.9 % of
  ticks on time in several runs, no sample lost);
* ``vehicle``: the composed whole vehicle with its recorder inside (fig6), and two cars (8
  SDBMs, target >= 99 %);
* ``smooth``: low_adhesion_stop composed, wall time against simulated time: the brake
  reference's p99 tick-to-tick step and the mode changes (targets: within 2x and +2).

Writes ``issue19.md`` and ``issue19.json`` to --out (default out/bench).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from graph import (  # noqa: E402,I100 - bench/graph.py beside this file
    _check, _env, _f, _launch, _mode_codes, _sim_duration, _summary, machine, SDBM,
    write_results,
)

#: what the issue measured on main 0.4.1 (its text), for the "before" column
BEFORE = {
    'sim_1_composed': '4.0x (4.7 s end to end)',
    'sim_1_processes': '2.1x (9.0 s)',
    'sim_4_composed': 'not measured (4 as processes 0.76x, 25 s)',
    'first_tick': '3.8 s before the first line',
    'readme': 'passed once, failed the next time (0.9992, 0.9971)',
    'four': '99.0 % (worst SDBM, launch summary), 99.8 % from the bag',
    'vehicle': 'not measured',
    'two_cars': 'not measured',
    'smooth': 'p99 step 5.0 vs 1.7 N m (3.0x), 6 vs 3 mode changes',
}
TARGET = {
    'sim_1_composed': '>= 12x',
    'sim_1_processes': '>= 5x',
    'sim_4_composed': '>= 4x',
    'first_tick': '<= 1 s',
    'readme': '10 of 10 pass',
    'four': '>= 99.9 %, no sample lost, several runs',
    'vehicle': '>= 99.9 %',
    'two_cars': '>= 99 %',
    'smooth': 'step within 2x, mode changes within +2',
}


def case_startup(runs: int) -> dict:
    sim_s = _sim_duration('fig6')
    out = {}
    for key, argv in (
        ('sim_1_composed', ['--composed']),
        ('sim_1_processes', []),
        ('sim_4_composed', ['--composed', '--sdbms', '4']),
    ):
        tot, first = [], []
        for _ in range(runs):
            with tempfile.TemporaryDirectory() as d:
                t0 = time.monotonic()
                rc, lines = _launch(['--scenario', 'fig6', '--real-time-factor', '0', *argv],
                                    Path(d))
                tot.append(time.monotonic() - t0)
                first.append(lines[0][0] - t0 if lines else None)
                if rc != 0:
                    tot[-1] = float('nan')
        out[key] = {
            'total_s': tot,
            'first_line_s': first,
            'x_real_time': [sim_s / t for t in tot],
        }
    return out


def case_first_tick(runs: int) -> dict:
    from sdbm_ros.bag.reader import read_bag

    vals = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            t_cmd = time.time()
            _launch(['--scenario', 'fig6', '--composed', '--wall-time', '--record',
                     str(tmp / 'bag'), '--duration', '4', '--quiet'], tmp)
            creep = read_bag(tmp / 'bag').runs['/sdbm1'].series['wheel/creep']
            vals.append(float(creep.t[0]) - t_cmd if len(creep.t) else None)
    return {'first_tick_s': vals}


SIDE = (
    (6.0, ['param', 'get', '/sdbm1/controller', 's_ref_max']),
    (2.0, ['param', 'set', '/sdbm1/controller', 'wsp.K_R', '62000.0']),
    (2.0, ['bag', 'info', '{bag}']),
    (0.0, ['topic', 'list']),
)


def _alongside(tmp: Path, bag: Path) -> threading.Thread:
    """Do what a user does beside a run: parameters, a look at the bag, the topics."""

    def run():
        for wait, argv in SIDE:
            time.sleep(wait)
            subprocess.run([SDBM, *[a.replace('{bag}', str(bag)) for a in argv]],
                           env=_env(tmp), capture_output=True, timeout=60)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def _wall_runs(argv: list[str], runs: int, side: bool = False) -> list[dict]:
    out = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            bag = tmp / 'bag'
            th = _alongside(tmp, bag) if side else None
            rc, _ = _launch([*argv, '--wall-time', '--record', str(bag), '--quiet'], tmp)
            if th is not None:
                th.join(timeout=60)
            rep = _check(bag)
            s = _summary(rep)
            s['exit'] = rc
            s['scheduling'] = sorted({
                (x.get('timing') or {}).get('scheduling') or '?' for x in rep.get('sdbms', [])
            })
            out.append(s)
    return out


def case_readme(runs: int) -> dict:
    argv = ['--scenario', 'fig7', '--composed']
    return {
        'rt': _wall_runs(argv, runs, side=True),
        'default': _wall_runs([*argv, '--rt-priority', '0'], max(3, runs // 2), side=True),
    }


def case_four(runs: int) -> dict:
    argv = ['--scenario', 'fig6', '--composed', '--sdbms', '4']
    return {
        'rt': _wall_runs(argv, runs),
        'default': _wall_runs([*argv, '--rt-priority', '0'], runs),
    }


def case_vehicle(runs: int) -> dict:
    two = Path(tempfile.mkdtemp()) / 'two_cars.yaml'
    two.write_text('/**/plant:\n  ros__parameters:\n    vehicle.n: 8\n    vehicle.M: 60000.0\n')
    argv = ['--scenario', 'fig6', '--composed', '--vehicle']
    return {
        'rt': _wall_runs(argv, runs),
        'default': _wall_runs([*argv, '--rt-priority', '0'], runs),
        'two_cars': _wall_runs([*argv, '--sdbms', '8', '--params', str(two)], 1),
    }


def case_smooth() -> dict:
    from sdbm_ros.bag.reader import read_bag

    out = {}
    for mode, argv in (('sim', []), ('wall', ['--wall-time'])):
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            bag = tmp / 'bag'
            rc, _ = _launch(['--scenario', 'low_adhesion_stop', '--composed', '--record',
                             str(bag), '--quiet', *argv], tmp)
            run = read_bag(bag).runs['/sdbm1']
            steps = np.abs(np.diff(run.series['brake/torque_ref'].cols['T_B_ref']))
            out[mode] = {
                'exit': rc,
                'passed': _check(bag).get('passed'),
                'step_p99_Nm': float(np.percentile(steps, 99)) if steps.size else None,
                'mode_changes': int(np.sum(np.diff(_mode_codes(run)) != 0)),
            }
    return out


def _range(xs, fmt='{:.4g}') -> str:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    if not xs:
        return '-'
    lo, hi = min(xs), max(xs)
    return _f(lo, fmt) if lo == hi else f'{_f(lo, fmt)}-{_f(hi, fmt)}'


def _passes(runs: list[dict]) -> str:
    ok = sum(1 for r in runs if r.get('passed'))
    return (f'{ok} of {len(runs)} pass; ticks on time {_range([r["on_time_min"] for r in runs])}'
            f'; missing {_range([r["missing_fraction_max"] for r in runs])}')


def report(res: dict) -> str:
    m = res['machine']
    rows = []
    st = res.get('startup')
    if st:
        for key, label in (('sim_1_composed', 'fig6 sim time, 1 SDBM composed'),
                           ('sim_1_processes', 'fig6 sim time, 1 SDBM as processes'),
                           ('sim_4_composed', 'fig6 sim time, 4 SDBMs composed')):
            r = st[key]
            rows.append((f'{label}: x real time end to end (s)',
                         f'{_range(r["x_real_time"], "{:.1f}")}x ({_range(r["total_s"], "{:.2f}")}'
                         f' s; first line {_range(r["first_line_s"], "{:.2f}")} s)',
                         BEFORE[key], TARGET[key]))
    if res.get('first_tick'):
        rows.append(('wall time, 1 SDBM composed + recorder: command to the first tick [s]',
                     _range(res['first_tick']['first_tick_s'], '{:.2f}'), BEFORE['first_tick'],
                     TARGET['first_tick']))
    for key, label in (('readme', "the README's fig7 wall-time example, calls alongside"),
                       ('four', '4 SDBMs composed + recorder, wall time')):
        r = res.get(key)
        if r:
            rows.append((f'{label}: real-time scheduler', _passes(r['rt']), BEFORE[key],
                         TARGET[key]))
            rows.append((f'{label}: default scheduler (`--rt-priority 0`, as before 0.14.0)',
                         _passes(r['default']), '', ''))
    v = res.get('vehicle')
    if v:
        rows.append(('composed whole vehicle + its recorder, wall time: real-time scheduler',
                     _passes(v['rt']), BEFORE['vehicle'], TARGET['vehicle']))
        rows.append(('... default scheduler', _passes(v['default']), '', ''))
        rows.append(('two cars (8 SDBMs) in one process', _passes(v['two_cars']),
                     BEFORE['two_cars'], TARGET['two_cars']))
    sm = res.get('smooth')
    if sm:
        rows.append(('low_adhesion_stop composed, brake-reference p99 step wall / sim [N m]; '
                     'mode changes',
                     f'{_f(sm["wall"]["step_p99_Nm"], "{:.1f}")} / '
                     f'{_f(sm["sim"]["step_p99_Nm"], "{:.1f}")}; {sm["wall"]["mode_changes"]} '
                     f'/ {sm["sim"]["mode_changes"]}', BEFORE['smooth'], TARGET['smooth']))
    lines = [
        f'Measured {m["date"]} on {m["cpus"]} x {m["cpu"]}, Linux {m["kernel"]}, Python '
        f'{m["python"]}, rclpy {m["rclpy"]} (issue #19; `python bench/issue19.py`).',
        '',
        '| figure | now | issue #19 measured (main 0.4.1) | target |',
        '|---|---|---|---|',
    ]
    lines += [f'| {a} | {b} | {c} | {d} |' for a, b, c, d in rows]
    return '\n'.join(lines) + '\n'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--out', default='out/bench')
    ap.add_argument('--runs', type=int, default=10, help="runs of the README's example")
    ap.add_argument('--only', nargs='*', default=None, help='these cases; the rest from the JSON')
    a = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    few = max(2, a.runs // 3)
    steps = [
        ('startup', lambda: case_startup(3)),
        ('first_tick', lambda: case_first_tick(3)),
        ('readme', lambda: case_readme(a.runs)),
        ('four', lambda: case_four(few)),
        ('vehicle', lambda: case_vehicle(few)),
        ('smooth', case_smooth),
    ]
    out = Path(a.out)
    prev = out / 'issue19.json'
    res = {}
    if a.only is not None and prev.exists():
        res = json.loads(prev.read_text())
    res['machine'] = machine()
    for i, (key, fn) in enumerate(steps, 1):
        if a.only is not None and key not in a.only:
            continue
        print(f'[{i}/{len(steps)}] {key} ...', flush=True)
        t0 = time.monotonic()
        res[key] = fn()
        print(f'      {time.monotonic() - t0:.0f} s', flush=True)
    write_results(out, 'issue19', res, report(res))
    return 0


if __name__ == '__main__':
    sys.exit(main())
