"""
``sdbm analyze ...``: the paper's analysis as command-line tools.

Thin layer: argument parsing, printing and plotting over ``sdbm_ros.core``.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
import json
import os
from pathlib import Path

import numpy as np

from .argtypes import number, SECONDS, SPEED, TORQUE
from ..core import creep as cr
from ..core.config import resolve_creep
from ..core.errors import ConfigError
from ..core.phase import FIG5_BRAKE_TORQUES, FIG5_DRIVE_TORQUES, FIG5_VEHICLE, run_constant_torque
from ..core.vehicle import VehicleParams


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _ensure_parent(path: str | os.PathLike) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


# ---------------------------------------------------------------- creep-curve
def add_creep_curve(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'creep-curve',
        help='Fig. 4: creep force f_x vs creepage s (eqs. 12-15)',
        description='Draw the Polach creep-force curve f_x(s) at fixed vehicle speed '
        '(eqs. 12-13) with the approximation (15), for the dry set of '
        'Fig. 4 and any set or YAML file given.',
    )
    p.add_argument(
        '--set',
        dest='sets',
        action='append',
        default=[],
        metavar='NAME|FILE',
        help=f'creep set ({", ".join(cr.NAMED_SETS)}) or YAML file; repeatable (default: dry)',
    )
    p.add_argument(
        '--speed',
        type=SPEED,
        action='append',
        default=[],
        metavar='V',
        help='vehicle speed v [m/s] of the curve (v_s = s v); repeatable (default: 20)',
    )
    p.add_argument(
        '--s-max',
        type=number(0.0, 10.0, lo_open=True),
        default=1.0,
        help='creepage range [-s_max, s_max] (default 1)',
    )
    p.add_argument('-o', '--output', default='creep_curve.png', help='PNG file to write')
    p.add_argument('--json', action='store_true', help='print the curve peaks as JSON')
    p.set_defaults(func=cmd_creep_curve)


def creep_figure(sets: dict, speeds: list, s_max: float):
    """
    Fig. 4: the full curves (12)-(13) and approximation (15) per set and speed.

    Returns (Figure, peaks).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 5.5))
    s = np.linspace(-s_max, s_max, 4001)
    peaks = []
    styles = ['-', '-.', ':', (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1))]
    markers = ['x', 'o', 's', '^', 'D']  # one per speed: the approximations lie on the curves
    for j, (name, p) in enumerate(sets.items()):
        colour = f'C{j % 10}'
        for k, v in enumerate(speeds):
            ls = styles[k % len(styles)] if len(speeds) > 1 else '-'
            ax.plot(
                s,
                cr.creep_force_curve(s, v, p),
                ls=ls,
                color=colour,
                lw=1.6,
                label=f'{name}, v = {v:g} m/s: full curve (12)-(13)',
            )
            mask = np.abs(s) >= 0.1  # where the approximation is meant to hold
            approx = np.where(mask, cr.creep_force_approx(s, v, p), np.nan)
            ax.plot(
                s,
                approx,
                ls=ls,
                color=colour,
                lw=0.8,
                alpha=0.9,
                marker=markers[k % len(markers)],
                mfc='none',
                markevery=(60 * (k % 4), 250),
                ms=4 if k == 0 else 5,
                label=f'{name}, v = {v:g} m/s: approximation (15), |s| >= 0.1',
            )
            for sign in (1.0, -1.0):
                s_pk, f_pk = cr.peak(v, p, sign=sign)
                ax.plot([s_pk], [f_pk], 'o', color=colour, ms=4)
                peaks.append(
                    {
                        'set': name,
                        'v_mps': v,
                        'branch': 'braking' if sign > 0 else 'driving',
                        's_peak': s_pk,
                        'f_peak': f_pk,
                        **p.as_dict(),
                    }
                )
    ax.plot([], [], 'o', color='0.4', ms=4, label='peak of the full curve (adhesion limit)')
    ax.axhline(0, color='k', lw=0.5)
    ax.axvline(0, color='k', lw=0.5)
    # the peaks lie at |s| < 0.05, a sliver of the whole axis: an inset around them
    lim = min(s_max, max([3.0 * abs(pk['s_peak']) for pk in peaks] + [0.01]))
    ins = ax.inset_axes([0.56, 0.06, 0.42, 0.4])
    z = np.linspace(-lim, lim, 801)
    for j, (name, p) in enumerate(sets.items()):
        for k, v in enumerate(speeds):
            ls = styles[k % len(styles)] if len(speeds) > 1 else '-'
            ins.plot(z, cr.creep_force_curve(z, v, p), ls=ls, color=f'C{j % 10}', lw=1.2)
    for pk in peaks:
        j = list(sets).index(pk['set'])
        ins.plot([pk['s_peak']], [pk['f_peak']], 'o', color=f'C{j % 10}', ms=3)
    ins.axhline(0, color='k', lw=0.4)
    ins.axvline(0, color='k', lw=0.4)
    ins.set_xlim(-lim, lim)
    ins.tick_params(labelsize=7)
    ins.set_title(f'the peaks: |s| <= {lim:.3g}', fontsize=8)
    ins.grid(True, alpha=0.3)
    ax.set_xlabel('longitudinal creepage s [-]')
    ax.set_ylabel('non-dimensional creep force f_x [-]')
    ax.set_title('Polach creep force (Fig. 4): s > 0 braking, s < 0 driving')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    return fig, peaks


def cmd_creep_curve(args: argparse.Namespace) -> int:
    sets: dict[str, cr.PolachParams] = {}
    for spec in args.sets or ['dry']:
        sets.update(resolve_creep(spec))
    speeds = args.speed or [20.0]
    if not args.s_max > 0:
        raise ConfigError('--s-max must be > 0')
    fig, peaks = creep_figure(sets, speeds, args.s_max)
    plt = _plt()
    out = _ensure_parent(args.output)
    fig.savefig(out, dpi=120, bbox_inches='tight')
    plt.close(fig)
    if args.json:
        print(json.dumps({'output': str(out), 'peaks': peaks}, indent=2))
    else:
        print(f'{"set":>8} {"v [m/s]":>8} {"branch":>8} {"s_peak":>9} {"f_peak":>8}')
        for r in peaks:
            print(
                f'{r["set"]:>8} {r["v_mps"]:8.2f} {r["branch"]:>8} {r["s_peak"]:9.4f} '
                f'{r["f_peak"]:8.4f}'
            )
        print(f'wrote {out}')
    return 0


# ------------------------------------------------------------- phase-portrait
MAX_STEPS = 1e6  # samples of one constant-torque run (the default is 2e4)


def add_phase_portrait(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'phase-portrait',
        help='Fig. 5: v_s vs v for constant brake/drive torques',
        description='Integrate the second-order system (1), (10) with constant torque '
        "from v = 20 m/s, v_s = 0 (the paper's Fig. 5 case by default), "
        'draw v_s against v and say per torque whether the run stayed '
        'stable, became unstable, or became unstable only later.',
    )
    p.add_argument(
        '--brake',
        type=TORQUE,
        nargs='*',
        default=list(FIG5_BRAKE_TORQUES),
        metavar='T_B',
        help='brake torques [N m] (default: %(default)s)',
    )
    p.add_argument(
        '--drive',
        type=TORQUE,
        nargs='*',
        default=list(FIG5_DRIVE_TORQUES),
        metavar='T_D',
        help='drive torques [N m] (default: %(default)s)',
    )
    p.add_argument(
        '--set', default='fig5', metavar='NAME|FILE', help='creep set or YAML (default fig5)'
    )
    positive_speed = number(0.0, 200.0, lo_open=True, unit='m/s')
    p.add_argument(
        '--v0', type=positive_speed, default=20.0, help='initial speed [m/s] (default 20)'
    )
    p.add_argument('--horizon', type=SECONDS, default=200.0, help='longest run [s] (default 200)')
    p.add_argument(
        '--v-max', type=positive_speed, default=100.0, help='stop driving runs at this speed [m/s]'
    )
    p.add_argument('--dt', type=SECONDS, default=0.01, help='sample interval [s] (default 0.01)')
    p.add_argument('-o', '--output', default='phase_portrait.png', help='PNG file to write')
    p.add_argument('--json', action='store_true', help='print the stability table as JSON')
    p.set_defaults(func=cmd_phase_portrait)


def phase_figure(runs, name: str, v0: float):
    """
    Fig. 5: v_s against v for every constant-torque run, the outcome in words.

    Returns the Figure.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 6))
    words = {
        'stable': 'stable to the end',
        'unstable': 'unstable at once',
        'unstable_later': 'unstable later',
    }
    brakes = [r for r in runs if r.mode == 'braking']
    drives = [r for r in runs if r.mode != 'braking']
    # distinct hues per torque (a colour ramp made the stable runs near-identical reds)
    warm = ('#d62728', '#ff7f0e', '#8c564b', '#e377c2', '#bcbd22', '#7f0000', '#ffbb78')
    cold = ('#1f77b4', '#17becf', '#2ca02c', '#9467bd', '#393b79', '#98df8a', '#aec7e8')
    for group, palette, ls in ((brakes, warm, '-'), (drives, cold, '--')):
        for k, r in enumerate(group):
            colour = palette[k % len(palette)]
            # heavier lines below: traces that run on top of each other stay distinguishable
            lw = 3.2 - 2.4 * k / max(1, len(group) - 1)
            what = (f'{"T_B" if r.mode == "braking" else "T_D"} = {r.torque:g} N m: '
                    f'{words.get(r.outcome, r.outcome)}')
            if r.onset_time is not None:
                what += f' (from t = {r.onset_time:.1f} s)'
            (ln,) = ax.plot(r.v, r.v_s, ls=ls, color=colour, lw=lw, label=what, alpha=0.9)
            if r.onset_time is not None:
                i = int(np.searchsorted(r.t, r.onset_time))
                ax.plot(r.v[i], r.v_s[i], 'o', color=colour, ms=7, mec='k', mew=0.6)
    ax.plot(
        [],
        [],
        'o',
        color='w',
        mec='k',
        ms=7,
        label='onset of instability (falling branch reached)',
    )
    ax.axvline(v0, color='0.5', lw=0.6, ls=':')
    ax.set_xlabel('vehicle velocity v [m/s]')
    # stable runs hold v_s of centimetres per second, unstable ones reach metres: a symmetric
    # log scale shows both (linear within +-0.01 m/s)
    ax.set_yscale('symlog', linthresh=0.01, linscale=1.0)
    ticks = [-10.0, -1.0, -0.1, -0.01, 0.0, 0.01, 0.1, 1.0, 10.0]
    ax.set_yticks(ticks, [f'{x:g}' for x in ticks])
    ax.set_ylabel('creep velocity v_s = v - R omega [m/s]\n(symmetric log scale, linear within '
                  '+-0.01)')
    ax.set_title(
        f'Phase portrait, creep set {name} (Fig. 5): from v = {v0:g} m/s, v_s = 0; '
        f'braking solid (v_s > 0), driving dashed (v_s < 0)',
        fontsize=10,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    return fig


def cmd_phase_portrait(args: argparse.Namespace) -> int:
    sets = resolve_creep(args.set)
    if len(sets) != 1:
        raise ConfigError(f'--set must name one creep set, {args.set} has {len(sets)}')
    ((name, cp),) = sets.items()
    steps = args.horizon / args.dt
    if steps > MAX_STEPS:
        raise ConfigError(
            f'--horizon / --dt is {steps:.3g} samples per run; at most {MAX_STEPS:g} '
            f'(a longer --dt or a shorter --horizon)'
        )
    vp: VehicleParams = FIG5_VEHICLE
    kw = {'v0': args.v0, 'dt': args.dt, 'horizon': args.horizon, 'v_max': args.v_max}
    runs = [run_constant_torque(0.0, tb, vp, cp, **kw) for tb in args.brake]
    runs += [run_constant_torque(td, 0.0, vp, cp, **kw) for td in args.drive]
    fig = phase_figure(runs, name, args.v0)
    plt = _plt()
    out = _ensure_parent(args.output)
    fig.savefig(out, dpi=120, bbox_inches='tight')
    plt.close(fig)
    table = [r.summary() for r in runs]
    from ..core.phase import quasi_static_limit

    limit = quasi_static_limit(args.v0, vp, cp)
    if args.json:
        print(
            json.dumps(
                {
                    'creep_set': name,
                    'creep': cp.as_dict(),
                    'vehicle': asdict(vp),
                    'quasi_static_limit_Nm': limit,
                    'output': str(out),
                    'runs': table,
                },
                indent=2,
                default=float,
            )
        )
    else:
        print(
            f'creep set {name}: mu0={cp.mu0} A={cp.A} B={cp.B} KA={cp.KA} KS={cp.KS}; from v0 = '
            f'{args.v0} m/s, v_s = 0'
        )
        print(
            f'{"mode":>8} {"torque":>12} {"outcome":>15} {"onset [s]":>9} {"at v [m/s]":>10} '
            f'{"end":>12} {"t_end [s]":>9}'
        )
        for r in table:
            on = '-' if r['onset_time_s'] is None else f'{r["onset_time_s"]:.2f}'
            ov = '-' if r['onset_v_mps'] is None else f'{r["onset_v_mps"]:.1f}'
            print(
                f'{r["mode"]:>8} {r["torque_Nm"]:8.0f} N m {r["outcome"]:>15} {on:>9} {ov:>10} '
                f'{r["end"]:>12} {r["end_time_s"]:9.1f}'
            )
        print(
            f'quasi-static limit at v0 = {args.v0:g} m/s: {limit:.0f} N m = (k + lambda - 1) Q R '
            'f_x,peak(v0) '
            '(braking and driving); it rises as v falls'
        )
        print(f'wrote {out}')
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``analyze`` and its subcommands."""
    p = sub.add_parser(
        'analyze',
        help="the paper's analysis: creep curves, phase portraits, poles, design",
        description='Offline analysis tools (no ROS needed).',
    )
    s = p.add_subparsers(dest='analysis', metavar='TOOL', required=True)
    add_creep_curve(s)
    add_phase_portrait(s)
    from . import design_cli

    design_cli.add_parsers(s)
    from . import vehicle_study

    vehicle_study.add_parser(s)
