"""``sdbm analyze poles`` and ``sdbm analyze design``: sections 4-5 as design tools."""

from __future__ import annotations

from dataclasses import replace
import json
import math
from pathlib import Path
import sys

import numpy as np

from .argtypes import count
from ..core import linear as lin
from ..core.config import config_path, load_yaml
from ..core.creep import NAMED_SETS, PolachParams
from ..core.design import (
    DesignSpec,
    load_design_config,
    nonlinear_tracking,
    open_loop,
    suggest_loop,
    verify_loop,
)
from ..core.param_specs import read_params_file, vehicle_from


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _clean(x):
    """JSON-safe: inf/nan -> None, numpy -> python."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# ---------------------------------------------------------------- poles
def add_poles(sub) -> None:
    p = sub.add_parser(
        'poles',
        help='sigma bounds (42)-(46) and the unstable pole range (47) over a parameter box',
        description='Pole variation over uncertain rail conditions: sigma_min(v), sigma_max(v) '
        '(eqs. 42-46), checked against a brute-force search of the box, the pole range '
        '(47), and the full Polach slope against approximation (40).',
    )
    p.add_argument(
        '--box', default=None, help='parameter box YAML (default: config/box_slippery.yaml)'
    )
    p.add_argument(
        '--params',
        default=None,
        help='node parameter file for the vehicle (default: config/sdbm.yaml)',
    )
    p.add_argument(
        '--speeds',
        type=count(2, 1000),
        default=12,
        help="speeds in the table (log-spaced over the box's v)",
    )
    p.add_argument(
        '-o', '--output', default='poles.png', help="plot of s_P(v) for the box's corners"
    )
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_poles)


def cmd_poles(args) -> int:
    box_file = args.box or config_path('box_slippery.yaml')
    box = lin.ParameterBox.from_mapping(load_yaml(box_file), where=str(box_file))
    vp = vehicle_from(read_params_file(args.params or config_path('sdbm.yaml'))['plant'])
    c = vp.g / (vp.lam - 1.0)
    vs = np.geomspace(box.v[0], box.v[1], args.speeds)
    rows = []
    for v in vs:
        bmin, bmax, amin, amax = lin.sigma_brute_force(float(v), box)
        rows.append(
            {
                'v_mps': float(v),
                'sigma_min': float(lin.sigma_min(v, box)),
                'sigma_max': float(lin.sigma_max(v, box)),
                'brute_sigma_min': bmin,
                'brute_sigma_max': bmax,
                'pole_min_rad_s': c * float(lin.sigma_min(v, box)),
                'pole_max_rad_s': c * float(lin.sigma_max(v, box)),
                'worst_case': lin.worst_sigma_params(float(v), box),
            }
        )
    p_lo, p_hi = lin.pole_range(box, vp)
    # where does (15) hold? full Polach slope vs eq. (40) at the box's creep corners
    approx = []
    for mu0 in box.mu0:
        for A in box.A:
            for B in box.B:
                cp = PolachParams(mu0=mu0, A=A, B=B)
                for v in (box.v[0], 5.0, 20.0):
                    # operating creepages inside the box only (eq. 15 is meant for s >= 0.1)
                    for s0 in sorted({box.s0[0], 0.5 * (box.s0[0] + box.s0[1]), box.s0[1]}):
                        sa = float(lin.sigma_approx(v, s0, mu0, A, B, 1.0))
                        sf = float(lin.sigma_full(v, s0, cp, 1.0))
                        approx.append(
                            {
                                'mu0': mu0,
                                'A': A,
                                'B': B,
                                'v_mps': v,
                                's0': s0,
                                'sigma_eq40': sa,
                                'sigma_full': sf,
                                'rel_diff': (sf - sa) / sa if sa else None,
                            }
                        )
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    vv = np.geomspace(box.v[0], box.v[1], 200)
    for corner in box.corners():
        ax[0].plot(
            vv,
            c
            * lin.sigma_approx(
                vv, corner['s0'], corner['mu0'], corner['A'], corner['B'], corner['k']
            ),
            color='0.6',
            lw=0.7,
        )
    ax[0].plot(vv, c * lin.sigma_min(vv, box), 'b', lw=2, label='g/(l-1) sigma_min(v), eq. (42)')
    ax[0].plot(vv, c * lin.sigma_max(vv, box), 'r', lw=2, label='g/(l-1) sigma_max(v), eq. (45)')
    ax[0].set_xscale('log')
    ax[0].set_yscale('log')
    ax[0].set_xlabel('v [m/s]')
    ax[0].set_ylabel('unstable pole s_P [rad/s], eq. (36)')
    ax[0].set_title(f'pole range (47): [{p_lo:.3g}, {p_hi:.3g}] rad/s; grey: box corners')
    ax[0].legend(fontsize=8)
    ax[0].grid(True, which='both', alpha=0.3)
    s = np.linspace(0.005, 0.6, 300)
    for name in ('fig6', 'fig7'):
        cp = NAMED_SETS[name]
        for v in (5.0, 20.0):
            (ln,) = ax[1].plot(
                s, lin.sigma_full(v, s, cp, 1.0), label=f'{name}, v={v:g}: full (12)-(13)'
            )
            ax[1].plot(
                s, lin.sigma_from_eq40(v, s, cp, 1.0), '--', color=ln.get_color(), label='eq. (40)'
            )
    ax[1].axvline(0.1, color='k', lw=0.5)
    ax[1].axhline(0, color='k', lw=0.5)
    ax[1].set_xlabel('operating creepage s0 [-]')
    ax[1].set_ylabel('sigma(v), eq. (33), k = 1')
    ax[1].set_title('full Polach slope vs approximation (40)')
    ax[1].set_ylim(-0.5, 0.2)
    ax[1].legend(fontsize=7)
    ax[1].grid(True, alpha=0.3)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches='tight')
    plt.close(fig)
    result = {
        'box': box.as_dict(),
        'vehicle': {'lam': vp.lam, 'g': vp.g},
        'v_T_mps': lin.transition_speed(box),
        'pole_range_rad_s': [p_lo, p_hi],
        'table': rows,
        'approximation_check': approx,
        'output': str(out),
    }
    if args.json:
        print(json.dumps(_clean(result), indent=2))
        return 0
    print(f'box {box_file}: ' + ', '.join(f'{k}={v}' for k, v in box.as_dict().items()))
    print(
        f'pole range over the run, eq. (47): [{p_lo:.4g}, {p_hi:.4g}] rad/s  (v_T = '
        f'{lin.transition_speed(box):.3g} m/s, eq. 43)'
    )
    print(
        f'{"v [m/s]":>8} {"sig_min":>9} {"brute":>9} {"sig_max":>9} {"brute":>9} {"pole_max":>9}  '
        'worst corner'
    )
    for r in rows:
        w = r['worst_case']
        print(
            f'{r["v_mps"]:8.3f} {r["sigma_min"]:9.5f} {r["brute_sigma_min"]:9.5f} '
            f'{r["sigma_max"]:9.5f} '
            f'{r["brute_sigma_max"]:9.5f} {r["pole_max_rad_s"]:9.3f}  mu0={w["mu0"]} A={w["A"]} '
            f'B={w["B"]:.3g} k={w["k"]} s0={w["s0"]}'
        )
    bad = [a for a in approx if a['rel_diff'] is not None and abs(a['rel_diff']) > 0.1]
    print(
        "approximation (15)/(40) vs full curve at the box's creep corners, 3 speeds and s0 in the "
        'box: '
        f'{len(approx) - len(bad)} of {len(approx)} points within 10 %'
    )
    for a in sorted(bad, key=lambda a: -abs(a['rel_diff']))[:3]:
        print(
            f'  off by {a["rel_diff"]:+.0%} at mu0={a["mu0"]:g} A={a["A"]:g} B={a["B"]:g} '
            f'v={a["v_mps"]:.3g} m/s '
            f's0={a["s0"]:g}: sigma full {a["sigma_full"]:.4g}, eq. (40) {a["sigma_eq40"]:.4g}'
        )
    print(f'wrote {out}')
    return 0


# ---------------------------------------------------------------- design
def add_design(sub) -> None:
    p = sub.add_parser(
        'design',
        help='check (or suggest) the WSP/WKP controllers over the box and speed range',
        description='For the controller parameters of a design config: closed-loop poles, '
        'stability, gain and phase margins and bandwidth against the worst pole, '
        'for both loops, at every speed of the range and every corner of the box, '
        'at the node rate with the pipeline delay; plus the steady-state error of '
        'the nonlinear closed loop. Exit code 0 when both loops pass, 1 otherwise.',
    )
    p.add_argument(
        '--config', default=None, help='design config YAML (default: config/design.yaml)'
    )
    p.add_argument('--json', action='store_true', help='print the report as JSON')
    p.add_argument(
        '--plot', metavar='DIR', default=None, help='write Bode, Nyquist and pole plots into DIR'
    )
    p.add_argument(
        '--suggest',
        action='store_true',
        help='search K_R, T_V, T meeting the requirements; print YAML',
    )
    p.add_argument(
        '--no-nonlinear', action='store_true', help='skip the nonlinear steady-state check'
    )
    p.set_defaults(func=cmd_design)


def design_report(spec: DesignSpec, setup, check, *, nonlinear: bool = True) -> dict:
    report = {
        'rate_hz': spec.controller.rate_hz,
        'loop_delay_samples': spec.loop_delay,
        'box': spec.box.as_dict(),
        'requirements': vars(spec.req),
        'actuators': {'T_Drive_s': spec.drive.tau, 'T_Brake_s': spec.brake.tau},
        'pole_range_rad_s': list(lin.pole_range(spec.box, spec.vehicle)),
        'loops': {},
    }
    reps = {}
    for kind in ('wsp', 'wkp'):
        rep = verify_loop(kind, spec)
        reps[kind] = rep
        summ = rep.summary(spec.req)
        if nonlinear:
            track = {}
            for name in check.sets:
                cp = NAMED_SETS[name]
                dem = check.brake_demand if kind == 'wsp' else check.drive_demand
                track[name] = nonlinear_tracking(setup, cp, kind, dem)
                loop = getattr(setup.controller, kind)
                if loop.T_I > 0:  # the same loop without its integrator, for comparison
                    lead_only = replace(
                        setup,
                        controller=replace(setup.controller, **{kind: replace(loop, T_I=0.0)}),
                    )
                    track[name + ' (lead only, T_I = 0)'] = nonlinear_tracking(
                        lead_only, cp, kind, dem
                    )
            summ['steady_state'] = track
        report['loops'][kind] = summ
    report['passed'] = all(r.passed for r in reps.values())
    return report, reps


def cmd_design(args) -> int:
    cfg = args.config or config_path('design.yaml')
    spec, setup, check = load_design_config(cfg)
    if args.suggest:
        out = {}
        for kind in ('wsp', 'wkp'):
            try:
                lp, rep = suggest_loop(kind, spec, progress=_suggest_progress(kind))
            except RuntimeError as exc:
                print(f'# {exc}')
                return 1
            out[kind] = {
                k: (float(f'{float(v):.4g}') if isinstance(v, float) else v)
                for k, v in lp.as_dict().items()
            }
            pm = rep.summary(spec.req)['min_phase_margin_deg']
            print(
                f'# {kind}: verified over the box and {spec.n_v} speeds: worst-case phase margin '
                f'{pm:.1f} deg'
            )
        print('/**/controller:\n  ros__parameters:')
        for kind, d in out.items():
            print(f'    {kind}: {{' + ', '.join(f'{k}: {v}' for k, v in d.items()) + '}')
        return 0
    report, reps = design_report(spec, setup, check, nonlinear=not args.no_nonlinear)
    if args.plot:
        report['plots'] = _plots(spec, reps, Path(args.plot))
    if args.json:
        print(json.dumps(_clean(report), indent=2))
    else:
        _print_report(report, cfg)
        for f in report.get('plots', []):
            print(f'wrote {f}')
    return 0 if report['passed'] else 1


def _suggest_progress(kind: str):
    """
    Progress on stderr of a --suggest search.

    In place on a terminal, a line per tenth otherwise.
    """
    import time

    tty = sys.stderr.isatty()
    t0 = time.monotonic()
    shown = [-1]

    def cb(done: int, total: int) -> None:
        tenth = done * 10 // total
        if tty:
            sys.stderr.write(
                f'\r\033[Ksuggest {kind.upper()}: {done}/{total} candidates checked '
                f'({time.monotonic() - t0:.0f} s)' + ('\n' if done == total else '')
            )
        elif tenth != shown[0]:
            shown[0] = tenth
            sys.stderr.write(
                f'suggest {kind.upper()}: {done}/{total} candidates checked '
                f'({time.monotonic() - t0:.0f} s)\n'
            )
        sys.stderr.flush()

    return cb


def _print_report(report: dict, cfg) -> None:
    lo, hi = report['pole_range_rad_s']
    print(
        f'design check of {cfg}: {report["rate_hz"]:g} Hz, loop delay '
        f'{report["loop_delay_samples"]} samples, '
        f'T_Drive {report["actuators"]["T_Drive_s"]} s, '
        f'T_Brake {report["actuators"]["T_Brake_s"]} s'
    )
    print(f'unstable pole range over the box (47): [{lo:.3g}, {hi:.3g}] rad/s')
    for kind, s in report['loops'].items():
        name = {'wsp': 'WSP (creepage, braking)', 'wkp': 'WKP (creep velocity, driving)'}[kind]
        w = s['worst_case']
        c = s['controller']
        print(
            f'\n{name}: K_R={c["K_R"]:g} T_V={c["T_V"]:g} T={c["T"]:g} T_I={c["T_I"]:g} '
            f'schedule={c["schedule"]}'
            + (f' (v_ref={c["v_ref"]:g})' if c['schedule'] == 'speed' else '')
        )
        print(
            f'  {"PASS" if s["passed"] else "FAIL"}: {s["points_checked"]} points checked, '
            f'{s["failures"]} fail'
        )
        where = f'v = {w["v"]:.3g} m/s, corner ' + ', '.join(
            f'{k}={v:.3g}' if isinstance(v, (int, float)) else f'{k}: {v} Polach'
            for k, v in w['params'].items()
        )
        if not w['stable']:
            print(
                f'  UNSTABLE at {where}: pole s_P = {w["pole"]:.3g} rad/s, closed-loop |z|max = '
                f'{w["max_pole_radius"]:.4f}'
            )
        else:
            gm = (
                min(x for x in (w['gain_margin_up_db'], w['gain_margin_down_db']) if x is not None)
                if (w['gain_margin_up_db'] is not None or w['gain_margin_down_db'] is not None)
                else float('inf')
            )
            print(
                f'  worst case at {where}: s_P = {w["pole"]:.3g} rad/s, phase margin '
                f'{w["phase_margin_deg"]:.1f} deg, '
                f'gain margin +{w["gain_margin_up_db"]:.1f}/-{w["gain_margin_down_db"]:.1f} dB '
                f'(min {gm:.1f}), '
                f'crossover {w["crossover_rad_s"]:.3g} rad/s, closed-loop bandwidth '
                f'{w["bandwidth_rad_s"]:.3g} rad/s'
            )
            cl = sorted(w['closed_loop_poles_s'], key=lambda z: -z[0])[:4]
            print(
                '  dominant closed-loop poles there [rad/s]: '
                + ', '.join(
                    f'{re:.3g}{im:+.3g}j' if abs(im) > 1e-9 else f'{re:.3g}' for re, im in cl
                )
            )
            print(
                '  bandwidth above the worst pole g/(lambda-1) sigma_max(v_min) = '
                f'{s["worst_pole_rad_s"]:.3g} rad/s: '
                f'{"yes" if s["bandwidth_above_worst_pole"] else "NO"}'
            )
        for set_name, t in s.get('steady_state', {}).items():
            if not t.get('active'):
                print(f'  steady state on {set_name}: protection not active in the check run')
            else:
                unit = '' if kind == 'wsp' else ' m/s'
                for band, b in ((None, t), ('low_speed', t.get('low_speed'))):
                    if not b or not b.get('samples'):
                        continue
                    rng = (
                        ''
                        if band is None and kind == 'wkp'
                        else (
                            f' ({b["v_range_mps"][0]:.3g}-{b["v_range_mps"][1]:.3g} m/s)'
                            if band
                            else f' (above {t["low_speed"]["v_range_mps"][1]:.3g} m/s)'
                        )
                    )
                    print(
                        f'  steady state on {set_name}{rng}: mean error '
                        f'{b["mean_error"]:+.4f}{unit}, '
                        f'mean |error| {b["mean_abs_error"]:.4f}{unit}, max |error| '
                        f'{b["max_abs_error"]:.4f}{unit}'
                    )
    print(f'\n{"PASSED" if report["passed"] else "FAILED"}')


def _plots(spec: DesignSpec, reps: dict, out: Path) -> list[str]:
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    files = []

    def save(fig, name):
        f = out / name
        fig.savefig(f, dpi=100, bbox_inches='tight')
        plt.close(fig)
        files.append(str(f))

    from ..core.design import nyquist_count

    Ts = spec.Ts
    w = np.logspace(-1, math.log10(math.pi / Ts * 0.999), 4000)
    z = np.exp(1j * w * Ts)
    name = {'wsp': 'WSP (creepage)', 'wkp': 'WKP (creep velocity)'}
    # Bode of the worst case, with crossover and margins marked
    fig, ax = plt.subplots(2, 2, figsize=(13, 8), sharex='col')
    for j, (kind, rep) in enumerate(reps.items()):
        wc = rep.worst
        num, den = open_loop(kind, wc.v, wc.pole, spec)
        L = np.polyval(num, z) / np.polyval(den, z)
        mag = 20 * np.log10(np.abs(L))
        ph = np.degrees(np.unwrap(np.angle(L)))
        ph -= 360.0 * np.round(
            (ph[np.argmin(np.abs(mag))] + 180.0) / 360.0 - 0.5
        )  # -180 line near crossover
        ax[0, j].semilogx(w, mag, 'b', label='|L(e^(j omega T))|')
        ax[0, j].axhline(0, color='k', lw=0.6)
        ax[1, j].semilogx(w, ph, 'b', label='arg L')
        ax[1, j].axhline(-180, color='k', lw=0.6)
        for a in ax[:, j]:
            a.axvline(math.pi / Ts, color='0.5', ls=':', lw=0.8)
        ix = np.nonzero(np.diff(np.sign(mag)))[0]
        for i in ix:  # gain crossover(s) and the phase margin there, interpolated on the grid
            f = mag[i] / (mag[i] - mag[i + 1])
            wx = math.exp(math.log(w[i]) + f * (math.log(w[i + 1]) - math.log(w[i])))
            phx = ph[i] + f * (ph[i + 1] - ph[i])
            ax[0, j].plot(wx, 0, 'ro')
            pm = 180.0 + phx
            ax[1, j].plot([wx, wx], [-180, phx], 'r-', lw=2)
            ax[1, j].annotate(
                f'PM {pm:.1f} deg\nat {wx:.3g} rad/s',
                (wx, phx),
                textcoords='offset points',
                xytext=(8, 4),
                color='r',
                fontsize=8,
            )
        iy = np.nonzero(np.diff(np.sign(ph + 180.0)))[0]
        for (
            i
        ) in iy:  # phase crossings: how far the gain may rise (|L| < 1 there) or fall (|L| > 1)
            g = -mag[i]
            ax[0, j].plot([w[i], w[i]], [0, mag[i]], 'g-', lw=2)
            ax[0, j].annotate(
                f'GM {g:+.1f} dB',
                (w[i], mag[i]),
                textcoords='offset points',
                xytext=(6, -12),
                color='g',
                fontsize=8,
            )
            ax[1, j].plot(w[i], -180, 'go')
        gm_txt = (
            f'GM up {wc.gain_margin_up_db:+.1f} dB, down -{wc.gain_margin_down_db:.1f} dB'
            if wc.gain_margin_up_db is not None
            else ''
        )
        ax[0, j].set_title(
            f'{name[kind]}, worst case v = {wc.v:.3g} m/s, s_P = {wc.pole:.3g} rad/s\n'
            f'PM {wc.phase_margin_deg:.1f} deg, {gm_txt}'
            if wc.phase_margin_deg is not None
            else f'{name[kind]}, worst case v = {wc.v:.3g} m/s',
            fontsize=9,
        )
        ax[0, j].set_ylabel('gain |L| [dB]')
        ax[1, j].set_ylabel('phase arg L [deg]')
        ax[1, j].set_xlabel('omega [rad/s] (dotted: Nyquist frequency pi/T)')
        ax[0, j].plot([], [], 'ro', label='gain crossover; red bar: phase margin')
        ax[0, j].plot([], [], 'g-', lw=2, label='gain margin at a -180 deg crossing')
        ax[0, j].legend(fontsize=7, loc='lower left')
        for a in ax[:, j]:
            a.grid(True, which='both', alpha=0.3)
    fig.suptitle(
        'Open loop L = controller (54) x z^-d x actuator x plant (35)/(38), sampled; the loop is '
        'open-loop unstable, so the gain may neither rise nor fall too far',
        fontsize=9,
    )
    save(fig, 'bode_worst_case.png')
    # Nyquist of the worst case with the encirclement count the criterion needs
    fig, ax = plt.subplots(1, 2, figsize=(14, 7), constrained_layout=True)
    for j, (kind, rep) in enumerate(reps.items()):
        wc = rep.worst
        num, den = open_loop(kind, wc.v, wc.pole, spec)
        L = np.polyval(num, z) / np.polyval(den, z)
        cnt = nyquist_count(num, den)
        ax[j].plot(L.real, L.imag, 'b', label='L(e^(j omega T)), omega > 0')
        ax[j].plot(L.real, -L.imag, 'b--', lw=0.7, label='omega < 0 (mirror)')
        ax[j].plot([-1], [0], 'r+', ms=14, mew=2, label='-1')
        th = np.linspace(0, 2 * np.pi, 200)
        ax[j].plot(
            -1 + np.cos(th) * 0.5,
            np.sin(th) * 0.5,
            color='r',
            lw=0.5,
            ls=':',
            label='|1 + L| = 0.5',
        )
        ax[j].set_xlim(-4, 2)
        ax[j].set_ylim(-3, 3)
        ax[j].set_aspect('equal')
        ok = 'stable' if cnt['Z'] == 0 else 'UNSTABLE'
        ax[j].set_title(
            f'Nyquist {name[kind]}, worst case v = {wc.v:.3g} m/s\n'
            f'P = {cnt["P"]} open-loop poles on or outside |z| = 1\n'
            f'N = {cnt["N"]} counter-clockwise encirclement(s) of -1\n'
            f'Z = P - N = {cnt["Z"]} closed-loop poles outside ({ok})',
            fontsize=9,
        )
        ax[j].set_xlabel('Re L')
        ax[j].set_ylabel('Im L')
        ax[j].legend(fontsize=7, loc='lower right')
        ax[j].grid(True, alpha=0.3)
    save(fig, 'nyquist_worst_case.png')
    # closed-loop poles over the box and the speeds, coloured by speed, with a zoom on z = 1
    from matplotlib.colors import LogNorm

    norm = LogNorm(vmin=spec.box.v[0], vmax=spec.box.v[1])
    cmap = plt.cm.viridis
    fig, ax = plt.subplots(2, 2, figsize=(13, 11), constrained_layout=True)
    th = np.linspace(0, 2 * np.pi, 400)
    for j, (kind, rep) in enumerate(reps.items()):
        zs, vs = [], []
        for v in sorted({p.v for p in rep.points}):
            for pr in (p for p in rep.points if p.v == v):
                num, den = open_loop(kind, pr.v, pr.pole, spec)
                r = np.roots(np.polyadd(den, num))
                zs.extend(r)
                vs.extend([v] * r.size)
        zs, vs = np.asarray(zs), np.asarray(vs)
        for row, (lim, title) in enumerate(((1.15, 'all'), (None, 'zoom near z = 1'))):
            a = ax[row, j]
            a.plot(np.cos(th), np.sin(th), 'k', lw=0.7, label='unit circle (stability limit)')
            sc = a.scatter(zs.real, zs.imag, c=vs, cmap=cmap, norm=norm, s=4)
            a.set_aspect('equal')
            if lim:
                a.set_xlim(-lim, lim)
                a.set_ylim(-lim, lim)
            else:
                a.set_xlim(0.85, 1.02)
                a.set_ylim(-0.085, 0.085)
            a.set_xlabel('Re z')
            a.set_ylabel('Im z')
            a.set_title(
                f'{name[kind]}: closed-loop poles ({title})\nat every speed and box corner, '
                f'max |z| = {np.abs(zs).max():.4f}',
                fontsize=9,
            )
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7, loc='lower left')
    # one colour scale (the same speeds for both loops), along the whole right edge
    fig.colorbar(sc, ax=ax.ravel().tolist(), location='right', shrink=0.95, aspect=40,
                 label='vehicle speed v [m/s] (colour)')
    save(fig, 'closed_loop_poles.png')
    return files


def add_parsers(sub) -> None:
    add_poles(sub)
    add_design(sub)
