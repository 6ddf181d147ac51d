"""
``sdbm compare``: controller configurations side by side on scenarios, measured.

For every design config (the nodes' parameter files, the box, the loop
delay: see config/design.yaml) and every scenario, the offline closed loop
(bit-identical to a simulated-time graph run) is written as a bag with the
run's parameters and judged by ``sdbm bag check``; the design check gives
the worst-case margins of both loops.  The README's table of the paper's
controller against the shipped one is this command's output (a markdown table).
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
import tempfile

import numpy as np

DEFAULT_CONFIGS = ('design.yaml', 'design_paper.yaml')
DEFAULT_SCENARIOS = None  # every shipped scenario and track (core.scenario.shipped_scenarios)


def add_parser(sub) -> None:
    p = sub.add_parser(
        'compare',
        help='controller configurations side by side on scenarios (offline, checked)',
        description='Run scenarios with the offline closed loop for several design configs, '
        'check every run like a recorded bag and print the figures side by side.',
    )
    p.add_argument(
        '--config',
        action='append',
        default=[],
        metavar='FILE',
        help='design config (repeatable); '
        'default: config/design.yaml and config/design_paper.yaml',
    )
    p.add_argument(
        '--scenario',
        action='append',
        default=[],
        metavar='NAME|FILE',
        help='scenario (repeatable); default: every shipped scenario and track',
    )
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_compare)


def _low_speed_error(tr, p, hi: float = 2.0) -> float | None:
    """Mean s - s_R in slide protection between the cut-off speed and ``hi`` m/s."""
    sel = (tr.mode == 'slide_protection') & (tr.v > p.v_cutoff) & (tr.v <= hi)
    return float(np.mean(tr.s[sel] - tr.s_ref[sel])) if sel.sum() >= 20 else None


def run_one(setup, sc, root: Path) -> dict:
    from ..bag.check import check_bag, Criteria
    from ..bag.from_trace import setup_parameters, trace_to_bag
    from ..bag.reader import read_bag
    from ..core.closed_loop import simulate_scenario

    tr = simulate_scenario(setup, sc)
    bag = trace_to_bag(
        tr,
        root,
        R=setup.vehicle.R,
        params=setup_parameters(setup, sc.creep, sc.track, sc.wheel_position(1), scenario=sc.name),
    )
    rep = check_bag(read_bag(bag), Criteria())['sdbms'][0]
    sp, kp, st = rep['slide_protection'], rep['skid_protection'], rep['stopping'] or {}
    return {
        'slide_mean_error': sp['mean_error'] if sp else None,
        'slide_low_speed_error': _low_speed_error(tr, setup.controller),
        'skid_mean_error_mps': kp['mean_error'] if kp else None,
        'share_s_above_0p1': rep['uic_share_s_above_0p1']['all_braking'],
        'stop_time_s': st.get('time_s'),
        'stop_distance_m': st.get('distance_m'),
        'ideal_distance_m': st.get('ideal_distance_m'),
        'adhesion_utilisation': rep['adhesion_utilisation']['mean'],
        'lockups': len(rep['lockups']),
        'passed': all(v['passed'] for v in rep['verdicts']),
        'failed': [v['criterion'] for v in rep['verdicts'] if not v['passed']],
    }


def compare(configs, scenarios) -> dict:
    from .progress import Progress
    from ..core.config import config_path
    from ..core.design import load_design_config, verify_loop
    from ..core.scenario import load_scenario

    out = {'configs': []}
    scs = [load_scenario(s) for s in scenarios]
    paths = [Path(c) if Path(c).exists() or '/' in str(c) else config_path(c) for c in configs]
    loaded = [load_design_config(p) for p in paths]  # every file checked before the long work
    with (
        tempfile.TemporaryDirectory(prefix='sdbm_compare_') as tmp,
        Progress(len(paths) * (2 + len(scs)), 'compare') as prog,
    ):
        for i, (path, (spec, setup, _)) in enumerate(zip(paths, loaded)):
            margins = {}
            for kind in ('wsp', 'wkp'):
                prog.step(f'{path.stem}: design check of the {kind.upper()} loop')
                rep = verify_loop(kind, spec)
                s = rep.summary(spec.req)
                w = s['worst_case']
                margins[kind] = {
                    'passed': rep.passed,
                    'phase_margin_deg': s['min_phase_margin_deg'],
                    'gain_margin_db': [w.get('gain_margin_up_db'), w.get('gain_margin_down_db')],
                    'controller': s['controller'],
                }
            runs = {}
            for sc in scs:
                prog.step(f'{path.stem}: {sc.name}')
                runs[sc.name] = run_one(setup, sc, Path(tmp) / f'{i}_{sc.name}')
            out['configs'].append({'config': str(path), 'margins': margins, 'runs': runs})
    return out


def _f(x, fmt: str, none: str = '-') -> str:
    return none if x is None else format(x, fmt)


def markdown(res: dict) -> str:
    names = [Path(c['config']).stem for c in res['configs']]
    scen = list(res['configs'][0]['runs'])
    rows = ['| figure | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]

    def row(label, get):
        cells = (
            get(c).replace('|', '\\|') for c in res['configs']
        )  # a criterion's |x| inside a cell
        rows.append(f'| {label} | ' + ' | '.join(cells) + ' |')

    def loop_text(m):
        c = m['controller']
        sched = f', K_R x v/{c["v_ref"]:g}' if c['schedule'] == 'speed' else ', fixed'
        return f'K_R {c["K_R"]:g}{sched}, T_V {c["T_V"]:g} s, T {c["T"]:g} s, T_I {c["T_I"]:g} s'

    row('WSP (creepage) loop', lambda c: loop_text(c['margins']['wsp']))
    row('WKP (creep velocity) loop', lambda c: loop_text(c['margins']['wkp']))
    for kind, name in (('wsp', 'WSP'), ('wkp', 'WKP')):
        row(
            f'{name} worst-case phase margin [deg] / gain margin up, down [dB]',
            lambda c, k=kind: (
                f'{_f(c["margins"][k]["phase_margin_deg"], ".1f")} / '
                f'+{_f(c["margins"][k]["gain_margin_db"][0], ".1f")}, '
                f'-{_f(c["margins"][k]["gain_margin_db"][1], ".1f")}'
                + ('' if c['margins'][k]['passed'] else ' FAIL')
            ),
        )
    for s in scen:

        def get(key, fmt, none='-', s=s):
            return lambda c: _f(c['runs'][s][key], fmt, none)

        row(f'{s}: slide protection mean s - s_R (above cut-off)', get('slide_mean_error', '+.4f'))
        row(
            f'{s}: ... between 3 km/h and 2 m/s',
            get('slide_low_speed_error', '+.4f', 'not limiting'),
        )
        row(
            f'{s}: skid protection mean v_s - v_s,R [m/s]',
            get('skid_mean_error_mps', '+.3f', 'not active'),
        )
        row(f'{s}: share of braking above cut-off with s > 0.1', get('share_s_above_0p1', '.1%'))
        row(
            f'{s}: adhesion utilisation (mean f_x / min(peak, demand) in slide protection)',
            get('adhesion_utilisation', '.3f', 'not limiting'),
        )
        row(
            f'{s}: stopping time [s] / distance [m]',
            lambda c, s=s: (
                f'{_f(c["runs"][s]["stop_time_s"], ".2f")} / '
                f'{_f(c["runs"][s]["stop_distance_m"], ".1f")}'
                + (
                    f' (ideal {c["runs"][s]["ideal_distance_m"]:.1f})'
                    if c['runs'][s].get('ideal_distance_m') is not None
                    else ''
                )
            ),
        )
        row(
            f'{s}: lock-ups / `bag check`',
            lambda c, s=s: (
                f'{c["runs"][s]["lockups"]} / '
                + (
                    'pass'
                    if c['runs'][s]['passed']
                    else 'FAIL: ' + '; '.join(c['runs'][s]['failed'])
                )
            ),
        )
    return '\n'.join(rows)


def cmd_compare(args) -> int:
    from ..core.scenario import shipped_scenarios

    res = compare(args.config or list(DEFAULT_CONFIGS), args.scenario or shipped_scenarios())
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(markdown(res))
    failed = [
        f'{Path(c["config"]).stem}: {what}'
        for c in res['configs']
        for what in [f'{k} design check' for k, m in c['margins'].items() if not m['passed']]
        + [s for s, r in c['runs'].items() if not r['passed']]
    ]
    if failed:
        print(f'sdbm compare: {len(failed)} failed: {", ".join(failed)}', file=sys.stderr)
        return 1
    return 0
