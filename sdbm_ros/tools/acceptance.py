"""
``sdbm acceptance [--out DIR]``: a WSP acceptance programme, judged and written up as a report.

A fixed programme of whole-vehicle stops in the manner of the low-adhesion test programmes of
EN 15595 ("Railway applications - Braking - Wheel slide protection") and UIC 541-05 ("Brakes -
Specifications for the construction of various brake parts - Wheel Slide Protection device
(WSP)"): low adhesion, extremely low adhesion, a sudden change of adhesion and its recovery, at
the speeds those programmes use (100 km/h to 160 km/h; 200 km/h trains are not modelled here).
The rail conditions are Polach sets of this package (``config/creep_sets.yaml``: leaves,
mu0 = 0.08; oil, 0.05) and two of its own below them (mu0 = 0.03: a rail that carries about
a tenth of the demand).  The standards' own adhesion levels are reached on a test track by
spraying a soap solution; they are given as the adhesion the train achieves, not as a friction
model, so the sets here are this package's choice, as are the pass limits below.

Every run is the offline whole-vehicle loop (:func:`sdbm_ros.core.closed_loop.simulate_vehicle`,
what ``sdbm launch --vehicle`` computes in simulated time) with the shipped sensors and the
estimator (the controllers see the measured speeds).  Pass limits (this package's numbers):

* no lock-up (a wheel with omega < 0.5 rad/s or s > 0.9 above the cut-off speed);
* adhesion utilisation >= 0.85: the ideal stop (every wheel at the creep-force peak of the rail
  under it) over the actual stop, the figure commonly quoted for the UIC 541-05 low-adhesion
  test; the target of the package is 0.9;
* no release lockout (the safety timer catches a failed WSP, not a slippery rail);
* command activity: the brake reference's p99 step from one sample to the next in slide
  protection <= 200 N m, and at most 12 mode changes per wheel.

Writes ``report.md`` (the table of runs with the verdicts and a figure per run: speed in km/h,
creepage, deceleration, brake torque and reference and the rail's mu0 under each wheel, all
against distance) and ``acceptance.json``; exit 0 if every run passes, 1 if one fails.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

LIMITS = {
    'min_utilisation': 0.85,
    'max_step_p99_Nm': 200.0,
    'max_mode_changes': 12,
}

#: the programme: name, what it tests, initial speed [km/h], demand per SDBM [N m], track
PROGRAMME = (
    ('low_adhesion_160', 'low adhesion (leaves) for the whole stop', 160.0, 4000.0,
     [{'from': 0.0, 'condition': 'leaves'}]),
    ('low_adhesion_100', 'low adhesion (leaves) for the whole stop', 100.0, 4000.0,
     [{'from': 0.0, 'condition': 'leaves'}]),
    ('extremely_low_160', 'extremely low adhesion (oil) for the whole stop', 160.0, 4000.0,
     [{'from': 0.0, 'condition': 'oil'}]),
    ('tenth_of_demand_100', 'a rail that carries a tenth of the demand (mu0 = 0.03)', 100.0,
     8000.0, [{'from': 0.0, 'condition': {'mu0': 0.03, 'A': 0.3, 'B': 0.8}}]),
    ('sudden_drop_120', 'a sudden change from dry rail to leaves at 150 m', 120.0, 4000.0,
     [{'from': 0.0, 'condition': 'dry'}, {'from': 150.0, 'condition': 'leaves'}]),
    ('recovery_120', 'leaves recovering to dry rail from 500 m', 120.0, 4000.0,
     [{'from': 0.0, 'condition': 'leaves'},
      {'from': 500.0, 'condition': 'dry', 'transition': 100.0}]),
    ('downhill_100', 'leaves on a 20 per mille downhill gradient', 100.0, 4000.0,
     [{'from': 0.0, 'condition': 'leaves', 'gradient': -20.0}]),
    ('patches_160', 'patches: leaves, wet and oil every 200 m', 160.0, 4000.0,
     [{'from': 200.0 * i, 'condition': ('leaves', 'wet', 'oil')[i % 3]} for i in range(12)]),
)


def add_parser(sub) -> None:
    p = sub.add_parser(
        'acceptance',
        help='a WSP acceptance programme (EN 15595 / UIC 541-05 manner): runs, verdicts, report',
        description='Run the fixed low-adhesion programme of whole-vehicle stops, judge each run '
        'and write a report (report.md, one figure per run, acceptance.json). Exit codes: 0 every '
        'run passes, 1 a run fails, 2 bad input.',
    )
    p.add_argument(
        '--out', default='out/acceptance', help='output folder (default out/acceptance)'
    )
    p.add_argument('--params', default=None, metavar='FILE',
                   help='parameter YAML on top of config/sdbm.yaml '
                   '(e.g. config/paper_controller.yaml)')
    p.add_argument('--only', action='append', default=[], metavar='RUN',
                   help='run only these programme entries (repeatable)')
    p.set_defaults(func=cmd_acceptance)


def _scenario(name: str, v_kmh: float, demand: float, segments, out: Path):
    import yaml

    from ..core.scenario import load_scenario

    tdir = out / 'tracks'
    tdir.mkdir(parents=True, exist_ok=True)
    track = tdir / f'{name}.yaml'
    track.write_text(yaml.safe_dump({'name': name, 'segments': segments}, sort_keys=False))
    sc = tdir / f'{name}_scenario.yaml'
    sc.write_text(yaml.safe_dump({
        'name': name,
        'track': str(track.resolve()),
        'wheel_positions': [0.0, 2.5, 15.0, 17.5],
        'initial': {'v': round(v_kmh / 3.6, 4)},
        'demand': [{'t': 0.0, 'torque': -float(demand), 'ramp': 0.5}],
        'end': {'standstill_hold': 1.0, 'max_duration': 400.0},
    }, sort_keys=False))
    return load_scenario(str(sc))


def judge(row: dict) -> list[tuple[str, str, bool]]:
    """[(criterion, value text, passed)] of one run."""
    u = row['utilisation']
    step = row['brake_ref_step_p99_Nm']  # None: no settled slide-protection sample, no step
    return [
        ('no lock-up', str(row['lockups']), row['lockups'] == 0),
        (f'adhesion utilisation >= {LIMITS["min_utilisation"]}',
         '-' if u is None else f'{u:.3f}', u is not None and u >= LIMITS['min_utilisation']),
        ('no release lockout', str(row['release_lockouts']), row['release_lockouts'] == 0),
        (f'brake reference p99 step <= {LIMITS["max_step_p99_Nm"]:g} N m',
         _f(step, '.0f'), step is None or step <= LIMITS['max_step_p99_Nm']),
        (f'mode changes <= {LIMITS["max_mode_changes"]}', str(row['mode_changes_max']),
         row['mode_changes_max'] <= LIMITS['max_mode_changes']),
    ]


def _figure(name: str, text: str, sc, trs, path: Path, R: float) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(5, 1, figsize=(10, 13), sharex=True)
    lead = trs[0]
    d0 = float(lead.x[int(np.argmax(lead.demand < 0))])
    for i, tr in enumerate(trs):
        d = tr.x - d0
        lab = f'wheel {i + 1}'
        if i == 0:
            ax[0].plot(d, tr.v * 3.6, 'k', label='vehicle')
            if tr.v_est is not None:
                ax[0].plot(d, tr.v_est * 3.6, 'C1--', lw=1, label='estimated')
            dec = -np.gradient(tr.v, tr.t)
            k = 40  # 0.2 s moving mean
            ax[2].plot(d, np.convolve(dec, np.ones(k) / k, mode='same'), 'k',
                       label='vehicle (0.2 s mean)')
            ax[1].plot(d, tr.s_ref, 'k:', lw=1.5, label='s_R (wheel 1)')
        ax[0].plot(d, tr.omega * R * 3.6, lw=0.8, label=f'{lab} R omega')
        ax[1].plot(d, tr.s, lw=0.8, label=lab)
        ax[3].plot(d, tr.T_B, lw=0.8, label=f'{lab} T_B')
        if i == 0:
            ax[3].plot(d, tr.T_B_ref, 'k', lw=0.4, alpha=0.6, label='wheel 1 T_B,ref')
            ax[3].plot(d, -tr.demand, 'k--', lw=1, label='demand')
        ax[4].plot(d, [sc.track.creep_at(x).mu0 for x in tr.x], lw=1, label=lab)
    ax[0].set_ylabel('speed [km/h]')
    ax[1].set_ylabel('creepage s [-]')
    ax[1].set_ylim(0.0, max(0.15, float(np.nanmax(trs[0].s_ref)) * 2.0))
    ax[2].set_ylabel('deceleration [m/s^2]')
    ax[3].set_ylabel('brake torque [N m]')
    ax[4].set_ylabel('rail mu0 under the wheel')
    # from 0: a constant rail got matplotlib's offset ticks (0.0285-0.0315 around mu0 = 0.03)
    ax[4].set_ylim(0.0, 1.15 * max(sc.track.creep_at(x).mu0 for x in trs[0].x))
    ax[4].set_xlabel('distance from brake onset [m]')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc='upper left', bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.suptitle(f'{name}: {text}', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cmd_acceptance(args) -> int:
    from ..core.closed_loop import simulate_vehicle
    from ..core.errors import ConfigError
    from .progress import Progress
    from .vehicle_study import _setup, measures, param_files

    files = param_files(args.params)
    names = [p[0] for p in PROGRAMME]
    for o in args.only:
        if o not in names:
            raise ConfigError(f'--only: no programme entry {o!r}; entries: {", ".join(names)}')
    setup, sensors, estimator = _setup(files)
    n = setup.vehicle.n
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    prog_entries = [p for p in PROGRAMME if not args.only or p[0] in args.only]
    with Progress(len(prog_entries), 'acceptance') as prog:
        for name, text, v_kmh, demand, segments in prog_entries:
            prog.step(name)
            sc = _scenario(name, v_kmh, demand, segments, out)
            trs = simulate_vehicle(setup, sc, n, sensors=sensors, estimator=estimator)
            row = {'run': name, 'what': text, 'v0_kmh': v_kmh, 'demand_Nm': demand,
                   **measures(sc, trs, setup)}
            row['verdicts'] = [
                {'criterion': c, 'value': v, 'passed': ok} for c, v, ok in judge(row)
            ]
            row['passed'] = all(v['passed'] for v in row['verdicts'])
            fig = out / f'{name}.png'
            _figure(name, text, sc, trs, fig, setup.vehicle.R)
            row['figure'] = fig.name
            rows.append(row)
    passed = all(r['passed'] for r in rows)
    (out / 'acceptance.json').write_text(json.dumps(
        {'sdbms': n, 'limits': LIMITS, 'passed': passed, 'runs': rows}, indent=2))
    lines = [
        '# WSP acceptance programme',
        '',
        f'{n} SDBMs, whole vehicle, the shipped sensors and the estimator (the controllers see '
        f'measured speeds); parameters: {", ".join(str(f) for f in files)}. Programme, rail '
        'conditions and limits: `sdbm acceptance --help` and the module docstring of '
        '`sdbm_ros/tools/acceptance.py` (in the manner of EN 15595 and UIC 541-05; the numbers '
        "are this package's).",
        '',
        f'**Verdict: {"PASS" if passed else "FAIL"}**',
        '',
        '| run | what | from [km/h] | demand [N m] | stop [m] | ideal [m] | utilisation | '
        'lock-ups | lockouts | p99 step [N m] | mode changes | verdict |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        fails = [v['criterion'] for v in r['verdicts'] if not v['passed']]
        lines.append(
            f'| {r["run"]} | {r["what"]} | {r["v0_kmh"]:g} | {r["demand_Nm"]:g} | '
            f'{_f(r["stop_m"], ".1f")} | {r["ideal_m"]:.1f} | {_f(r["utilisation"], ".3f")} | '
            f'{r["lockups"]} | {r["release_lockouts"]} | '
            f'{_f(r["brake_ref_step_p99_Nm"], ".0f")} | '
            f'{r["mode_changes_max"]} | {"pass" if not fails else "FAIL: " + "; ".join(fails)} |'
        )
    lines.append('')
    for r in rows:
        lines += [f'## {r["run"]}: {r["what"]}', '', f'![{r["run"]}]({r["figure"]})', '']
    (out / 'report.md').write_text('\n'.join(lines) + '\n')
    for ln in lines[8:8 + 2 + len(rows)]:
        print(ln)
    print(f'wrote {out / "report.md"} ({len(rows)} figures) and {out / "acceptance.json"}')
    return 0 if passed else 1


def _f(x, fmt):
    return '-' if x is None else format(x, fmt)
