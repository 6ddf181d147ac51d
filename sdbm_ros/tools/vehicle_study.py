"""
``sdbm analyze vehicle``: a whole vehicle on its track, offline, true and measured speed.

For every scenario: the offline vehicle loop (:func:`sdbm_ros.core.closed_loop.simulate_vehicle`,
what ``sdbm launch --vehicle`` computes in simulated time) once with the controllers reading the
true speed (the paper's assumption) and once with the sensors and the estimator in the loop
(the default of ``--vehicle``), and for each given encoder noise.  Per run: the stop against the
ideal stop on the same track (every wheel at the creep-force peak of the rail under it wherever
the demand exceeds it), the estimator's error while braking, the creepage each wheel held in
slide protection, how often the controllers changed mode, and the mean brake torque of the
leading and the trailing wheel on the low-adhesion stretch (rail conditioning).  Prints a
markdown table (the README's) or JSON.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from .argtypes import number

DEFAULT_SCENARIOS = ('track_sudden_drop', 'track_low_adhesion_recovery')


def add_parser(sub) -> None:
    p = sub.add_parser(
        'vehicle',
        help='a whole vehicle on a track: true vs measured speed, stop vs the ideal stop',
        description='Run whole-vehicle scenarios with the offline vehicle loop, with the true '
        'speed and with sensors and the estimator, and print the figures side by side.',
    )
    p.add_argument(
        '--scenario',
        action='append',
        default=[],
        metavar='NAME|FILE',
        help=f'scenario (repeatable); default: {", ".join(DEFAULT_SCENARIOS)}',
    )
    p.add_argument(
        '--params', default=None, metavar='FILE', help='parameter YAML on top of config/sdbm.yaml'
    )
    p.add_argument(
        '--noise',
        action='append',
        type=number(0.0, unit='rad/s'),
        default=[],
        metavar='RAD_S',
        help='also run with this encoder noise [rad/s] (repeatable)',
    )
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_vehicle)


def _setup(files):
    from ..core.closed_loop import SdbmSetup
    from ..core.param_specs import (
        actuator_from,
        check_node_configs,
        controller_from,
        estimator_from,
        read_params_files,
        sensors_from,
        vehicle_from,
    )

    vals = read_params_files(files)
    check_node_configs(vals)
    setup = SdbmSetup(
        vehicle_from(vals['plant']),
        actuator_from(vals['drive'], where='drive'),
        actuator_from(vals['brake'], where='brake'),
        controller_from(vals['controller']),
        loop_delay=1,
    )
    return (
        setup,
        sensors_from(vals['vehicle'], setup.controller.Ts),
        estimator_from(vals['estimator']),
    )


def _patch(sc):
    """Return the stretch [m] of the track with its lowest mu0 (where conditioning shows)."""
    tr = sc.track
    if tr is None:
        return None
    segs = list(tr.segments)
    i = min(range(len(segs)), key=lambda j: segs[j].creep.mu0)
    end = segs[i + 1].start_m if i + 1 < len(segs) else float('inf')
    return segs[i].start_m + segs[i].transition_m, end


def study_one(sc, n: int, setup, sensors, estimator) -> dict:
    """One vehicle run of ``sc``: the figures of the table."""
    from ..core.closed_loop import simulate_vehicle

    trs = simulate_vehicle(setup, sc, n, sensors=sensors, estimator=estimator)
    return measures(sc, trs, setup)


def measures(sc, trs, setup) -> dict:
    """
    Return the figures of one whole-vehicle run (one trace per SDBM).

    Stop and ideal stop from brake onset, their ratio (the adhesion utilisation), lock-ups,
    release lockouts, the brake reference's p99 step in slide protection, mode changes, the
    creepage held, the estimator's error, the time back in band after each sudden drop (as
    ``bag check`` measures it) and the traction force over the rail's peak in skid protection
    (as the Monte Carlo does).
    """
    from ..bag.check import _drop_recovery, Criteria
    from ..core.montecarlo import _peaks, _settled, brake_command_activity, mode_changes
    from ..core.track import stop_and_ideal, Track

    p = setup.controller
    lead = trs[0]
    braking = lead.demand < 0
    dist, ideal = stop_and_ideal(trs, sc, setup.vehicle)
    out = {
        'stop_m': dist,
        'ideal_m': ideal,
        'extension': dist / ideal - 1.0 if dist and ideal else None,
        'utilisation': ideal / dist if dist and ideal else None,
        'slide_mean_s': [],
        'mode_changes_max': 0,
        'brake_on_patch_Nm': [],
        'estimator_max_error_mps': None,
        'lockups': 0,
        'release_lockouts': 0,
        'brake_ref_step_p99_Nm': None,
        'recovery_s': None,  # the slowest wheel's time back in band after a sudden drop
        'not_recovered': 0,  # drops a wheel met and did not recover from
        'traction_share': None,  # the lowest wheel's traction / rail peak in skid protection
        'checks': 0,  # reference-speed checks' releases, every wheel's
        'checks_loss_share': None,  # their share of the braking the wheels left on the rail
    }
    lost = [0.0, 0.0]  # braking force left on the rail x distance: in total, in the checks
    crit = Criteria()
    settle = int(round(crit.settle / p.Ts))
    patch = _patch(sc)
    for tr in trs:
        above = (tr.demand < 0) & (tr.v > p.v_cutoff)
        out['lockups'] += int(bool(np.any(above & ((tr.omega < 0.5) | (tr.s > 0.9)))))
        out['release_lockouts'] += int(bool(np.any(tr.mode == 'release_lockout')))
        act = brake_command_activity(tr.T_B_ref, tr.mode, p.Ts)
        if act is not None:
            out['brake_ref_step_p99_Nm'] = max(
                out['brake_ref_step_p99_Nm'] or 0.0, act['step_p99_Nm']
            )
        if isinstance(sc.track, Track):
            for d in _drop_recovery(sc.track, tr.x, tr.t, tr.s, tr.v, tr.demand < 0, tr.s_ref,
                                    crit):
                if d['recovery_s'] is not None:
                    out['recovery_s'] = max(out['recovery_s'] or 0.0, d['recovery_s'])
                elif not d['not_needed']:
                    out['not_recovered'] += 1
        sk = _settled(tr.mode == 'skid_protection', settle)
        if sk.any() and sc.track is None:
            share = float(np.mean(tr.f_x[sk] / _peaks(tr.v[sk], sc.creep, -1.0)))
            out['traction_share'] = min(out['traction_share'] or 1e9, share)
        n_chk, in_chk, total = _check_loss(tr, sc, p)
        out['checks'] += n_chk
        lost[0] += total
        lost[1] += in_chk
        sl = (tr.mode == 'slide_protection') & (tr.v > 2.0)
        out['slide_mean_s'].append(float(tr.s[sl].mean()) if sl.any() else None)
        out['mode_changes_max'] = max(out['mode_changes_max'], mode_changes(tr.mode, p.Ts))
        if patch is not None:
            on = (tr.x >= patch[0]) & (tr.x < patch[1]) & (tr.demand < 0) & (tr.v > p.v_cutoff)
            out['brake_on_patch_Nm'].append(float(tr.T_B[on].mean()) if on.any() else None)
    if lost[0] > 0.0:
        out['checks_loss_share'] = lost[1] / lost[0]
    if lead.v_est is not None:
        sel = braking & (lead.v > p.v_cutoff)
        out['estimator_max_error_mps'] = float(np.max(np.abs(lead.v_est[sel] - lead.v[sel])))
    return out


#: a check's cost counts from its release to this long after it [s] (the wheel's return: the
#: loop hands it the demand until it slides again); this package's number
CHECK_RETURN_S = 1.0


def _check_loss(tr, sc, p) -> tuple[int, float, float]:
    """
    Return one wheel's reference-speed checks, and what it left on the rail in them and in all.

    The braking left on the rail is the rail's creep-force peak at the wheel's speed (on a track
    the rail at the wheel's position, before any conditioning) less the wheel's creep-force
    coefficient, times the distance, summed over the braking above the cut-off; in the checks:
    from each release's start to CHECK_RETURN_S after its end.
    """
    from ..core.montecarlo import _peaks
    from ..core.track import Track

    chk = tr.mode == 'speed_check'
    edges = np.flatnonzero(np.diff(chk.astype(np.int8)) == 1) + 1
    n_chk = int(edges.size + (1 if chk.size and chk[0] else 0))
    sel = (tr.demand < 0) & (tr.v > p.v_cutoff)
    if tr.x is None or not sel.any():
        return n_chk, 0.0, 0.0
    dx = np.abs(np.diff(tr.x, append=tr.x[-1]))
    ends = np.flatnonzero(np.diff(chk.astype(np.int8)) == -1) + 1
    window = chk.copy()
    k_ret = int(round(CHECK_RETURN_S / p.Ts))
    for e in ends:
        window[e:e + k_ret] = True
    idx = np.flatnonzero(sel)
    v = tr.v[idx]
    if isinstance(sc.track, Track):
        keys = [sc.track.creep_at(float(x)) for x in np.round(tr.x[idx])]
    else:
        keys = [sc.creep] * idx.size
    peak = np.empty(idx.size)
    groups: dict = {}
    for j, key in enumerate(keys):
        groups.setdefault(key, []).append(j)
    for cp, js in groups.items():
        peak[js] = _peaks(v[js], cp, 1.0)
    left = np.maximum(peak - tr.f_x[idx], 0.0) * dx[idx]
    return n_chk, float(left[window[idx]].sum()), float(left.sum())


def _recovery(r) -> str:
    """Return the time back in band after a drop, and how many drops were not recovered."""
    txt = '-' if r['recovery_s'] is None else f'{r["recovery_s"]:.2f}'
    return txt + (f' ({r["not_recovered"]} not recovered)' if r['not_recovered'] else '')


def param_files(params: str | None) -> list:
    """Return config/sdbm.yaml and, on top of it, ``--params`` (checked to exist)."""
    from pathlib import Path

    from ..core.config import config_path
    from ..core.errors import ConfigError

    files = [config_path('sdbm.yaml')]
    if params:
        if not Path(params).exists():
            raise ConfigError(f'--params: {params}: no such file')
        files.append(Path(params))
    return files


def cmd_vehicle(args) -> int:
    from ..core.scenario import load_scenario
    from .progress import Progress

    setup, sensors, estimator = _setup(param_files(args.params))
    n = setup.vehicle.n
    variants = [('true speed', None, None), ('measured', sensors, estimator)]
    variants += [
        (
            f'measured, noise {x:g} rad/s',
            dataclasses.replace(sensors, encoder=dataclasses.replace(sensors.encoder, noise=x)),
            estimator,
        )
        for x in args.noise
    ]
    scenarios = [load_scenario(s) for s in (args.scenario or DEFAULT_SCENARIOS)]
    rows = []
    with Progress(len(scenarios) * len(variants), 'vehicle runs') as prog:
        for sc in scenarios:
            for name, sens, est in variants:
                prog.step(f'{sc.name}: {name}')
                rows.append(
                    {'scenario': sc.name, 'speed': name, **study_one(sc, n, setup, sens, est)}
                )
    if args.json:
        print(json.dumps({'sdbms': n, 'rows': rows}, indent=2))
        return 0

    def f(x, fmt):
        return '-' if x is None else format(x, fmt)

    print(
        f'| scenario ({n} SDBMs) | controllers read | stop [m] | ideal stop [m] | extension | '
        'lock-ups | brake ref. p99 step [N m] | '
        'estimator max error [m/s] | s in slide protection, wheel 1..n | mode changes (max) | '
        'back within 0.05 of s_R after a drop [s] | traction / rail peak in skid protection | '
        'brake torque on the low-adhesion stretch, wheel 1..n [N m] | '
        'reference-speed checks (releases) / their share of the braking left on the rail |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(
            f'| {r["scenario"]} | {r["speed"]} | {f(r["stop_m"], ".1f")} | '
            f'{f(r["ideal_m"], ".1f")} | {f(r["extension"] and 100 * r["extension"], "+.1f")} % | '
            f'{r["lockups"]} | {f(r["brake_ref_step_p99_Nm"], ".0f")} | '
            f'{f(r["estimator_max_error_mps"], ".3f")} | '
            f'{" / ".join(f(x, ".3f") for x in r["slide_mean_s"])} | {r["mode_changes_max"]} | '
            f'{_recovery(r)} | {f(r["traction_share"], ".3f")} | '
            f'{" / ".join(f(x, ".0f") for x in r["brake_on_patch_Nm"])} | '
            f'{r["checks"]} / '
            f'{f(r["checks_loss_share"] and 100 * r["checks_loss_share"], ".0f")} % |'
        )
    return 0
