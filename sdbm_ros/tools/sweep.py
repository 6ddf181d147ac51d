"""
``sdbm sweep``: the offline closed loop over many rail conditions.

Each run is checked like a recorded bag.

Runs the core's closed loop (the same code as the nodes, see
``sdbm_ros.core.closed_loop``) for a scenario on every rail condition asked
for: named sets, YAML files, or the (mu0, A, B) corners of a parameter box.
Every run is written as a bag of the topic interface (with ``--out``) and
judged by the same checks as ``sdbm bag check``.  Exit code 1 if any run
fails a criterion.
"""

from __future__ import annotations

from dataclasses import replace
import itertools
import json
from pathlib import Path
import tempfile

from ..core.config import config_path, load_yaml, resolve_creep
from ..core.creep import PolachParams


def add_parser(sub) -> None:
    p = sub.add_parser(
        'sweep',
        help='offline closed-loop runs over rail conditions, each checked; --n N: a Monte '
        'Carlo on dask',
        description="Run a scenario with the offline closed loop (the nodes' core code) on "
        'several rail conditions and check every run like a recorded bag; with --n N, a Monte '
        'Carlo of N random cases over a box (in this process, on a dask LocalCluster or on a '
        'dask scheduler), and `sdbm sweep replay` runs one of its cases through the ROS graph. '
        'Exit codes: 0 every run passes, 1 a run (or a Monte Carlo target) fails, 2 bad input.',
    )
    p.add_argument('--scenario', default='fig6', help='scenario name or file (default fig6)')
    p.add_argument(
        '--set',
        dest='sets',
        action='append',
        default=[],
        metavar='NAME|FILE',
        help='rail condition (repeatable); default: the (mu0, A, B) corners of --box',
    )
    p.add_argument(
        '--box', default=None, help='parameter box YAML (default config/box_slippery.yaml)'
    )
    p.add_argument(
        '--config',
        default=None,
        help='design config for the node parameters (default config/design.yaml)',
    )
    p.add_argument('--criteria', default=None, help='criteria YAML for the checks')
    p.add_argument(
        '--out', default=None, metavar='DIR', help='keep every run as a bag in DIR/<condition>'
    )
    p.add_argument('--json', action='store_true')
    from . import montecarlo

    montecarlo.add_arguments(p)
    sub2 = p.add_subparsers(dest='sweep_command', metavar='{replay}')
    montecarlo.add_replay_parser(sub2)
    p.set_defaults(func=cmd_sweep)


def _conditions(args) -> dict[str, PolachParams]:
    if args.sets:
        out = {}
        for spec in args.sets:
            out.update(resolve_creep(spec))
        return out
    from ..core.linear import ParameterBox

    box_file = args.box or config_path('box_slippery.yaml')
    box = ParameterBox.from_mapping(load_yaml(box_file), where=str(box_file))
    return {
        f'mu0={m:g},A={a:g},B={b:g}': PolachParams(mu0=m, A=a, B=b)
        for m, a, b in itertools.product(box.mu0, box.A, box.B)
    }


def cmd_sweep(args) -> int:
    if args.n is not None:
        from .montecarlo import cmd_montecarlo

        return cmd_montecarlo(args)
    from ..bag.check import check_bag, Criteria
    from ..bag.from_trace import setup_parameters, trace_to_bag
    from ..bag.reader import read_bag
    from ..core.closed_loop import simulate_scenario
    from ..core.design import load_design_config
    from ..core.scenario import load_scenario

    sc = load_scenario(args.scenario)
    _, setup, _ = load_design_config(args.config or config_path('design.yaml'))
    crit = Criteria.from_file(args.criteria) if args.criteria else Criteria()
    conds = _conditions(args)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix='sdbm_sweep_'))
    rows = []
    from .progress import Progress

    prog = Progress(len(conds), 'sweep')
    for name, cp in conds.items():
        prog.step(name)
        tr = simulate_scenario(setup, replace(sc, creep=cp))
        safe = ''.join(c if c.isalnum() or c in '=.,_-' else '_' for c in name)
        bag = trace_to_bag(tr, root / safe, R=setup.vehicle.R,
                           params=setup_parameters(setup, cp, scenario=sc.name))
        rep = check_bag(read_bag(bag), crit)['sdbms'][
            0
        ]  # rail condition and references: as recorded
        failed = [v['criterion'] for v in rep['verdicts'] if not v['passed']]
        sp, kp, st = rep['slide_protection'], rep['skid_protection'], rep['stopping'] or {}
        rows.append(
            {
                'condition': name,
                'creep': cp.as_dict(),
                'passed': not failed,
                'failed': failed,
                'lockups': len(rep['lockups']),
                'slide_mean_s': sp['mean_s'] if sp else None,
                'skid_mean_v_s': kp['mean_v_s'] if kp else None,
                'stop_time_s': st.get('time_s'),
                'stop_distance_m': st.get('distance_m'),
                'adhesion_utilisation': (rep['adhesion_utilisation'] or {}).get('mean'),
                'bag': str(bag),
            }
        )
    if args.json:
        print(json.dumps({'scenario': sc.name, 'runs': rows}, indent=2))
    else:
        prog.__exit__(None, None, None)
        kept = (
            f'the bags are in {root}'
            if args.out
            else 'the bags are not kept: --out DIR keeps them'
        )
        print(
            f'scenario {sc.name}: {len(rows)} rail conditions (offline closed loop, each checked '
            f'as a bag; {kept})'
        )
        print(
            f'{"condition":<28} {"lock":>4} {"s slide":>7} {"v_s skid":>8} {"stop":>7} '
            f'{"stop":>7} {"adh.":>5}  result'
        )
        print(f'{"":<28} {"[-]":>4} {"[-]":>7} {"[m/s]":>8} {"[s]":>7} {"[m]":>7} {"util.":>5}')
        f = lambda x, p: '-' if x is None else f'{x:.{p}f}'  # noqa: E731
        for r in rows:
            print(
                f'{r["condition"]:<28} {r["lockups"]:>4} {f(r["slide_mean_s"], 3):>7} '
                f'{f(r["skid_mean_v_s"], 2):>8} '
                f'{f(r["stop_time_s"], 1):>7} {f(r["stop_distance_m"], 1):>7} '
                f'{f(r["adhesion_utilisation"], 2):>5}  '
                + ('PASS' if r['passed'] else 'FAIL: ' + '; '.join(r['failed']))
            )
    if not args.out:
        import shutil

        shutil.rmtree(root, ignore_errors=True)
    return 0 if all(r['passed'] for r in rows) else 1
