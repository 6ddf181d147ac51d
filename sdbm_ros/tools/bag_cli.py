"""
``sdbm bag info|plot|export|check|repair``: recorded runs, offline (no rclpy needed).

Exit codes: 0 fine (check: every criterion holds), 1 a check criterion
fails (named), 2 the bag cannot be read (the message says why).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
import sys

import numpy as np

from .argtypes import count, number
from ..bag.errors import BagError


DIR_HELP = 'the bag directory (metadata.yaml and its .mcap files)'


def add_parser(sub) -> None:
    p = sub.add_parser(
        'bag',
        help='inspect, plot, export, check or repair a recorded run',
        description='Offline tools for rosbag2 MCAP bags of the SDBM graph.',
    )
    s = p.add_subparsers(dest='verb', metavar='VERB', required=True)
    q = s.add_parser('info', help='duration, topics, types, counts, rates, gaps')
    q.add_argument('bag', metavar='DIR', help=DIR_HELP)
    q.add_argument('--json', action='store_true', help='print the same as one JSON document')
    q.set_defaults(func=cmd_info)
    q = s.add_parser('plot', help="the paper's Fig. 6/7 layout, one figure per SDBM")
    q.add_argument('bag', metavar='DIR', help=DIR_HELP)
    q.add_argument('--sdbm', type=count(1), default=None, help='only this SDBM (number, e.g. 1)')
    q.add_argument(
        '-o',
        '--output',
        default=None,
        help='PNG file (several SDBMs: _sdbmN before the suffix, a whole vehicle also '
        '_vehicle; .png added when it has no suffix); default: beside the bag, named after it '
        '(run -> run.png, run_sdbm1.png, ...)',
    )
    q.add_argument(
        '--s-ref',
        type=number(-1.0, 1.0),
        default=None,
        help='creepage reference drawn (default: what the run used, from its recorded parameters)',
    )
    q.add_argument(
        '--v-s-ref',
        type=number(-100.0, 100.0, unit='m/s'),
        default=None,
        help='creep velocity reference drawn (default: what the run used)',
    )
    q.set_defaults(func=cmd_plot)
    q = s.add_parser('export', help="CSV, one table per SDBM, aligned on the plant's sample times")
    q.add_argument('bag', metavar='DIR', help=DIR_HELP)
    q.add_argument(
        '--csv', required=True, metavar='OUT',
        help='output file (several SDBMs: _sdbmN before the suffix; .csv added when it has none)',
    )
    q.set_defaults(func=cmd_export)
    q = s.add_parser('check', help='acceptance checks of a wheelslide/wheelskid protection run')
    q.add_argument('bag', metavar='DIR', help=DIR_HELP)
    q.add_argument('--criteria', default=None, help='criteria YAML (defaults: docs/bag_checks.md)')
    q.add_argument(
        '--json', action='store_true', help='print the report as one JSON document (every figure)'
    )
    q.set_defaults(func=cmd_check)
    q = s.add_parser('repair', help='rebuild metadata.yaml and a readable file after a crash')
    q.add_argument('bag', metavar='DIR', help=DIR_HELP)
    q.set_defaults(func=cmd_repair)


def _fail(exc: Exception) -> int:
    print(f'sdbm bag: error: {exc}', file=sys.stderr)
    return 2


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (set, frozenset)):
        return sorted(_clean(v) for v in x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _warn_skipped(bag) -> None:
    for note in bag.skipped:
        print(
            f'sdbm bag: warning: {bag.path}: read around damage: {note} (`sdbm bag repair` keeps '
            'the rest)',
            file=sys.stderr,
        )


# ---------------------------------------------------------------- info
def cmd_info(args) -> int:
    from ..bag.reader import read_bag

    try:
        bag = read_bag(args.bag, decode=False)
    except BagError as exc:
        return _fail(exc)
    _warn_skipped(bag)
    m = bag.metadata
    rows = []
    for name, st in sorted(bag.topics.items()):
        # stamped topics on their stamps (the sample times: the simulated clock in a sim-time bag),
        # the
        # others on receive time; a late recorder's transient-local history can repeat stamps
        base = 'stamp' if st.stamps is not None else 'receive'
        lt = np.unique(st.stamps) * 1e-9 if st.stamps is not None else np.sort(st.log_times) * 1e-9
        span = lt[-1] - lt[0] if lt.size > 1 else 0.0
        gaps = np.diff(lt) if lt.size > 1 else np.array([0.0])
        rows.append(
            {
                'topic': name,
                'type': st.msgtype,
                'count': st.count,
                'time_base': base,
                'rate_hz': (lt.size - 1) / span if span > 0 else None,
                'max_gap_s': float(gaps.max()),
                'gaps_over_3_periods': int((gaps > 3 * np.median(gaps)).sum())
                if lt.size > 2
                else 0,
            }
        )
    timing = {}
    for who, h in sorted(bag.health.items()):
        if who.endswith('/plant') and h.reports:
            last = h.last
            lat = [r[3].get('latency_p99_us') for r in h.reports]
            lat = [x for x in lat if isinstance(x, float) and math.isfinite(x)]
            timing[who.rsplit('/', 1)[0]] = {
                'ticks': last.get('ticks'),
                'late_ticks': last.get('late_ticks'),
                'missed_ticks': last.get('missed_ticks'),
                'loop_latency_p99_us': max(lat) if lat else None,
            }
    info = {
        'bag': str(bag.path),
        'storage': m.get('storage_identifier'),
        'version': m.get('version'),
        'files': m.get('relative_file_paths'),
        'duration_s': m['duration']['nanoseconds'] * 1e-9,
        'start_s': m['starting_time']['nanoseconds_since_epoch'] * 1e-9,
        'messages': m.get('message_count'),
        'topics': rows,
        'timing': timing,
    }
    if args.json:
        print(json.dumps(_clean(info), indent=2))
        return 0
    print(
        f'bag {info["bag"]}: {info["storage"]} v{info["version"]}, files '
        f'{", ".join(info["files"])}'
    )
    print(f'duration {info["duration_s"]:.3f} s, {info["messages"]} messages, {len(rows)} topics')
    print(
        f'{"topic":<34} {"type":<34} {"count":>7} {"rate [Hz]":>9} {"max gap [s]":>11} '
        f'{"gaps":>5} {"time base":>9}'
    )
    for r in rows:
        rate = '-' if r['rate_hz'] is None else f'{r["rate_hz"]:.1f}'
        print(
            f'{r["topic"]:<34} {r["type"]:<34} {r["count"]:>7} {rate:>9} {r["max_gap_s"]:>11.3f} '
            f'{r["gaps_over_3_periods"]:>5} {r["time_base"]:>9}'
        )
    print(
        "rates and gaps: stamped topics on their stamps (the nodes' clock, simulated in a "
        'sim-time run), '
        'the others on receive time; gaps: intervals over 3x the median'
    )
    for ns, t in timing.items():
        lat = '-' if t['loop_latency_p99_us'] is None else f'{t["loop_latency_p99_us"]:.0f} us'
        print(
            f'{ns}: plant ticks {t["ticks"]:.0f}, late {t["late_ticks"]:.0f}, missed '
            f'{t["missed_ticks"]:.0f}, '
            f'loop latency p99 {lat} (from /diagnostics)'
        )
    return 0


def _runs(bag, sdbm):
    runs = sorted(bag.runs.items())
    if sdbm is not None:
        runs = [(ns, r) for ns, r in runs if ns.rstrip('/').endswith(f'sdbm{sdbm}')]
        if not runs:
            raise BagError(
                f'{bag.path}: no /sdbm{sdbm} topics; namespaces in the bag: '
                f'{", ".join(sorted(bag.runs)) or "none"}'
            )
    if not runs:
        raise BagError(f'{bag.path}: no SDBM topics (…/wheel/creep, …) in this bag')
    return runs


def _out(base: str, ns: str, many: bool, suffix: str) -> Path:
    """
    Return the path of one output file: ``NAME[_sdbmN|_vehicle].EXT``, the one naming scheme.

    ``base`` is what the user asked for (``-o``, ``--csv``), or the bag's own name beside the
    bag (``run`` -> ``run.png``, never inside the bag directory); without a suffix it gets
    ``suffix``; with several SDBMs each file gets its namespace before the suffix.
    """
    p = Path(base)
    if not p.suffix:
        p = p.with_name(p.name + suffix)
    if many:
        p = p.with_name(f'{p.stem}_{ns.strip("/").replace("/", "_")}{p.suffix}')
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _beside(bag: str) -> str:
    """Return the default output base of a bag's files: its name, beside it (not inside)."""
    d = Path(bag).resolve()
    return str(d.parent / d.name)


# ---------------------------------------------------------------- plot
def cmd_plot(args) -> int:
    from ..bag.reader import missing_topics, read_bag

    try:
        bag = read_bag(args.bag)
        _warn_skipped(bag)
        runs = _runs(bag, args.sdbm)
        for ns, r in runs:
            miss = missing_topics(r)
            if miss:
                raise BagError(f'{ns}: missing topic(s) {", ".join(miss)}')
    except BagError as exc:
        return _fail(exc)
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    base = args.output or _beside(args.bag)
    # one time axis for every SDBM of the bag: from the earliest sample of any of them
    firsts = [r.series['wheel/creep'].t[0] for _, r in runs]
    lasts = [r.series['wheel/creep'].t[-1] for _, r in runs]
    origin = min(firsts)
    simulated = (
        origin < 1e6
    )  # stamps of a simulated clock start near 0; the wall clock is ~1.7e9 s
    if simulated:
        origin = 0.0
    span = (min(firsts) - origin, max(lasts) - origin)
    for ns, run in runs:
        fig = plot_run(ns, run, origin, span, simulated, s_ref=args.s_ref, v_s_ref=args.v_s_ref)
        out = _out(base, ns, len(runs) > 1, '.png')
        fig.savefig(out, dpi=110, bbox_inches='tight')
        plt.close(fig)
        print(f'wrote {out}')
    # a whole vehicle (one simulator for the body and every wheel): every wheel in one figure;
    # independent SDBMs (a plant each) have a body each and get their own figures only
    from ..bag.check import is_vehicle

    if len(runs) > 1 and is_vehicle(bag):
        fig = plot_vehicle(runs, origin, span, simulated)
        out = _out(base, 'vehicle', True, '.png')
        fig.savefig(out, dpi=110, bbox_inches='tight')
        plt.close(fig)
        print(f'wrote {out}')
    return 0


def plot_vehicle(runs, origin: float, span: tuple[float, float], simulated: bool):
    """
    Draw every SDBM of a run in one figure: speeds, wheels against the train, creep, torque, rail.

    The wheels of one axle run alike: each SDBM has its own line style as well as its colour,
    so that curves on top of each other still show.  Returns the Figure.
    """
    import matplotlib.pyplot as plt

    from ..bag.check import Criteria, references, run_track
    from ..bag.reader import resample

    fig, ax = plt.subplots(5, 1, figsize=(11, 13), sharex=True, constrained_layout=True,
                           gridspec_kw={'height_ratios': [2.5, 2, 2.5, 2.5, 1.5]})
    styles = ('-', '--', ':', '-.')
    conditions = False
    s_top = 0.1
    kmh = 3.6
    for j, (ns, run) in enumerate(runs):
        d = resample(run)
        t = d['t'] - origin
        c, ls = f'C{j % 10}', styles[j % len(styles)]
        name = ns.strip('/')
        if j == 0:
            ax[0].plot(t, d['v'] * kmh, 'k', lw=2, label='v (vehicle, true)')
            if 'v_est' in d:
                ax[0].plot(t, d['v_est'] * kmh, color='0.6', ls='--', lw=1.2,
                           label='v_ref (estimator)')
                ax[1].plot(t, (d['v_est'] - d['v']) * kmh, color='k', lw=1.5,
                           label='v_ref - v (estimator error)')
            ref, _ = references(run, Criteria(), d['t'])
            ax[2].plot(t, np.where(d['demand'] < 0, ref['s_ref'], np.nan), 'k:', lw=1.5,
                       label='s_R (SDBM 1)')
        ax[1].plot(t, (d['R_omega'] - d['v']) * kmh, color=c, ls=ls, lw=0.9,
                   label=f'R omega - v, {name}')
        braking = d['demand'] < 0
        prot = braking & (d['v'] > 1.0)
        ax[2].plot(t, np.where(braking, d['s'], np.nan), color=c, ls=ls, lw=0.9, label=f's {name}')
        if prot.any():
            s_top = max(s_top, 1.1 * float(np.nanpercentile(d['s'][prot], 99.5)))
        ax[3].plot(t, d['T_B'], color=c, ls=ls, lw=0.9, label=f'T_B {name}')
        track, x, _ = run_track(run, d['t'], d['v'])
        if track is not None:
            conditions = conditions or track.conditions
            ax[4].plot(t, [track.creep_at(float(p)).mu0 for p in x], color=c, ls=ls,
                       label=f'mu0 under {name}')
    ax[0].set_ylabel('speed [km/h]')
    ax[1].set_ylabel('against the train\n[km/h]')
    ax[1].axhline(0.0, color='0.5', lw=0.5)
    ax[2].set_ylabel('creepage s (braking) [-]')
    ax[2].set_ylim(-0.1 * s_top, min(s_top, 1.05))  # the band around s_R; a lock-up still shows
    ax[3].set_ylabel('brake torque T_B [N m]')
    ax[4].set_ylabel('rail mu0 at\nthe wheel [-]')
    if not ax[4].lines:
        ax[4].text(
            0.5, 0.5, 'no track: one rail condition', ha='center', transform=ax[4].transAxes
        )
    ax[4].set_ylim(0, None)
    ax[4].set_xlabel(('simulated' if simulated else 'wall-clock') + ' time [s]')
    ax[4].set_xlim(*span)
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:  # (a panel without a track has no curve)
            a.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    title = _run_title('the whole vehicle', runs[0][1]).split(': ', 1)[1]
    fig.suptitle(
        f'the whole vehicle: {len(runs)} SDBMs, {title}'
        + (
            '\nmu0 as the track gives it (before sliding wheels condition it)'
            if conditions
            else ''
        )
    )
    return fig


#: colours of the controller modes in the run plots' mode band (docs/interface.md#modes)
MODE_COLOURS = {
    'idle': '0.85',
    'traction': '#9ecae1',
    'skid_protection': '#3182bd',
    'braking': '#fdae6b',
    'slide_protection': '#e6550d',
    'low_speed': '#bdbdbd',
    'fault': '#de2d26',
    'release_lockout': '#756bb1',
    'speed_check': '#fee391',  # not braking's orange: the WSP releases the wheel on purpose
}


def _run_title(ns: str, run) -> str:
    """Return a run plot's title: the SDBM, its scenario and the rail it ran on (from the bag)."""
    from ..bag.check import simulator_params

    drv = run.params.get('driver') or []
    scenario = str((drv[-1][1].get('scenario') if drv else None) or '?')
    if scenario.endswith(('.yaml', '.yml')):  # a shipped scenario's file: its name
        scenario = Path(scenario).stem
    snaps = simulator_params(run)
    vals = snaps[-1][1] if snaps else {}
    if vals.get('track'):
        rail = f'track {Path(str(vals["track"])).stem}'
    elif 'creep.mu0' in vals:
        rail = (f'rail mu0 {vals["creep.mu0"]:g}, A {vals.get("creep.A", float("nan")):g}, '
                f'B {vals.get("creep.B", float("nan")):g}')
    else:
        rail = 'rail not recorded'
    return f'{ns}: scenario {scenario}, {rail}'


def plot_run(
    ns: str,
    run,
    origin: float,
    span: tuple[float, float],
    simulated: bool,
    *,
    s_ref=None,
    v_s_ref=None,
):
    """
    One SDBM: speeds in km/h, creep, torques, deceleration, the rail, the controller's mode.

    One quantity per panel, against time, with the distance run on the top axis (brake
    engineers read a stop against distance); the creep-velocity panel only where the run
    drives, the creepage panel only where it brakes.  Returns the Figure.
    """
    import matplotlib.pyplot as plt

    from ..bag.check import Criteria, references, run_track
    from ..bag.reader import resample

    d = resample(run)
    t = d['t'] - origin
    ref, info = references(run, Criteria(s_ref=s_ref, v_s_ref=v_s_ref), d['t'])
    src = (
        'given'
        if s_ref is not None
        else 'as used'
        if 'controller/reference' in info['s_ref']['source']
        else info['s_ref']['source'].split(' of ')[0]
    )
    driving, braking = d['demand'] > 0, d['demand'] < 0
    below = braking & (d['v'] <= ref['v_cutoff'])
    track, x_wheel, _ = run_track(run, d['t'], d['v'])
    panels = ['speed'] + (['v_s'] if driving.any() else []) + (['s'] if braking.any() else [])
    panels += ['torque', 'decel'] + (['rail'] if track is not None else []) + ['mode']
    heights = {'mode': 0.5, 'rail': 1.2, 'decel': 1.5}
    fig, axs = plt.subplots(
        len(panels), 1, figsize=(11, 2.0 + 2.0 * len(panels)), sharex=True,
        constrained_layout=True,
        gridspec_kw={'height_ratios': [heights.get(p, 2.5) for p in panels]},
    )
    ax = dict(zip(panels, axs))
    kmh = 3.6
    a = ax['speed']
    a.plot(t, d['v'] * kmh, label='v (vehicle)')
    a.plot(t, d['R_omega'] * kmh, '--', lw=1, label='R omega (wheel)')
    if 'v_est' in d:
        a.plot(t, d['v_est'] * kmh, ':', lw=1.2, label='v_ref (estimator)')
    a.plot(t, ref['v_cutoff'] * kmh, ':', color='0.3',
           label=f'cut-off {ref["v_cutoff"][0] * kmh:.0f} km/h: below it the brake\n'
                 'gets the full demand (no protection)')
    a.set_ylabel('speed [km/h]')
    if 'v_s' in ax:
        a = ax['v_s']
        a.plot(t, np.where(driving, d['v_s'], np.nan), 'C0', label='v_s (driving)')
        a.plot(t, np.where(driving, ref['v_s_ref'], np.nan), color='C0', ls=':',
               label=f'v_s,R ({src})')
        a.set_ylabel('creep velocity\nv_s [m/s]')
    if 's' in ax:
        a = ax['s']
        prot = braking & ~below
        a.plot(t, np.where(prot, d['s'], np.nan), 'C3', label='s (braking)')
        a.plot(t, np.where(below, d['s'], np.nan), 'C3', lw=0.8, alpha=0.4,
               label='s below the cut-off speed (unprotected;\nnear standstill s is not '
                     'meaningful)')
        a.plot(t, np.where(braking, ref['s_ref'], np.nan), color='k', ls=':', label=f's_R ({src})')
        # the band around s_R, not a lock-up near standstill, sets the scale: a wheel locked
        # above the cut-off still shows (s up to 1)
        held = d['s'][prot] if prot.any() else np.zeros(1)
        top = max(0.1, 2.5 * float(np.nanmax(np.where(braking, ref['s_ref'], 0.0))),
                  1.1 * float(np.nanpercentile(held, 99.5)))
        a.set_ylim(-0.1 * top, min(top, 1.05))
        a.set_ylabel('creepage s [-]')
    a = ax['torque']
    a.plot(t, d['demand'], 'k--', label='desired T_D,des - T_B,des')
    a.plot(t, d['T_D'] - d['T_B'], 'C2', label='actual T_D - T_B')
    a.plot(t, d['T_D_ref'] - d['T_B_ref'], 'C1', lw=0.7, alpha=0.8,
           label='reference T_D,ref - T_B,ref')
    a.set_ylabel('torque [N m]')
    a = ax['decel']
    # deceleration from the speed, over 0.2 s (a brake engineer's m/s^2; driving: negative)
    dt_med = float(np.median(np.diff(d['t']))) if t.size > 1 else 0.005
    w = max(1, int(round(0.2 / max(dt_med, 1e-4))))
    dec = np.full(t.size, np.nan)
    if t.size > 2 * w:
        dec[w:-w] = -(d['v'][2 * w:] - d['v'][:-2 * w]) / (d['t'][2 * w:] - d['t'][:-2 * w])
    a.plot(t, dec, 'C4', lw=1, label='deceleration -dv/dt (0.4 s difference)')
    a.axhline(0.0, color='0.5', lw=0.5)
    a.set_ylabel('deceleration\n[m/s^2]')
    if 'rail' in ax:
        a = ax['rail']
        a.fill_between(t, [track.creep_at(float(p)).mu0 for p in x_wheel], color='0.5',
                       alpha=0.35, step='post', label=f'mu0 under the wheel (track {track.name})')
        a.set_ylim(0, None)
        a.set_ylabel('rail mu0 [-]')
    # the controller's mode as a band: one coloured span per interval
    mode = np.asarray(d['mode']).astype(str)
    change = np.r_[0, np.nonzero(mode[1:] != mode[:-1])[0] + 1, mode.size]
    seen = {}
    a = ax['mode']
    for i0, i1 in zip(change[:-1], change[1:]):
        m = mode[i0]
        t1 = t[i1] if i1 < t.size else t[-1]
        seen[m] = a.axvspan(t[i0], t1, color=MODE_COLOURS.get(m, '0.5'), lw=0)
    a.set_yticks([])
    a.set_ylabel('mode', rotation=0, ha='right', va='center')
    a.legend(list(seen.values()), [m.replace('_', ' ') for m in seen], fontsize=8, ncol=1,
             loc='upper left', bbox_to_anchor=(1.01, 1.6))
    a.set_xlabel('time [s], simulated clock' if simulated
                 else "time [s] from the bag's first sample, wall clock")
    a.set_xlim(span[0], span[1] + 0.01 * (span[1] - span[0] + 1))
    for name, a in ax.items():
        if name != 'mode':
            a.grid(True, alpha=0.3)
            a.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    # the distance run on the top axis (the vehicle's, from the first sample)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (d['v'][1:] + d['v'][:-1]) * np.diff(d['t']))])
    if t.size > 1 and x[-1] > 0:
        xs = x + 1e-9 * np.arange(x.size)  # strictly increasing through standstill

        def to_x(tt):
            return np.interp(tt, t, xs)

        def to_t(xx):
            return np.interp(xx, xs, t)

        top = axs[0].secondary_xaxis('top', functions=(to_x, to_t))
        top.set_xlabel('distance run [m]')
    axs[0].set_title(_run_title(ns, run))
    return fig


# ---------------------------------------------------------------- export
COLUMNS = [
    't',
    'v',
    'omega',
    'R_omega',
    's',
    'v_s',
    'f_x',
    'demand',
    'T_D_ref',
    'T_B_ref',
    'T_D',
    'T_B',
    'mode',
]


def cmd_export(args) -> int:
    from ..bag.reader import read_bag, resample

    try:
        bag = read_bag(args.bag)
        _warn_skipped(bag)
        runs = _runs(bag, None)
    except BagError as exc:
        return _fail(exc)
    for ns, run in runs:
        if 'wheel/creep' not in run.series:
            return _fail(BagError(f"{ns}: missing topic wheel/creep (the table's time base)"))
    # t on the plots' axis: the simulated clock, or the wall clock from the earliest sample of
    # any SDBM of the bag; the stamps themselves (the epoch in wall time) in the last column
    origin = min(r.series['wheel/creep'].t[0] for _, r in runs)
    if origin < 1e6:  # a simulated clock starts near 0; the wall clock is ~1.7e9 s
        origin = 0.0
    for ns, run in runs:
        d = resample(run)
        out = _out(args.csv, ns, len(runs) > 1, '.csv')
        cols = [c for c in COLUMNS if c in d]
        from ..core.interface import TOPICS

        units = {'t': 's', **{f.column: f.unit for t in TOPICS for f in t.fields}}

        def num(x: float) -> str:  # 9 significant digits; no denormal noise such as 4.94e-324
            return '0' if abs(x) < 1e-12 else f'{x:.9g}'

        with open(out, 'w', newline='') as f:
            w = csv.writer(f)
            w.writerow([f'{c} [{units[c]}]' if units.get(c) else c for c in cols] + ['stamp [s]'])
            for i in range(d['t'].size):
                w.writerow(
                    [
                        d[c][i]
                        if c == 'mode'
                        else f'{d[c][i] - origin:.6f}'
                        if c == 't'
                        else num(float(d[c][i]))
                        for c in cols
                    ]
                    + [f'{d["t"][i]:.6f}']
                )
        print(f'wrote {out} ({d["t"].size} rows: {", ".join(cols)}, stamp)')
    return 0


# ---------------------------------------------------------------- check
def cmd_check(args) -> int:
    from ..bag.check import check_bag, Criteria
    from ..bag.reader import read_bag
    from ..core.errors import ConfigError

    try:
        crit = Criteria.from_file(args.criteria) if args.criteria else Criteria()
    except ConfigError as exc:
        return _fail(exc)
    try:
        bag = read_bag(args.bag)
        report = check_bag(bag, crit)
    except BagError as exc:
        return _fail(exc)
    _warn_skipped(bag)
    if args.json:
        print(json.dumps(_clean(report), indent=2))
    else:
        veh = report.get('vehicle')
        for r in report['sdbms']:
            print(f'{r["namespace"]}: {r["duration_s"]:.2f} s, {r["samples"]} samples')
            sp, kp, st = r['slide_protection'], r['skid_protection'], r['stopping']
            if sp:
                print(
                    f'  slide protection: s mean {sp["mean_s"]:.3f} (p5 {sp["p5_s"]:.3f}, p95 '
                    f'{sp["p95_s"]:.3f}), '
                    f'|s - s_R| mean {sp["mean_abs_error"]:.4f}, rms {sp["rms_error"]:.4f} '
                    f'over {sp["time_s"]:.2f} s'
                    + (' (too short to judge the tracking)'
                       if sp['time_s'] < report['criteria']['min_tracking_time'] else '')
                )
            if kp:
                print(
                    f'  skid protection: v_s mean {kp["mean_v_s"]:.3f} m/s, |v_s - v_s,R| mean '
                    f'{kp["mean_abs_error"]:.4f} m/s over {kp["time_s"]:.2f} s'
                    + (' (too short to judge the tracking)'
                       if kp['time_s'] < report['criteria']['min_tracking_time'] else '')
                )
            if st and st.get('time_s') is not None and not veh:  # a vehicle's: said once below
                print(
                    f'  stop from {st["v_onset_mps"]:.2f} m/s: {st["time_s"]:.2f} s, '
                    f'{st["distance_m"]:.1f} m'
                    + (
                        f' (ideal stop {st["ideal_distance_m"]:.1f} m: extension '
                        f'{100 * st["distance_extension"]:+.1f} %)'
                        if st.get('distance_extension') is not None
                        else ''
                    )
                )
            es = r.get('estimator')
            if es:
                print(
                    f'  speed estimator while braking: error mean {es["mean_error_mps"]:+.3f} m/s,'
                    f' max |error| {es["max_abs_error_mps"]:.3f} m/s, rms '
                    f'{es["rms_error_mps"]:.3f} m/s'
                )
            au = r['adhesion_utilisation']
            if au['mean'] is not None:
                print(
                    f'  adhesion utilisation {au["mean"]:.3f} (f_x / Polach peak of the rail '
                    'condition, '
                    f'from the {au["rail_condition_from"]})'
                )
            else:
                print(f'  adhesion utilisation: not measurable ({au["not_measurable"]})')
            ts = r['traction_share']
            if ts['mean'] is not None:
                print(f'  traction share in skid protection {ts["mean"]:.3f} (f_x / Polach '
                      'traction peak of the rail condition, from the '
                      f'{ts["rail_condition_from"]})')
            ca = r.get('command_activity') or {}
            if ca.get('step_p99_Nm') is not None:
                print(
                    f'  brake reference in slide protection: step p99 {ca["step_p99_Nm"]:.0f} '
                    f'N m, max {ca["step_max_Nm"]:.0f} N m, total variation '
                    f'{ca["total_variation_Nm_per_s"]:.0f} N m/s, at 0 '
                    f'{100 * ca["at_zero_share"]:.1f} % of the time; mode changes (checks left '
                    f'out) {ca["mode_changes"]}'
                )
            tk = r.get('track') or {}
            if tk.get('note'):
                print(f'  track: {tk["note"]}')
            for dr in tk.get('drops', []):
                rec = dr['recovery_s']
                print(
                    f'  track {tk["name"]}: drop at {dr["position_m"]:g} m (mu0 '
                    f'{dr["mu0_before"]:g} -> '
                    f'{dr["mu0_after"]:g}) met at t = {dr["t_s"]:.2f} s, {dr["v_mps"]:.1f} m/s; '
                    + (
                        'the rail carried the demand (the creepage stayed below s_R: nothing '
                        'to recover)'
                        if dr.get('not_needed')
                        else 'creepage '
                        + (
                            f'back in band after {rec:.2f} s'
                            if rec is not None
                            else 'never back in band'
                        )
                    )
                )
            se = r.get('scenario_end')
            if se:
                print(
                    f'  scenario ended at t = {se["t_s"]:.2f} s'
                    + (
                        f'; {se["recorded_after_s"]:.2f} s recorded after it (judged too: '
                        'standstill, brake applied)'
                        if se['recorded_after_s'] > 0.05
                        else ''
                    )
                )
            refs = r['references']
            print(
                '  references: '
                + ', '.join(
                    f'{name} {" -> ".join(f"{x:g}" for x in info["values"])}'
                    for name, info in refs.items()
                )
                + f' ({next(iter(refs.values()))["source"]})'
            )
            u = r['uic_share_s_above_0p1']
            if u['all_braking'] is not None:
                print(
                    f'  braking above cut-off with s > 0.1: {u["all_braking"]:.2%} of all, '
                    + (
                        f'{u["adhesion_limited"]:.2%} of adhesion-limited'
                        if u['adhesion_limited'] is not None
                        else 'none adhesion-limited'
                    )
                )
            tm = r.get('timing')
            if tm:
                lat = (
                    ''
                    if tm['loop_latency_p50_us'] is None
                    else f', loop latency p50 {tm["loop_latency_p50_us"]:.0f} us, p99 '
                    f'{tm["loop_latency_p99_us"]:.0f} us'
                )
                sched = f'; scheduler {tm["scheduling"]}' if tm.get('scheduling') else ''
                print(
                    f'  plant ticks: {tm["ticks"]}, late {tm["late_ticks"]}, missed '
                    f'{tm["missed_ticks"]}{lat}{sched}'
                )
            for node, eps in (r.get('faults') or {}).items():
                for e in eps[:5]:
                    print(
                        f'  fault episode {node}: {e["message"]} '
                        f'({e["end_s"] - e["start_s"] + 1:.0f} s)'
                    )
                if len(eps) > 5:
                    print(f'  ... {len(eps) - 5} more fault episodes of {node}')
            for v in r['verdicts']:
                val = v['value']
                val = f'{val:.4g}' if isinstance(val, float) else str(val)
                print(
                    f'  [{"PASS" if v["passed"] else "FAIL"}] {v["criterion"]}: {val} {v["unit"]} '
                    f'(limit {v["limit"]})'
                )
                sched = (r.get('timing') or {}).get('scheduling')
                if (v['criterion'] == 'plant ticks on time' and not v['passed'] and sched
                        and not sched.startswith('SCHED_FIFO')):
                    # say why a healthy loop may have missed its ticks (issue #19 point 3)
                    why = sched[len('default'):].strip()
                    print(
                        '         the plant ran on the default scheduler'
                        + (f' {why}' if why else '')
                        + ': other programs could delay its ticks (wall time on SCHED_FIFO: '
                        'sdbm launch --wall-time, docs/interface.md#timing)'
                    )
        if veh:
            _print_vehicle(veh)
        failed = [
            f'{r["namespace"]}: {v["criterion"]}'
            for r in report['sdbms']
            for v in r['verdicts']
            if not v['passed']
        ]
        print('PASSED' if not failed else 'FAILED: ' + '; '.join(failed))
    return 0 if report['passed'] else 1


def _print_vehicle(veh: dict) -> None:
    st = veh['stopping'] or {}
    stop = (
        f'stop from {st["v_onset_mps"]:.2f} m/s: {st["time_s"]:.2f} s, {st["distance_m"]:.1f} m'
        + (
            f' (ideal stop {st["ideal_distance_m"]:.1f} m: extension '
            f'{100 * st["distance_extension"]:+.1f} %)'
            if st.get('distance_extension') is not None
            else ''
        )
        if st.get('time_s') is not None
        else 'no stop in the bag'
    )
    print(f'vehicle ({veh["sdbms"]} SDBMs on one body): {stop}')
    locked = ', '.join(veh['wheels_locked'])
    print(f'  lock-ups: {veh["lockups"]}' + (f' ({locked})' if locked else ''))
    if veh['adhesion_utilisation_worst'] is not None:
        print(
            f'  adhesion utilisation, worst wheel: {veh["adhesion_utilisation_worst"]:.3f} '
            f'({veh["adhesion_utilisation_worst_at"]})'
        )
    if veh['traction_share_worst'] is not None:
        print(
            f'  traction share in skid protection, worst wheel: '
            f'{veh["traction_share_worst"]:.3f} ({veh["traction_share_worst_at"]})'
        )
    if veh['estimator_max_abs_error_mps'] is not None:
        print(
            f'  speed estimator, worst max |error|: {veh["estimator_max_abs_error_mps"]:.3f} m/s '
            f'({veh["estimator_max_abs_error_at"]})'
        )
    print(f'  SDBMs passing every criterion: {veh["sdbms_passed"]} of {veh["sdbms"]}')


# ---------------------------------------------------------------- repair
def cmd_repair(args) -> int:
    from ..bag.repair import repair

    try:
        rep = repair(args.bag)
    except BagError as exc:
        return _fail(exc)
    for f in rep['files']:
        print(
            f'{f["file"]}: {f["messages"]} messages recovered ({f.get("note", "")}); the original '
            'is kept as '
            f'{f["file"]}.damaged'
        )
    print(
        f'wrote {Path(args.bag) / "metadata.yaml"}: {rep["messages"]} messages on '
        f'{len(rep["topics"])} topics'
    )
    return 0
