"""
The node graph's real-time figures (issue #8), measured on this machine; printed, never asserted.

    python bench/graph.py [--out DIR] [--quick]

Every case runs ``sdbm launch`` as a user does (own ROS_DOMAIN_ID, discovery on
localhost) and judges the recorded bag with ``sdbm bag check``:

1. wall time, recorder on: 4 SDBMs at 200 Hz, every node its own process; 1 SDBM at 1 kHz
2. simulated time as fast as it goes (fig6): 1 SDBM composed, 1 SDBM as processes, 4 SDBMs as
processes
3. loop latency (plant sample -> both torques back at the plant), p50/p99, and the loop delay it
gives
4. the same scenario in wall and simulated time: bag-check figures and the brake reference's
   tick-to-tick p99 side by side
5. SIGINT to a loaded 4-SDBM launch: time until every process is gone, leftovers, bag complete

Writes ``graph.md`` and ``graph.json`` (with the machine's description) to --out
(default out/bench).  The "before" column is what issue #8 measured on main
before the event-driven graph (commit 8d10aef), quoted from the issue.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

BIN = Path(sys.executable).parent
SDBM = str(BIN / 'sdbm')
DOMAIN = int(os.environ.get('SDBM_BENCH_DOMAIN') or os.environ.get('ROS_DOMAIN_ID') or 71)

BEFORE = {  # issue #8, "Where it stands" (main at 8d10aef)
    'wall_4x200_on_time': '27-36 % of ticks missed with 2 SDBMs',
    'wall_1x1k_on_time': 'not run',
    'sim_1_composed_x': '2.1x (9.2 s for 19.1 s)',
    'sim_1_processes_x': '1.3x (15.1 s)',
    'sim_4_processes_x': '0.15x (about 130 s), launch exited 1',
    'latency': '3 samples assumed, not measured',
    'brake_ref_p99': '196 N m/tick wall vs 1.4 sim',
    'shutdown_4': 'a controller did not stop within 15 s',
}


def _env(tmp: Path) -> dict:
    return dict(
        os.environ,
        ROS_DOMAIN_ID=str(DOMAIN),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_LOG_DIR=str(tmp / 'ros_log'),
        PYTHONUNBUFFERED='1',
    )


def _launch(
    args: list[str], tmp: Path, timeout: float = 600
) -> tuple[int, list[tuple[float, str]]]:
    """Run ``sdbm launch``; returns (exit code, [(monotonic time, line)])."""
    p = subprocess.Popen(
        [SDBM, 'launch', '--log-dir', str(tmp / 'launch'), *args],
        env=_env(tmp),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    end = time.monotonic() + timeout
    for line in p.stdout:
        lines.append((time.monotonic(), line.rstrip()))
        if time.monotonic() > end:
            p.send_signal(signal.SIGINT)
    p.wait()
    return p.returncode, lines


def _check(bag: Path) -> dict:
    r = subprocess.run([SDBM, 'bag', 'check', str(bag), '--json'], capture_output=True, text=True)
    try:
        return json.loads(r.stdout)
    except json.JSONDecodeError:
        return {'error': r.stderr.strip() or r.stdout.strip(), 'sdbms': []}


def _between(lines, a: str, b: str) -> float | None:
    ta = next((t for t, s in lines if a in s), None)
    tb = next((t for t, s in lines if b in s), None)
    return None if ta is None or tb is None else tb - ta


def _worst(rep: dict, path) -> float | None:
    vals = []
    for s in rep.get('sdbms', []):
        x = s
        for k in path:
            x = (x or {}).get(k) if isinstance(x, dict) else None
        if isinstance(x, (int, float)):
            vals.append(float(x))
    return vals


def _summary(rep: dict) -> dict:
    out = {'passed': rep.get('passed'), 'error': rep.get('error')}
    on = _worst(rep, ['timing', 'on_time'])
    out['on_time_min'] = min(on) if on else None
    out['late_ticks'] = sum(_worst(rep, ['timing', 'late_ticks']) or [0])
    out['missed_ticks'] = sum(_worst(rep, ['timing', 'missed_ticks']) or [0])
    out['latency_p50_us'] = max(_worst(rep, ['timing', 'loop_latency_p50_us']) or [float('nan')])
    out['latency_p99_us'] = max(_worst(rep, ['timing', 'loop_latency_p99_us']) or [float('nan')])
    miss = [
        max(c['missing_fraction'] for c in s['completeness'].values())
        for s in rep.get('sdbms', [])
    ]
    out['missing_fraction_max'] = max(miss) if miss else None
    out['failed'] = [
        f'{s["namespace"]}: {v["criterion"]} = {v["value"]}'
        for s in rep.get('sdbms', [])
        for v in s['verdicts']
        if not v['passed']
    ]
    return out


def _params(tmp: Path, rate: float) -> Path:
    f = tmp / 'rate.yaml'
    f.write_text(
        ''.join(
            f'/**/{n}:\n  ros__parameters:\n    rate_hz: {rate}\n'
            for n in ('plant', 'brake', 'drive', 'controller', 'driver')
        )
    )
    return f


def case_wall(n: int, rate: float, scenario: str, composed: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        args = [
            '--sdbms',
            str(n),
            '--scenario',
            scenario,
            '--wall-time',
            '--record',
            str(tmp / 'bag'),
            '--quiet',
        ] + (['--composed'] if composed else [])
        if rate != 200.0:
            args += ['--params', str(_params(tmp, rate))]
        t0 = time.monotonic()
        rc, lines = _launch(args, tmp)
        res = {'exit': rc, 'wall_s': time.monotonic() - t0, **_summary(_check(tmp / 'bag'))}
        res['counts'] = _bag_counts(tmp / 'bag', n)
        return res


def case_wall_vehicle(n: int, scenario: str) -> dict:
    """Wall time, recorder on, one simulator process for all n wheels (--vehicle --true-speed)."""
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        args = ['--vehicle', '--true-speed', '--sdbms', str(n), '--scenario', scenario,
                '--wall-time', '--record', str(tmp / 'bag'), '--quiet']
        t0 = time.monotonic()
        rc, lines = _launch(args, tmp)
        res = {'exit': rc, 'wall_s': time.monotonic() - t0, **_summary(_check(tmp / 'bag'))}
        res['counts'] = _bag_counts(tmp / 'bag', n)
        return res


def _bag_counts(bag: Path, n: int) -> dict:
    r = subprocess.run([SDBM, 'bag', 'info', str(bag), '--json'], capture_output=True, text=True)
    try:
        info = json.loads(r.stdout)
    except json.JSONDecodeError:
        return {}
    return {'messages': info.get('messages'), 'topics': len(info.get('topics', []))}


def case_sim(n: int, composed: bool, scenario: str = 'fig6') -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        args = ['--sdbms', str(n), '--scenario', scenario, '--real-time-factor', '0'] + (
            ['--composed'] if composed else []
        )
        t0 = time.monotonic()
        rc, lines = _launch(args, tmp)
        total = time.monotonic() - t0
        run = _between(lines, 'connected, scenario running', 'every scenario finished')
        sim_s = _sim_duration(scenario)
        return {
            'exit': rc,
            'total_wall_s': total,
            'run_wall_s': run,
            'simulated_s': sim_s,
            'real_time_factor': (sim_s / run) if run else None,
        }


def _sim_duration(scenario: str) -> float:
    from sdbm_ros.core.closed_loop import simulate_scenario
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.design import load_design_config
    from sdbm_ros.core.scenario import load_scenario

    _, setup, _ = load_design_config(config_path('design.yaml'))
    return float(simulate_scenario(setup, load_scenario(scenario)).t[-1])


def case_quality(scenario: str) -> dict:
    from sdbm_ros.bag.reader import read_bag

    out = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for mode in ('sim', 'wall'):
            bag = tmp / f'bag_{mode}'
            args = ['--scenario', scenario, '--record', str(bag), '--quiet'] + (
                ['--wall-time'] if mode == 'wall' else []
            )
            rc, _ = _launch(args, tmp)
            rep = _check(bag)
            s = rep['sdbms'][0] if rep.get('sdbms') else {}
            ref = read_bag(bag).runs['/sdbm1'].series['brake/torque_ref']
            steps = np.abs(np.diff(ref.cols['T_B_ref']))
            sp = s.get('slide_protection') or {}
            st = s.get('stopping') or {}
            tm = s.get('timing') or {}
            out[mode] = {
                'exit': rc,
                'passed': rep.get('passed'),
                'on_time': tm.get('on_time'),
                'latency_p50_us': tm.get('loop_latency_p50_us'),
                'latency_p99_us': tm.get('loop_latency_p99_us'),
                'slide_mean_error': sp.get('mean_error'),
                'slide_rms_error': sp.get('rms_error'),
                'skid_mean_error': (s.get('skid_protection') or {}).get('mean_error'),
                'stopping_time_s': st.get('time_s'),
                'stopping_distance_m': st.get('distance_m'),
                'brake_ref_step_p99_Nm': float(np.percentile(steps, 99)) if steps.size else None,
                'mode_changes': int(
                    np.sum(np.diff(_mode_codes(read_bag(bag).runs['/sdbm1'])) != 0)
                ),
            }
    return out


def _mode_codes(run) -> np.ndarray:
    m = run.series['controller/mode'].cols['mode']
    return np.unique(m, return_inverse=True)[1]


def case_shutdown(n: int = 4) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bag = tmp / 'bag'
        p = subprocess.Popen(
            [
                SDBM,
                'launch',
                '--sdbms',
                str(n),
                '--scenario',
                'low_adhesion_stop',
                '--wall-time',
                '--record',
                str(bag),
                '--quiet',
                '--log-dir',
                str(tmp / 'launch'),
            ],
            env=_env(tmp),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        time.sleep(10.0)
        kids = _descendants(p.pid)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
        dt = time.monotonic() - t0
        left = [k for k in kids if _alive(k)]
        r = subprocess.run(
            [SDBM, 'bag', 'info', str(bag), '--json'], capture_output=True, text=True
        )
        return {
            'processes': len(kids),
            'stop_s': dt,
            'exit': p.returncode,
            'leftover': len(left),
            'bag_readable': r.returncode == 0,
        }


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        q = todo.pop()
        for d in Path('/proc').iterdir():
            if d.name.isdigit():
                try:
                    if int((d / 'stat').read_text().split()[3]) == q:
                        out.append(int(d.name))
                        todo.append(int(d.name))
                except (OSError, IndexError):
                    pass
    return out


def _alive(pid: int) -> bool:
    try:
        st = Path(f'/proc/{pid}/stat').read_text().split()
        return st[2] != 'Z'
    except OSError:
        return False


def case_cpu() -> dict:
    """Steady CPU of one SDBM at 200 Hz in wall time (4 s to 10 s after start), per process."""
    hz = os.sysconf('SC_CLK_TCK')
    out = {}
    for label, extra in (('processes', []), ('composed', ['--composed'])):
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            p = subprocess.Popen(
                [
                    SDBM,
                    'launch',
                    '--scenario',
                    'low_adhesion_stop',
                    '--duration',
                    '12',
                    '--quiet',
                    '--wall-time',
                    '--log-dir',
                    str(tmp / 'l'),
                    *extra,
                ],
                env=_env(tmp),
            )
            time.sleep(4.0)
            a = _cpu_by_child(p.pid)
            time.sleep(6.0)
            b = _cpu_by_child(p.pid)
            p.wait()
            out[label] = {b[k][1]: (b[k][0] - a[k][0]) / hz / 6.0 for k in b if k in a}
    return out


def _cpu_by_child(pid: int) -> dict:
    out = {}
    for q in Path('/proc').iterdir():
        if q.name.isdigit():
            try:
                st = (q / 'stat').read_text().split()
                if int(st[3]) == pid:
                    out[int(q.name)] = (
                        int(st[13]) + int(st[14]),
                        (q / 'cmdline').read_bytes().split(b'\0')[3].decode(),
                    )
            except (OSError, IndexError):
                pass
    return out


def machine() -> dict:
    cpu = next(
        (
            ln.split(':', 1)[1].strip()
            for ln in Path('/proc/cpuinfo').read_text().splitlines()
            if ln.startswith('model name')
        ),
        platform.processor(),
    )
    import importlib.metadata as md

    return {
        'cpus': os.cpu_count(),
        'cpu': cpu,
        'python': platform.python_version(),
        'kernel': platform.release(),
        'rclpy': md.version('ros-rclpy') if _has('ros-rclpy') else '?',
        'date': time.strftime('%Y-%m-%d'),
    }


def _has(dist: str) -> bool:
    import importlib.metadata as md

    try:
        md.version(dist)
        return True
    except md.PackageNotFoundError:
        return False


def _f(x, fmt='{:.4g}'):
    return '-' if x is None or (isinstance(x, float) and not np.isfinite(x)) else fmt.format(x)


def report(res: dict) -> str:
    from sdbm_ros.core.schedule import loop_delay_from_latency

    m = res['machine']
    w4, w1k = res['wall_4x200'], res['wall_1x1000']
    wv = res.get('wall_4x200_vehicle') or {}
    wc = res.get('wall_4x200_composed') or {}
    rows = [
        (
            '4 SDBMs, 200 Hz, wall time, 20 processes + recorder: plant ticks on time (min over '
            'SDBMs)',
            _f(w4['on_time_min'], '{:.4%}')
            + f' (late {w4["late_ticks"]:.0f}, missed {w4["missed_ticks"]:.0f})',
            BEFORE['wall_4x200_on_time'],
        ),
        (
            '... samples missing in the bag (worst topic)',
            _f(w4['missing_fraction_max'], '{:.4%}'),
            '',
        ),
        (
            '... `sdbm bag check`',
            'pass' if w4['passed'] else 'FAIL: ' + '; '.join(w4['failed'][:3]),
            '',
        ),
        (
            '4 SDBMs, 200 Hz, wall time, one simulator process for the 4 wheels + 16 processes + '
            'recorder (`--vehicle --true-speed`): ticks on time',
            _f(wv.get('on_time_min'), '{:.4%}')
            + f' (late {wv.get("late_ticks", 0):.0f}, missed {wv.get("missed_ticks", 0):.0f})',
            'not run',
        ),
        (
            '4 SDBMs, 200 Hz, wall time, composed (one process per SDBM) + recorder: ticks on '
            'time / `bag check`',
            _f(wc.get('on_time_min'), '{:.4%}')
            + f' (late {wc.get("late_ticks", 0):.0f}, missed {wc.get("missed_ticks", 0):.0f})'
            + (
                ' / pass'
                if wc.get('passed')
                else ' / FAIL: ' + '; '.join(wc.get('failed', [])[:2])
            ),
            '10-13 % of ticks missed with 2 SDBMs',
        ),
        (
            '1 SDBM, 1 kHz, wall time, 5 processes + recorder: ticks on time',
            _f(w1k['on_time_min'], '{:.4%}')
            + f' (late {w1k["late_ticks"]:.0f}, missed {w1k["missed_ticks"]:.0f})',
            BEFORE['wall_1x1k_on_time'],
        ),
        (
            '... samples missing / `bag check`',
            _f(w1k['missing_fraction_max'], '{:.4%}')
            + ' / '
            + ('pass' if w1k['passed'] else 'FAIL: ' + '; '.join(w1k['failed'][:3])),
            '',
        ),
    ]
    for key, label in (
        ('sim_1_composed', '1 SDBM composed'),
        ('sim_1_processes', '1 SDBM, 5 processes'),
        ('sim_4_processes', '4 SDBMs, 20 processes'),
    ):
        r = res[key]
        rows.append(
            (
                f'sim time as fast as it goes, fig6, {label}: x real time (scenario only)',
                _f(r['real_time_factor'], '{:.1f}x') + f' ({_f(r["run_wall_s"], "{:.1f}")} s for '
                f'{r["simulated_s"]:.1f} s; {_f(r["total_wall_s"], "{:.1f}")} s with start-up; '
                f'exit {r["exit"]})',
                BEFORE[key + '_x'],
            )
        )
    qw = dict(res['quality']['wall'])
    for k in ('latency_p50_us', 'latency_p99_us'):
        qw[k] = float('nan') if qw.get(k) is None else qw[k]
    rows.append(
        (
            f'1 SDBM, 200 Hz, wall time, 5 processes + recorder ({res["quality_scenario"]}): '
            'ticks on time',
            _f(qw.get('on_time'), '{:.4%}')
            + (' / `bag check` pass' if qw.get('passed') else ' / `bag check` FAIL'),
            '1.4 % of the samples missed (low_adhesion_stop)',
        )
    )
    for key, label, r in (
        ('quality', '1 SDBM 200 Hz', qw),
        ('wall_4x200', '4 SDBMs 200 Hz', res['wall_4x200']),
        ('wall_1x1000', '1 SDBM 1 kHz', res['wall_1x1000']),
    ):
        period = 1e6 / (1000.0 if key == 'wall_1x1000' else 200.0)
        d = (
            loop_delay_from_latency(r['latency_p99_us'] * 1e3, period * 1e3)
            if np.isfinite(r['latency_p99_us'])
            else None
        )
        rows.append(
            (
                f'loop latency plant -> torques -> plant, {label}: p50 / p99 (period {period:.0f} '
                'us)',
                f'{_f(r["latency_p50_us"], "{:.0f}")} / {_f(r["latency_p99_us"], "{:.0f}")} us -> '
                'loop delay '
                f'{d} sample(s)',
                BEFORE['latency'],
            )
        )
    q = res['quality']
    for k, label in (
        ('slide_mean_error', 'slide protection mean s - s_R'),
        ('skid_mean_error', 'skid protection mean v_s - v_s,R [m/s]'),
        ('stopping_distance_m', 'stopping distance [m]'),
        ('stopping_time_s', 'stopping time [s]'),
        ('brake_ref_step_p99_Nm', 'brake reference tick-to-tick p99 [N m]'),
        ('mode_changes', 'mode changes'),
    ):
        rows.append(
            (
                f'{res["quality_scenario"]}, sim vs wall: {label}',
                f'{_f(q["sim"][k])} vs {_f(q["wall"][k])}',
                BEFORE['brake_ref_p99'] if k == 'brake_ref_step_p99_Nm' else '',
            )
        )
    s = res['shutdown']
    rows.append(
        (
            'SIGINT to a 4-SDBM wall-time launch with recorder: every process gone after',
            f'{s["stop_s"]:.2f} s ({s["processes"]} processes, {s["leftover"]} left, exit '
            f'{s["exit"]}, '
            f'bag {"readable" if s["bag_readable"] else "UNREADABLE"})',
            BEFORE['shutdown_4'],
        )
    )
    cpu = res.get('cpu') or {}
    if cpu:
        pr, co = cpu.get('processes', {}), cpu.get('composed', {})
        rows.append(
            (
                'CPU of one SDBM at 200 Hz, wall time, 5 processes',
                f'{sum(pr.values()):.2f} cores ('
                + ', '.join(f'{k} {v:.2f}' for k, v in pr.items())
                + ')',
                '0.89 cores',
            )
        )
        rows.append(('... composed (one process)', f'{sum(co.values()):.2f} cores', '0.51 cores'))
    head = (
        f'Measured {m["date"]} on {m["cpus"]} x {m["cpu"]}, Linux {m["kernel"]}, Python '
        f'{m["python"]}, '
        f'rclpy {m["rclpy"]} (PyPI wheels).\n\n| figure | now | before (issue #8, main 8d10aef) '
        '|\n|---|---|---|\n'
    )
    return head + '\n'.join(f'| {a} | {b} | {c} |' for a, b, c in rows) + '\n'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default='out/bench')
    ap.add_argument(
        '--scenario', default='fig6', help='scenario of the wall-time and quality cases'
    )
    ap.add_argument(
        '--only',
        nargs='*',
        default=None,
        help='run only these cases; the rest from DIR/graph.json',
    )
    a = ap.parse_args()
    res = {'machine': machine(), 'quality_scenario': a.scenario}
    prev = Path(a.out) / 'graph.json'
    if a.only is not None and prev.exists():
        res = {**json.loads(prev.read_text()), 'machine': machine()}
    steps = [
        ('wall_4x200', lambda: case_wall(4, 200.0, a.scenario)),
        ('wall_1x1000', lambda: case_wall(1, 1000.0, a.scenario)),
        ('wall_4x200_vehicle', lambda: case_wall_vehicle(4, a.scenario)),
        ('wall_4x200_composed', lambda: case_wall(4, 200.0, a.scenario, composed=True)),
        ('sim_1_composed', lambda: case_sim(1, True)),
        ('sim_1_processes', lambda: case_sim(1, False)),
        ('sim_4_processes', lambda: case_sim(4, False)),
        ('quality', lambda: case_quality(a.scenario)),
        ('shutdown', lambda: case_shutdown(4)),
        ('cpu', case_cpu),
    ]
    for i, (key, fn) in enumerate(steps, 1):
        if a.only is not None and key not in a.only:
            continue
        print(f'[{i}/{len(steps)}] {key} ...', flush=True)
        t0 = time.monotonic()
        res[key] = fn()
        print(
            f'      {time.monotonic() - t0:.0f} s: {json.dumps(res[key], default=str)[:300]}',
            flush=True,
        )
    write_results(Path(a.out), 'graph', res, report(res))
    return 0


def write_results(out: Path, stem: str, res: dict, md: str) -> None:
    """Write ``stem``.json and ``stem``.md to ``out`` and print the markdown."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f'{stem}.json').write_text(json.dumps(res, indent=2, default=str))
    (out / f'{stem}.md').write_text(md)
    print(md)


if __name__ == '__main__':
    sys.exit(main())
