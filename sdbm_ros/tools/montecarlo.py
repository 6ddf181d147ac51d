"""
``sdbm sweep --n N``: a Monte Carlo over a box of rail conditions, on dask.distributed.

The cases and their figures are :mod:`sdbm_ros.core.montecarlo`'s.  Here they are cut into
chunks and run in this process (the default), on a ``dask.distributed.LocalCluster`` of
``--workers W`` processes on loopback, or on a running dask scheduler (``--scheduler ADDR``:
``tcp://host:8786``, a cluster of machines; its workers need this package installed).  Case k
is drawn from ``(seed, k)`` and the table is sorted by case, so the result is the same, case
for case, whichever runs it.

Writes into ``--out DIR`` (default ``out/montecarlo``):

* ``runs.parquet`` (or ``runs.csv`` with ``--format csv``): one row per case, its parameters
  and figures;
* ``summary.json``: counts, the worst cases with the parameters that produced them, the
  verdicts against the targets (:data:`sdbm_ros.core.montecarlo.TARGETS`);
* ``montecarlo.png``: the figures of merit over the rail box, the worst cases marked.

``sdbm sweep replay DIR --case K --record BAG`` runs case K through the ROS graph (simulated
time, composed) and records it, so that ``sdbm bag check`` and ``bag plot`` show it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

from .argtypes import count, number
from ..core.errors import ConfigError


def add_arguments(p) -> None:
    """Add the Monte Carlo options to ``sdbm sweep``."""
    g = p.add_argument_group('Monte Carlo (with --n)')
    g.add_argument('--n', type=count(1, 10_000_000), default=None, metavar='N',
                   help='run N random cases drawn from --box (default box: mu0 0.03-0.3, '
                   'A 0.1-0.7, B 0.15-1.2, 5-45 m/s, braking 2-8 kN m, driving 2-6 kN m)')
    g.add_argument('--seed', type=count(0), default=1,
                   help='random seed of the cases (default 1)')
    g.add_argument('--workers', type=count(0, 1024), default=0, metavar='W',
                   help='run on a dask LocalCluster of W worker processes on loopback '
                   '(default 0: in this process)')
    g.add_argument('--scheduler', default=None, metavar='ADDR',
                   help='run on a running dask scheduler (e.g. tcp://10.0.0.1:8786)')
    g.add_argument('--vehicle', action='store_true',
                   help='whole-vehicle cases (4 SDBMs, sensors, estimator) instead of one SDBM')
    g.add_argument('--chunk', type=count(0), default=0, metavar='C',
                   help='cases per task (default: about 4 tasks per worker, at most 50)')
    g.add_argument('--engine', choices=('auto', 'python', 'scalar'), default='auto',
                   help='one-SDBM cases: auto = the batch engine compiled with numba when it '
                   'is installed, python = its Python functions, scalar = the offline loop one '
                   'case after the other (all give the same table)')
    g.add_argument('--format', choices=('parquet', 'csv'), default='parquet',
                   help='the result table (default parquet)')
    g.add_argument('--params', default=None, metavar='FILE',
                   help='node parameter YAML on top of config/sdbm.yaml (the shipped '
                   'controller by default)')


def add_replay_parser(sub) -> None:
    """Add ``sdbm sweep replay``."""
    r = sub.add_parser(
        'replay', help='run one Monte Carlo case through the ROS graph and record it',
        description='Run case K of a Monte Carlo result through the ROS graph (simulated time, '
        'composed) and record it, so that `sdbm bag check` and `bag plot` show it. Exit codes: '
        '0 recorded and the check agrees with the Monte Carlo, 1 it does not, 2 bad input.')
    r.add_argument('result', metavar='DIR', help='the Monte Carlo output folder')
    r.add_argument('--case', type=count(0), required=True, metavar='K')
    r.add_argument('--record', required=True, metavar='BAG', help='the bag folder to write')
    r.add_argument('--real-time-factor', type=number(0.0), default=1.0, metavar='F',
                   help='simulated s per wall s (default 1; faster, and the recorder of a machine '
                   'with few cores may lose samples: measured on 2 cores, 47 %% lost at 0 = as '
                   'fast as it goes)')
    r.set_defaults(func=cmd_replay)


def _box(args):
    from dataclasses import replace

    from ..core.config import load_yaml
    from ..core.montecarlo import Box

    if args.box is None:
        box = Box.from_mapping({}, where='the default box')
    else:
        box = Box.from_mapping(load_yaml(args.box) or {}, where=str(args.box))
    return replace(box, vehicle=box.vehicle or args.vehicle)


def _run_chunk(cases, box, setup, sensors, estimator, crit, engine='auto'):
    """Run a chunk of cases (a dask task, or in this process): the batch engine's lanes."""
    from ..core.montecarlo import run_cases

    return run_cases(cases, box, setup, crit, sensors, estimator, engine=engine)


def _engine_name(engine: str, box) -> str:
    """Say what ran the cases."""
    from ..core import batch

    if box.vehicle or engine == 'scalar':
        return 'the scalar offline loop'
    if engine == 'auto' and batch.available():
        return 'the batch engine, compiled (numba)'
    return 'the batch engine as Python (no numba)'


def cmd_montecarlo(args) -> int:
    from ..bag.check import Criteria
    from ..core.montecarlo import case, summarise
    from .vehicle_study import _setup, param_files

    n = args.n
    if args.workers and args.scheduler:
        raise ConfigError('give --workers (a LocalCluster here) or --scheduler, not both')
    if args.format == 'parquet':  # before the run, not after it
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ConfigError('--format parquet needs pyarrow (pip install pyarrow); '
                              '--format csv needs nothing') from None
    box = _box(args)
    files = param_files(args.params)
    setup, sensors, estimator = _setup(files)
    crit = Criteria.from_file(args.criteria) if args.criteria else Criteria()
    out = Path(args.out or 'out/montecarlo')
    out.mkdir(parents=True, exist_ok=True)
    cases = [case(box, args.seed, k) for k in range(n)]
    workers = args.workers or (0 if args.scheduler is None else None)
    size = args.chunk or max(1, min(50, math.ceil(n / (4 * max(workers or 2, 1)))))
    chunks = [cases[i:i + size] for i in range(0, n, size)]
    t0 = time.monotonic()
    rows: list[dict] = []
    where = 'this process (no dask)'
    bar = _Bar(n)
    if args.workers or args.scheduler:
        try:
            from dask.distributed import as_completed, Client, LocalCluster
        except ImportError:
            raise ConfigError('--workers and --scheduler need dask.distributed: pip install '
                              "'dask[distributed]' (or the package's 'sweep' extra)") from None

        cluster = None
        if args.scheduler:
            try:
                client = Client(args.scheduler, timeout='20s')
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f'--scheduler: cannot reach {args.scheduler} ({exc})') from None
            where = f'the dask scheduler {args.scheduler}'
        else:
            # loopback only: the workers and the scheduler listen on 127.0.0.1, no dashboard
            cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                   processes=True, host='127.0.0.1', dashboard_address=None,
                                   silence_logs=40)
            client = Client(cluster)
            where = f'a dask LocalCluster of {args.workers} workers on loopback'
        try:
            parts = [setup, sensors, estimator, crit, box]
            s_setup, s_sens, s_est, s_crit, s_box = client.scatter(parts, broadcast=True)
            futs = [client.submit(_run_chunk, ch, s_box, s_setup, s_sens, s_est, s_crit,
                                  args.engine, pure=False) for ch in chunks]
            for fut in as_completed(futs):
                res = fut.result()
                rows.extend(res)
                bar.add(len(res))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        for ch in chunks:
            res = _run_chunk(ch, box, setup, sensors, estimator, crit, args.engine)
            rows.extend(res)
            bar.add(len(res))
    bar.close()
    wall = time.monotonic() - t0
    rows.sort(key=lambda r: r['case'])
    table = _write_table(rows, out, args.format)
    summary = summarise(rows)
    summary.update({
        'seed': args.seed, 'box': box.as_dict(), 'ran_on': where, 'wall_s': round(wall, 2),
        'cases_per_s': round(n / wall, 2) if wall > 0 else None,
        'engine': _engine_name(args.engine, box),
        'parameters': [str(f) for f in files], 'table': table.name,
    })
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))
    _figure(rows, summary, out / 'montecarlo.png')
    _print(summary, out)
    return 0 if summary['passed'] else 1


class _Bar:
    """Progress with an ETA on stderr (a line per tenth when not a terminal)."""

    def __init__(self, total: int):
        self.total, self.done, self.t0 = total, 0, time.monotonic()
        self.tty = sys.stderr.isatty()
        self.next = 0.0

    def add(self, k: int) -> None:
        self.done += k
        el = time.monotonic() - self.t0
        eta = el / self.done * (self.total - self.done)
        frac = self.done / self.total
        width = 30
        line = (f'montecarlo [{"#" * int(frac * width):<{width}}] {self.done}/{self.total} '
                f'{el:.0f} s, ETA {eta:.0f} s')
        if self.tty:
            sys.stderr.write('\r\033[K' + line)
        elif frac >= self.next or self.done == self.total:
            sys.stderr.write(line + '\n')
            self.next = frac + 0.1
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty:
            sys.stderr.write('\n')


def _write_table(rows, out: Path, fmt: str) -> Path:
    from ..core.montecarlo import FIGURE_COLUMNS, PARAM_COLUMNS

    cols = [*PARAM_COLUMNS, *FIGURE_COLUMNS]
    if fmt == 'parquet':
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ConfigError('--format parquet needs pyarrow (pip install pyarrow); '
                              '--format csv needs nothing') from None

        path = out / 'runs.parquet'
        pq.write_table(pa.table({c: [r[c] for r in rows] for c in cols}), path)
        return path
    import csv

    path = out / 'runs.csv'
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow(['' if r[c] is None else r[c] for c in cols])
    return path


def read_table(folder: Path) -> list[dict]:
    """Read a Monte Carlo result table back (parquet or csv), one dict per case."""
    from ..core.montecarlo import FIGURE_COLUMNS, PARAM_COLUMNS

    if (folder / 'runs.parquet').exists():
        import pyarrow.parquet as pq

        return pq.read_table(folder / 'runs.parquet').to_pylist()
    path = folder / 'runs.csv'
    if not path.exists():
        raise ConfigError(f'{folder}: no runs.parquet or runs.csv (not a Monte Carlo result)')
    import csv

    def conv(k, v):
        if k == 'kind':
            return v
        if v == '':
            return None
        if v in ('True', 'False'):
            return v == 'True'
        x = float(v)
        return int(x) if k in ('case', 'lockups', 'runaway_skids', 'release_lockouts') else x

    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    cols = (*PARAM_COLUMNS, *FIGURE_COLUMNS)
    return [{k: conv(k, r[k]) for k in cols} for r in rows]


def _print(summary: dict, out: Path) -> None:
    print(f'{summary["cases"]} cases ({summary["braking"]} braking, {summary["driving"]} driving) '
          f'on {summary["ran_on"]}, {summary["engine"]}: {summary["wall_s"]:.1f} s, '
          f'{summary["cases_per_s"]} cases/s')
    for v in summary['verdicts']:
        val = v['value']
        txt = '-' if val is None else (f'{val:.4g}' if isinstance(val, float) else str(val))
        print(f'  [{"ok" if v["passed"] else "FAIL"}] {v["criterion"]}: {txt}')
    for name, w in summary['worst'].items():
        if w is not None and name != 'lockups':
            p = w['parameters']
            print(f'  worst {name}: {w["value"]:.4g} (case {w["case"]}: {p["kind"]}, '
                  f'mu0 {p["mu0"]:.3f}, A {p["A"]:.2f}, B {p["B"]:.2f}, v0 {p["v0"]:.1f} m/s, '
                  f'demand {p["brake_demand" if p["kind"] == "braking" else "drive_demand"]:.0f}'
                  ' N m)')
    print(f'wrote {out / summary["table"]}, {out / "summary.json"}, {out / "montecarlo.png"}')
    print('PASSED' if summary['passed'] else 'FAILED')


def _figure(rows, summary, path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(12, 9))
    br = [r for r in rows if r['kind'] == 'braking']
    dr = [r for r in rows if r['kind'] == 'driving']
    panels = [
        (ax[0, 0], br, 'utilisation', 'adhesion utilisation (ideal stop / stop)', 'viridis',
         False),
        (ax[0, 1], br, 'slide_p95_error', 'slide protection p95 |s - s_R| [-]', 'magma_r', True),
        (ax[1, 0], dr, 'traction_share', 'traction force / rail peak in skid protection [-]',
         'viridis', False),
        (ax[1, 1], dr, 'skid_p95_error', 'skid protection p95 |v_s - v_s,R| [m/s]', 'magma_r',
         True),
    ]
    for a, rs, key, title, cmap, high in panels:
        rs = [r for r in rs if r[key] is not None]
        a.set_title(title, fontsize=10)
        a.set_xlabel('rail mu0 [-]')
        a.set_ylabel('initial speed [km/h]')
        a.grid(alpha=0.3)
        if not rs:
            a.text(0.5, 0.5, 'no case', ha='center', transform=a.transAxes)
            continue
        x = np.array([r['mu0'] for r in rs])
        y = np.array([r['v0'] for r in rs]) * 3.6
        z = np.array([r[key] for r in rs])
        sc = a.scatter(x, y, c=z, s=10, cmap=cmap)
        fig.colorbar(sc, ax=a)
        order = np.argsort(z)
        worst = order[-3:] if high else order[:3]
        a.scatter(x[worst], y[worst], s=120, facecolors='none', edgecolors='r', lw=1.5,
                  label='worst 3')
        mid = 0.5 * (x.min() + x.max())
        # labels towards the inside, clear of the colour bar, stacked so that the worst cases
        # of one corner do not write over each other, on a white ground over the dots
        low = y < 0.5 * (y.min() + y.max())  # above a low case, below a high one
        for k, j in enumerate(sorted(worst, key=lambda i: y[i] if low[i] else -y[i])):
            right = x[j] > mid
            a.annotate(f'case {rs[j]["case"]}: {z[j]:.3g}', (x[j], y[j]), fontsize=7,
                       xytext=(-8 if right else 8, (6 + 12 * k) * (1 if low[j] else -1)),
                       textcoords='offset points',
                       color='r', ha='right' if right else 'left',
                       bbox={'boxstyle': 'round,pad=0.15', 'fc': 'white', 'ec': 'none',
                             'alpha': 0.85},
                       arrowprops={'arrowstyle': '-', 'color': 'r', 'lw': 0.6})
        locked = [r for r in rs if r['lockups'] or r['runaway_skids']]
        if locked:
            a.scatter([r['mu0'] for r in locked], [r['v0'] * 3.6 for r in locked], marker='x',
                      c='r', s=40, label='lock-up / runaway skid')
        a.legend(fontsize=7, loc='best')
    fig.suptitle(f'Monte Carlo: {summary["cases"]} cases, seed {summary["seed"]}, '
                 f'{"PASSED" if summary["passed"] else "FAILED"} '
                 f'(lock-ups {summary["lockups"]}, runaway skids {summary["runaway_skids"]})',
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cmd_replay(args) -> int:
    import yaml

    from ..core.config import load_yaml
    from ..core.montecarlo import Box, scenario_mapping

    folder = Path(args.result)
    spath = folder / 'summary.json'
    if not spath.exists():
        raise ConfigError(f'{folder}: no summary.json (not a Monte Carlo result)')
    try:
        summary = json.loads(spath.read_text())
        box = Box.from_mapping(summary['box'], where=f'{spath}: box')
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f'{spath}: not a Monte Carlo summary ({exc})') from None
    rows = {r['case']: r for r in read_table(folder)}
    if args.case not in rows:
        raise ConfigError(f'--case: no case {args.case} in {folder} (cases 0 to {len(rows) - 1})')
    c = rows[args.case]
    bag = Path(args.record)
    if bag.exists():
        raise ConfigError(f'--record: {bag} exists (a bag is never overwritten)')
    work = bag.parent / f'{bag.name}_case'
    work.mkdir(parents=True, exist_ok=True)
    sc = work / 'scenario.yaml'
    sc.write_text(yaml.safe_dump(scenario_mapping(c, box), sort_keys=False))
    params: dict = {}
    for f in summary.get('parameters', [])[1:]:  # the user's files on top of config/sdbm.yaml
        params.update(load_yaml(f) or {})
    for node, key in (('brake', 'brake_tau'), ('drive', 'drive_tau')):
        sec = params.setdefault(f'/**/{node}', {}).setdefault('ros__parameters', {})
        sec['tau'] = float(c[key])
    if box.vehicle:
        sec = params.setdefault('/vehicle/vehicle', {}).setdefault('ros__parameters', {})
        sec['sensors.encoder.noise'] = float(c['encoder_noise'])
        sec['sensors.seed'] = int(c['case']) + 1
    pfile = work / 'params.yaml'
    pfile.write_text(yaml.safe_dump(params, sort_keys=False))
    cmd = [sys.executable, '-m', 'sdbm_ros.tools.cli', 'launch', '--scenario', str(sc),
           '--params', str(pfile), '--composed', '--record', str(bag), '--quiet',
           '--real-time-factor', str(args.real_time_factor)]
    if box.vehicle:
        cmd.append('--vehicle')
    print(f'case {c["case"]}: {c["kind"]}, mu0 {c["mu0"]:.3f}, A {c["A"]:.2f}, B {c["B"]:.2f}, '
          f'v0 {c["v0"]:.1f} m/s; running it through the ROS graph (simulated time)', flush=True)
    r = subprocess.run(cmd)
    if r.returncode != 0:
        print(f'sdbm sweep replay: the launch failed (exit {r.returncode})', file=sys.stderr)
        return 1
    chk = subprocess.run([sys.executable, '-m', 'sdbm_ros.tools.cli', 'bag', 'check', str(bag),
                          '--json'], capture_output=True, text=True)
    try:
        rep = json.loads(chk.stdout)
    except ValueError:
        print(chk.stderr.strip() or 'sdbm sweep replay: bag check gave no report', file=sys.stderr)
        return 1
    locks = sum(len(s['lockups']) for s in rep['sdbms'])
    skids = sum(len(s['runaway_skids']) for s in rep['sdbms'])
    stop = (rep['sdbms'][0].get('stopping') or {}).get('distance_m')
    agree = locks == c['lockups'] and skids == c['runaway_skids']
    # the graph in simulated time computes what the offline loop does (bit for bit for one
    # SDBM): the stop agrees to a sample's travel
    if c['stop_m'] is not None or stop is not None:
        agree = agree and stop is not None and c['stop_m'] is not None and abs(
            stop - c['stop_m']) <= 0.01 * c['v0']
    txt = '-' if stop is None else f'{stop:.2f} m'
    mc = '-' if c['stop_m'] is None else f'{c["stop_m"]:.2f} m'
    print(f'recorded {bag}: bag check: lock-ups {locks}, runaway skids {skids}, stop {txt}; the '
          f'Monte Carlo: {c["lockups"]}, {c["runaway_skids"]}, {mc}: '
          f'{"agree" if agree else "DISAGREE"}')
    failed = [v['criterion'] for s in rep['sdbms'] for v in s['verdicts'] if not v['passed']]
    print(f'bag check: {"PASSED" if not failed else "FAILED: " + "; ".join(sorted(set(failed)))}')
    print(f'look at it: sdbm bag check {bag}; sdbm bag plot {bag}')
    return 0 if agree else 1
