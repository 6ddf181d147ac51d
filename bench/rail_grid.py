"""
A grid of rails that are not shipped: whole-vehicle stops with the estimator, worst cases first.

mu0 0.03/0.05/0.08/0.12 x (A, B) at the box's four corners and its centre x 40/100/160 km/h x
gradients -20/0/+20 per mille, 6 kN m per SDBM, 4 SDBMs (the acceptance programme's vehicle,
:mod:`sdbm_ros.tools.acceptance`), the shipped sensors (``--noise`` overrides the encoder's).
180 runs in two processes: about 10 minutes on an idle 2-core machine, more on a loaded
one.  The grid is this package's.

    python bench/rail_grid.py [--noise RAD_S] [--mu0 0.03 0.05] [--v-kmh 160]
                              [--out out/bench/rail_grid.json]

``--mu0`` and ``--v-kmh`` run a part of the grid.  The table is written after every run (an
interrupted grid keeps what it ran, and says so).
"""

import argparse
from dataclasses import replace
import itertools
import json
from multiprocessing import Pool
from pathlib import Path
import sys
import tempfile
import time

MU0 = (0.03, 0.05, 0.08, 0.12)
AB = ((0.1, 0.15), (0.1, 1.2), (0.7, 0.15), (0.7, 1.2), (0.3, 0.8))
V_KMH = (40.0, 100.0, 160.0)
GRADIENTS = (-20.0, 0.0, 20.0)
DEMAND = 6000.0


def one(args):
    """Run one rail of the grid; return its figures."""
    from sdbm_ros.core.closed_loop import simulate_vehicle
    from sdbm_ros.tools import acceptance
    from sdbm_ros.tools.vehicle_study import _setup, measures, param_files

    mu0, (a, b), v, g, noise, tmp = args
    setup, sensors, estimator = _setup(param_files(None))
    if noise is not None:
        sensors = replace(sensors, encoder=replace(sensors.encoder, noise=noise))
    name = f'mu0_{mu0}_A_{a}_B_{b}_{v:.0f}kmh_{g:+.0f}permille'
    seg = [{'from': 0.0, 'condition': {'mu0': mu0, 'A': a, 'B': b}, 'gradient': g}]
    sc = acceptance._scenario(name, v, DEMAND, seg, Path(tmp))
    trs = simulate_vehicle(setup, sc, setup.vehicle.n, sensors=sensors, estimator=estimator)
    m = measures(sc, trs, setup)
    return {
        'run': name, 'mu0': mu0, 'A': a, 'B': b, 'v0_kmh': v, 'gradient': g,
        'lockups': m['lockups'], 'release_lockouts': m['release_lockouts'],
        'utilisation': m['utilisation'], 'ideal_m': m['ideal_m'],
        'p99_step_Nm': m['brake_ref_step_p99_Nm'],
        'mode_changes': m['mode_changes_max'], 'estimator_max_error_mps':
        m['estimator_max_error_mps'],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--noise', type=float, default=None, help='encoder noise [rad/s]')
    ap.add_argument('--mu0', type=float, nargs='+', default=MU0, help='only these mu0')
    ap.add_argument('--v-kmh', type=float, nargs='+', default=V_KMH,
                    help='only these initial speeds [km/h]')
    ap.add_argument('--out', default='out/bench/rail_grid.json')
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        grid = [(m, ab, v, g, args.noise, tmp)
                for m, ab, v, g in itertools.product(args.mu0, AB, args.v_kmh, GRADIENTS)]
        rows = []
        t0 = time.monotonic()
        with Pool(2) as pool:  # in order, with progress and an ETA on stderr
            for k, row in enumerate(pool.imap(one, grid, chunksize=1), 1):
                rows.append(row)
                out.write_text(json.dumps({'complete': k == len(grid), 'of': len(grid),
                                           'rows': rows}, indent=1))
                el = time.monotonic() - t0
                print(f'rail grid: {k}/{len(grid)} runs, {el / 60:.1f} min, about '
                      f'{el / k * (len(grid) - k) / 60:.0f} min to go', file=sys.stderr,
                      flush=True)
    locked = [r for r in rows if r['lockups']]
    done = sorted((r for r in rows if r['utilisation'] is not None),
                  key=lambda r: r['utilisation'])
    no_ideal = [r for r in rows if r['ideal_m'] is None]
    missed = [r for r in rows if r['utilisation'] is None and r['ideal_m'] is not None]
    print(f'{len(rows)} runs: {len(locked)} with lock-ups '
          f'({sum(r["lockups"] for r in locked)} wheels), '
          f'{len(no_ideal)} on rails that cannot stop the train (no ideal stop), '
          f'{len(missed)} not stopped within 400 s although the rail could stop it')
    for r in missed:
        print(f'  not stopped: {r["run"]} (ideal stop {r["ideal_m"]:.0f} m)')
    for r in locked:
        print(f'  locked: {r["run"]} ({r["lockups"]} wheels, estimator error '
              f'{r["estimator_max_error_mps"]:.2f} m/s)')
    if done:
        u = [r['utilisation'] for r in done]
        print(f'adhesion utilisation of the stopped runs: worst {u[0]:.3f} ({done[0]["run"]}), '
              f'median {u[len(u) // 2]:.3f}')
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
