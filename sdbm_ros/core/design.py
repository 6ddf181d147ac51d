"""
Controller design check over the whole parameter box and speed range.

For each protection loop the sampled open loop is

    L(z) = C(z) * z^-d * Lag(z) * WR(z)

* C(z): the controller exactly as implemented (:func:`controller_tf_z`):
  Tustin lead (54), optional integral action, optional speed schedule;
* z^-d: the pipeline delay of the topic graph, d whole samples;
* Lag(z) = (1 - a) z / (z - a), a = exp(-Ts/tau): the actuator node's exact
  lag (eqs. 19/20, 48/49);
* WR(z): zero-order-hold equivalent of eta_v / (s - s_P), eq. (35) with
  eta_v = eta / v (WSP, creepage) or eq. (38) with eta_v = eta (WKP,
  creep velocity); s_P from eq. (36) with sigma from (33)/(40).

Both loops are written with a positive plant gain: the WSP plant G_SL (51)
is positive and the controller acts on s_R - s; the WKP plant G_SK (50) is
negative and the controller acts on v_s - v_s,R.  Closed-loop poles are the
roots of den(L) + num(L); stability means all inside the unit circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np

from .actuators import ActuatorParams
from .controller import controller_tf_z, ControllerParams, LoopParams
from .linear import ParameterBox, pole, sigma_approx, sigma_full, sigma_max, worst_sigma_params
from .vehicle import VehicleParams


@dataclass(frozen=True)
class Requirements:
    """What a loop must meet at every point: phase margin [deg] and gain margin [dB]."""

    phase_margin_deg: float = 30.0  # minimum phase margin [deg]
    gain_margin_db: float = 3.0  # minimum gain margin, both directions [dB]


@dataclass(frozen=True)
class DesignSpec:
    """Everything the design check needs: vehicle, actuators, controller, box, delay."""

    vehicle: VehicleParams
    drive: ActuatorParams
    brake: ActuatorParams
    controller: ControllerParams
    box: ParameterBox
    loop_delay: int = 1  # samples (sdbm_ros.core.schedule.LOOP_DELAY_SAMPLES)
    n_v: int = 40  # speed grid points (log-spaced over box.v)
    req: Requirements = field(default_factory=Requirements)

    @property
    def Ts(self) -> float:
        """Return the controller sample interval [s]."""
        return self.controller.Ts


def plant_z(kind: str, v: float, p: float, spec: DesignSpec) -> tuple[np.ndarray, np.ndarray]:
    """z^-d Lag(z) WR(z) of loop ``kind`` ('wsp' or 'wkp') at speed v and pole p [rad/s]."""
    Ts = spec.Ts
    vp = spec.vehicle
    c = vp.eta / v if kind == 'wsp' else vp.eta
    phi = math.exp(p * Ts)
    gam = c * (phi - 1.0) / p if abs(p) > 1e-12 else c * Ts
    tau = (spec.brake if kind == 'wsp' else spec.drive).tau
    a = math.exp(-Ts / tau) if tau > 0 else 0.0
    num = np.array([(1.0 - a) * gam, 0.0])  # (1-a) z * gam
    den = np.convolve([1.0, -a], [1.0, -phi])
    den = np.convolve(den, np.r_[1.0, np.zeros(spec.loop_delay)])
    return num, den


def loop_params(kind: str, spec: DesignSpec) -> LoopParams:
    """Return the loop ``kind`` ('wsp' or 'wkp') of the spec's controller."""
    return spec.controller.wsp if kind == 'wsp' else spec.controller.wkp


def open_loop(kind: str, v: float, p: float, spec: DesignSpec, loop: LoopParams | None = None):
    """Return (num, den) in z of the sampled open loop at speed v and pole p [rad/s]."""
    loop = loop or loop_params(kind, spec)
    cn, cd = controller_tf_z(loop, v, spec.Ts)
    pn, pd = plant_z(kind, v, p, spec)
    return np.convolve(cn, pn), np.convolve(cd, pd)


def nyquist_count(num, den, r: float = 1.0 - 1e-7) -> dict:
    """
    Count for the discrete Nyquist criterion of L = num/den (polynomials in z).

    The open loop may be unstable.

    ``P``: open-loop poles outside the contour |z| = r (just inside the unit circle, so poles on
    it,
    such as an integrator at z = 1, count as outside); ``N``: counter-clockwise encirclements of -1
    by
    L(r e^(j theta)), theta from -pi to pi, counted numerically (winding of 1 + L); ``Z``:
    closed-loop
    poles outside, from the roots.  The argument principle gives N = P - Z; stability needs Z = 0,
    i.e. N = P encirclements.
    """
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    P = int(np.sum(np.abs(np.roots(den)) >= r))
    Z = int(np.sum(np.abs(closed_loop_poles(num, den)) >= r))
    # dense near theta = 0 and pi, where poles on the real axis make L change fast
    g = np.geomspace(1e-9, np.pi, 20000)
    th = np.concatenate([-g[::-1], g])
    z = r * np.exp(1j * th)
    w = 1.0 + np.polyval(num, z) / np.polyval(den, z)
    N = int(round((np.unwrap(np.angle(w))[-1] - np.unwrap(np.angle(w))[0]) / (2 * np.pi)))
    return {'P': P, 'N': N, 'Z': Z}


def closed_loop_poles(num, den, k: float = 1.0) -> np.ndarray:
    """Return the closed-loop poles in z of num/den with the loop gain scaled by k."""
    return np.roots(np.polyadd(den, k * np.asarray(num)))


def _stable_gains(num, den, ks: np.ndarray) -> np.ndarray:
    """
    Return whether the closed loop of num/den is stable (every pole inside |z| = 1) at each gain.

    The Schur-Cohn recursion on den + k num, all gains at once: with p(z) of degree n, the
    reflection coefficient r = p(0) / (leading coefficient) must have |r| < 1, and the
    polynomial (p(z) - r p*(z)) / z of degree n - 1 (p* the reversed coefficients) must be
    stable in turn.  The same verdict as the roots' largest radius below 1 (:func:`numpy.roots`),
    without a root.
    """
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    ks = np.atleast_1d(np.asarray(ks, float))
    size = max(num.size, den.size)
    c = (np.pad(den, (size - den.size, 0))[None, :]
         + ks[:, None] * np.pad(num, (size - num.size, 0))[None, :])
    stable = np.ones(ks.size, dtype=bool)
    lead = c[:, 0] != 0.0
    if not lead.all():  # a leading coefficient that vanishes: the roots decide
        for j in np.nonzero(~lead)[0]:
            stable[j] = np.max(np.abs(np.roots(c[j])), initial=0.0) < 1.0
    rows = np.nonzero(lead)[0]
    c = c[rows]
    ok = np.ones(rows.size, dtype=bool)
    with np.errstate(divide='ignore', invalid='ignore'):
        while c.shape[1] > 1:
            r = c[:, -1] / c[:, 0]
            ok &= np.abs(r) < 1.0
            c = (c - r[:, None] * c[:, ::-1])[:, :-1]
    stable[rows] = ok
    return stable


def _gain_limit(num, den, up: bool) -> float:
    """
    Factor by which the loop gain can change (up or down) before instability.

    The loop gain 1 is stable (the caller checked).  Factors 2, 4, ... 2^40 (or 1/2, 1/4, ...)
    find the first unstable power of two; five refinements of 64 log-spaced factors each within
    the bracket then find its first unstable factor to 2^(-30) of a power of two: the smallest
    change that destabilises, also where stability returns at larger factors.
    """
    sign = 1.0 if up else -1.0
    e = np.arange(1.0, 41.0)
    unstable = ~_stable_gains(num, den, 2.0 ** (sign * e))
    if not unstable.any():
        return math.inf if up else 0.0
    i = int(np.argmax(unstable))
    lo, hi = (e[i - 1] if i else 0.0), e[i]
    for _ in range(5):
        grid = lo + (hi - lo) * np.arange(1, 65) / 64.0
        grid[-1] = hi  # unstable: the first unstable point exists
        unstable = ~_stable_gains(num, den, 2.0 ** (sign * grid))
        j = int(np.argmax(unstable))
        lo, hi = (grid[j - 1] if j else lo), grid[j]
    return float(2.0 ** (sign * lo))


@dataclass
class PointResult:
    """The analysis of one loop at one speed and box point: stability and margins."""

    kind: str
    v: float
    pole: float  # rad/s, continuous-time s_P
    params: dict  # the box point (mu0, A, B, k, s0)
    stable: bool
    max_pole_radius: float
    phase_margin_deg: float | None = None
    gain_margin_up_db: float | None = None
    gain_margin_down_db: float | None = None
    crossover_rad_s: float | None = None
    bandwidth_rad_s: float | None = None
    poles_s: list = field(default_factory=list)  # closed-loop poles mapped to s = ln(z)/Ts [rad/s]

    def ok(self, req: Requirements) -> bool:
        """Return True if the point is stable and meets the margin requirements."""
        return (
            self.stable
            and self.phase_margin_deg is not None
            and self.phase_margin_deg >= req.phase_margin_deg
            and self.gain_margin_up_db is not None
            and self.gain_margin_down_db is not None
            and min(self.gain_margin_up_db, self.gain_margin_down_db) >= req.gain_margin_db
        )

    def as_dict(self) -> dict:
        """Return the point as a JSON-ready mapping (infinities as None)."""
        d = {
            k: getattr(self, k)
            for k in (
                'kind',
                'v',
                'pole',
                'params',
                'stable',
                'max_pole_radius',
                'phase_margin_deg',
                'gain_margin_up_db',
                'gain_margin_down_db',
                'crossover_rad_s',
                'bandwidth_rad_s',
            )
        }
        d['closed_loop_poles_s'] = [[float(z.real), float(z.imag)] for z in self.poles_s]
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }


def analyse_point(
    kind: str,
    v: float,
    params: dict,
    spec: DesignSpec,
    *,
    margins: bool = True,
    loop: LoopParams | None = None,
) -> PointResult:
    """Analyse loop ``kind`` at speed v and box point ``params``: poles, margins, bandwidth."""
    if params.get('slope') == 'full':
        # the adaptive reference's range (|s0| < 0.1, up to the peak and the rising side), where
        # approximation (15) does not hold: the full Polach slope (12)-(13), which passes zero
        # at the peak (the open-loop pole passes the origin) and turns the plant stable below it
        from .creep import PolachParams

        cp = PolachParams(mu0=params['mu0'], A=params['A'], B=params['B'],
                          KA=params.get('KA', 250.0), KS=params.get('KS', 100.0))
        sig = float(sigma_full(v, params['s0'], cp, params['k']))
    else:
        sig = float(
            sigma_approx(v, params['s0'], params['mu0'], params['A'], params['B'], params['k'])
        )
    p = float(pole(sig, spec.vehicle))
    num, den = open_loop(kind, v, p, spec, loop)
    zp = closed_loop_poles(num, den)
    rad = float(np.max(np.abs(zp)))
    res = PointResult(kind=kind, v=v, pole=p, params=params, stable=rad < 1.0, max_pole_radius=rad)
    with np.errstate(divide='ignore', invalid='ignore'):
        res.poles_s = list(np.log(zp.astype(complex)) / spec.Ts)
    if margins and res.stable:
        _margins(res, num, den, spec.Ts)
    return res


def _margins(res: PointResult, num, den, Ts: float) -> None:
    w = np.logspace(-2, math.log10(math.pi / Ts * 0.999), 3000)
    z = np.exp(1j * w * Ts)
    L = np.polyval(num, z) / np.polyval(den, z)
    mag = np.abs(L)
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    pms = []
    for i in cross:
        # interpolate the crossover in log|L|
        f = (0.0 - math.log(mag[i])) / (math.log(mag[i + 1]) - math.log(mag[i]))
        wc = w[i] * (w[i + 1] / w[i]) ** f
        Lc = np.polyval(num, np.exp(1j * wc * Ts)) / np.polyval(den, np.exp(1j * wc * Ts))
        pm = (math.degrees(np.angle(Lc)) + 180.0 + 180.0) % 360.0 - 180.0
        pms.append((pm, wc))
    if pms:
        pm, wc = min(pms)
        res.phase_margin_deg, res.crossover_rad_s = float(pm), float(max(x[1] for x in pms))
    else:
        res.phase_margin_deg = math.inf
    up = _gain_limit(num, den, True)
    down = _gain_limit(num, den, False)
    res.gain_margin_up_db = 20 * math.log10(up) if math.isfinite(up) else math.inf
    res.gain_margin_down_db = -20 * math.log10(down) if down > 0 else math.inf
    T = L / (1.0 + L)
    t0 = abs(T[0])
    below = np.nonzero(np.abs(T) < t0 / math.sqrt(2.0))[0]
    res.bandwidth_rad_s = float(w[below[0]]) if below.size else float(w[-1])


def speed_grid(spec: DesignSpec) -> np.ndarray:
    """Return the log-spaced speeds [m/s] the check uses over the box's range."""
    lo, hi = spec.box.v
    return np.geomspace(lo, hi, spec.n_v) if hi > lo else np.array([lo])


@dataclass
class LoopReport:
    """The check of one loop over the box and the speeds: every point, the worst, failures."""

    kind: str
    loop: LoopParams
    points: list[PointResult]  # every (v, box point) checked
    worst: PointResult  # failing point, or the point of least phase margin
    worst_pole: float  # rad/s, g/(lambda-1) sigma_max(v_min), eq. (47)
    passed: bool
    failures: list[PointResult]

    def summary(self, req: Requirements) -> dict:
        """Return the report as a JSON-ready mapping (controller, worst case, failures)."""
        w = self.worst
        bw_ok = w.bandwidth_rad_s is not None and w.bandwidth_rad_s > self.worst_pole
        return {
            'loop': self.kind,
            'controller': self.loop.as_dict(),
            'passed': self.passed,
            'points_checked': len(self.points),
            'failures': len(self.failures),
            'worst_pole_rad_s': self.worst_pole,
            'bandwidth_above_worst_pole': bw_ok,
            'worst_case': w.as_dict(),
            'min_phase_margin_deg': min(
                (p.phase_margin_deg for p in self.points if p.phase_margin_deg is not None),
                default=None,
            ),
        }


def _pm(p: 'PointResult') -> float:
    """Return the phase margin of a point for sorting (no margin: +inf)."""
    return p.phase_margin_deg if p.phase_margin_deg is not None else math.inf


def verify_loop(
    kind: str,
    spec: DesignSpec,
    loop: LoopParams | None = None,
    *,
    n_v: int | None = None,
    adaptive: bool = True,
) -> LoopReport:
    """
    Check one loop at every speed of the grid and every corner of the box.

    (and the sigma_max point; with ``adaptive`` and an adhesion-seeking creepage reference, every
    corner at five creepages of its range below the box, with the full Polach slope).
    """
    loop = loop or loop_params(kind, spec)
    sp = spec if n_v is None else replace(spec, n_v=n_v)
    corners = list(spec.box.corners())
    # the adaptive reference's creepage range below the box's (eq. 15 needs s0 >= 0.1): every
    # corner of the rail at creepages from the seeking law's lowest reference up to the box
    seek = spec.controller.seek_b if kind == 'wsp' else None
    extra = []
    if adaptive and seek is not None and seek.enabled and seek.lo < spec.box.s0[0]:
        for s0 in np.geomspace(seek.lo, spec.box.s0[0], 6)[:-1]:
            extra += [{**c, 's0': float(s0), 'slope': 'full'} for c in corners]
    points: list[PointResult] = []
    for v in speed_grid(sp):
        v = float(v)
        cand = corners + [worst_sigma_params(v, spec.box)] + extra
        res = [analyse_point(kind, v, c, spec, margins=False, loop=loop) for c in cand]
        # margins where they matter: the extreme poles and anything unstable
        order = np.argsort([r.pole for r in res])
        for i in {int(order[0]), int(order[-1])}:
            res[i] = analyse_point(kind, v, cand[i], spec, margins=True, loop=loop)
        points.extend(res)
    fails = [
        p
        for p in points
        if not p.stable or (p.phase_margin_deg is not None and not p.ok(spec.req))
    ]
    if fails:
        worst = max(
            (p for p in fails if not p.stable), key=lambda p: p.max_pole_radius, default=None
        ) or min(fails, key=_pm)
    else:
        worst = min(
            (p for p in points if p.phase_margin_deg is not None), key=_pm
        )
    c = spec.vehicle.g / (spec.vehicle.lam - 1.0)
    return LoopReport(
        kind=kind,
        loop=loop,
        points=points,
        worst=worst,
        worst_pole=float(c * sigma_max(spec.box.v[0], spec.box)),
        passed=not fails,
        failures=fails,
    )


def suggest_loop(
    kind: str, spec: DesignSpec, *, n_v: int = 8, seed: int = 0, n_random: int = 40, progress=None
) -> tuple[LoopParams, LoopReport]:
    """
    Search K_R, T_V, T (T_I and the schedule kept) for the largest worst-case phase margin.

    ``progress(done, total)``, when given, is called after every candidate checked.

    A coarse log grid, then a random refinement around the best; the result is
    verified on the full grid.  Raises RuntimeError if nothing meets the requirements.
    """
    base = loop_params(kind, spec)
    rng = np.random.default_rng(seed)

    total = 1 + 5 * 5 * 3 + n_random + 1
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(min(done[0], total), total)

    def score(lp: LoopParams) -> float:
        tick()
        # the search over the box alone; the final check below adds the adaptive range
        rep = verify_loop(kind, spec, lp, n_v=n_v, adaptive=False)
        if any(not p.stable for p in rep.points):
            return -1e9 + -sum(p.max_pole_radius for p in rep.points if not p.stable)
        pm = min(_pm(p) for p in rep.points if p.phase_margin_deg is not None)
        gm = min(
            min(p.gain_margin_up_db, p.gain_margin_down_db)
            for p in rep.points
            if p.gain_margin_up_db is not None and p.gain_margin_down_db is not None
        )
        return min(pm - spec.req.phase_margin_deg, 5.0 * (gm - spec.req.gain_margin_db))

    best, best_s = base, score(base)
    Ts = spec.Ts
    for K in base.K_R * np.geomspace(0.25, 4.0, 5):
        for TV in np.geomspace(0.01, 0.5, 5):
            for ratio in (0.1, 0.25, 0.5):
                if (
                    TV * ratio < Ts
                ):  # keep the lag pole below the Nyquist frequency's neighbourhood
                    continue
                try:
                    lp = replace(base, K_R=float(K), T_V=float(TV), T=float(TV * ratio))
                except Exception:  # noqa: BLE001 - invalid combination
                    continue
                s = score(lp)
                if s > best_s:
                    best, best_s = lp, s
    for _ in range(n_random):
        f = np.exp(rng.normal(0, 0.25, 3))
        try:
            lp = replace(
                best,
                K_R=float(best.K_R * f[0]),
                T_V=float(best.T_V * f[1]),
                T=float(max(Ts, min(best.T * f[2], best.T_V * f[1] * 0.9))),
            )
        except Exception:  # noqa: BLE001
            continue
        s = score(lp)
        if s > best_s:
            best, best_s = lp, s
    rep = verify_loop(kind, spec, best)
    done[0] = total - 1
    tick()
    if not rep.passed:
        raise RuntimeError(
            f'{kind}: no K_R, T_V, T found that meets phase margin '
            f'{spec.req.phase_margin_deg} deg '
            f'and gain margin {spec.req.gain_margin_db} dB over the box; best worst-case '
            f'phase margin {rep.summary(spec.req)["min_phase_margin_deg"]}'
        )
    return best, rep


# ------------------------------------------------------ nonlinear tracking
def nonlinear_tracking(
    setup, cp, kind: str, demand: float, *, settle: float = 1.0, v_split: float = 2.0
) -> dict:
    """
    Steady-state tracking error of one loop with the nonlinear core model in closed loop.

    WSP: braking with ``demand`` [N m] from v = 20 m/s to a stop; WKP: driving
    with ``demand`` from v = 1 m/s for 15 s.  The error is taken over the samples
    where the loop limits, from ``settle`` s after it first did (WSP: above
    ``v_split``; the band from the cut-off speed up to ``v_split`` is reported
    apart as ``low_speed``, where the creepage loop's gain K_R eta / v is
    highest and its error differs).  Returns mean/mean-abs/max-abs error
    (s - s_R or v_s - v_s,R).
    """
    from .closed_loop import simulate
    from .scenario import DemandStep, Scenario

    p = setup.controller
    if kind == 'wsp':
        # to a standstill held 1 s, at most 80 s (a stop of the shipped sets takes 20-26 s;
        # nothing after it is in slide protection)
        stop = Scenario(name='design_wsp', creep=cp, v0=20.0,
                        demand=(DemandStep(t=0.0, torque=-demand),), standstill_hold=1.0,
                        max_duration=80.0)
        tr = simulate(setup, cp, -demand, v0=20.0, duration=80.0, scenario=stop)
        active = tr.mode == 'slide_protection'
        err = tr.s - tr.s_ref  # against the reference the loop used (fixed or adaptive)
        bands = {'': tr.v > v_split, 'low_speed': (tr.v > p.v_cutoff) & (tr.v <= v_split)}
    else:
        tr = simulate(setup, cp, demand, v0=1.0, duration=15.0)
        active = tr.mode == 'skid_protection'
        err = tr.v_s - tr.v_s_ref
        bands = {'': np.ones_like(active)}
    if not active.any():
        return {'active': False}
    t_on = tr.t[np.argmax(active)]
    out: dict = {'active': True}
    for band, extra in bands.items():
        sel = active & (tr.t >= t_on + settle) & extra
        e = err[sel]
        stats: dict[str, float] = {'samples': int(sel.sum())}
        if sel.any():
            stats.update(
                mean_error=float(e.mean()),
                mean_abs_error=float(np.abs(e).mean()),
                max_abs_error=float(np.abs(e).max()),
            )
        if band:
            out[band] = {'v_range_mps': [float(p.v_cutoff), float(v_split)], **stats}
        else:
            out.update(stats)
    return out


# ------------------------------------------------------------ config file
@dataclass(frozen=True)
class NonlinearCheck:
    """Steady-state tracking runs with the nonlinear model: creep sets and demands."""

    sets: tuple[str, ...] = ('fig6', 'fig7')
    brake_demand: float = 4000.0
    drive_demand: float = 6000.0


def load_design_config(path) -> tuple[DesignSpec, 'object', NonlinearCheck]:
    """Read a design config (see config/design.yaml) -> (DesignSpec, SdbmSetup, NonlinearCheck)."""
    from pathlib import Path

    from .closed_loop import SdbmSetup
    from .config import load_yaml
    from .errors import check_keys, ConfigError
    from .param_specs import actuator_from, controller_from, read_params_files, vehicle_from

    path = Path(path)
    data = load_yaml(path)
    check_keys(
        data,
        known=(
            'params',
            'box',
            'loop_delay_samples',
            'speed_points',
            'requirements',
            'nonlinear_check',
            'controller',
        ),
        required=('params', 'box'),
        where=str(path),
    )
    rel = lambda p: (path.parent / p) if not Path(p).is_absolute() else Path(p)  # noqa: E731
    # one parameter file or a list applied in order (as several --params-file: the later wins)
    plist = data['params'] if isinstance(data['params'], list) else [data['params']]
    if not plist or not all(isinstance(x, str) for x in plist):
        raise ConfigError(
            f'{path}: params must name a parameter file or a list of them, got {data["params"]!r}'
        )
    vals = read_params_files([rel(x) for x in plist])
    if isinstance(data.get('controller'), dict):  # inline overrides of the controller's parameters
        from .param_specs import flatten, node_values

        vals['controller'] = node_values(
            'controller',
            {**vals['controller'], **flatten(data['controller'])},
            where=f'{path}: controller',
        )
    rates = {n: vals[n]['rate_hz'] for n in ('plant', 'brake', 'drive', 'controller')}
    if len(set(rates.values())) != 1:
        raise ConfigError(
            f'{path}: the design assumes one rate for plant, actuators and controller, got {rates}'
        )
    box_data = load_yaml(rel(data['box']))
    box = ParameterBox.from_mapping(box_data, where=str(rel(data['box'])))
    # "graph": the delay of the node graph's scheduling (sdbm_ros.core.schedule), one sample
    d = data.get('loop_delay_samples', 'graph')
    if d == 'graph':
        from .schedule import LOOP_DELAY_SAMPLES

        d = LOOP_DELAY_SAMPLES
    if not isinstance(d, int) or isinstance(d, bool) or d < 0:
        raise ConfigError(f'{path}: loop_delay_samples must be a whole number >= 0, got {d!r}')
    n_v = data.get('speed_points', 40)
    if not isinstance(n_v, int) or n_v < 1:
        raise ConfigError(f'{path}: speed_points must be a whole number >= 1, got {n_v!r}')
    rq = data.get('requirements', {}) or {}
    try:
        req = Requirements(**{k: float(v) for k, v in rq.items()})
    except TypeError:
        raise ConfigError(
            f'{path}: requirements takes phase_margin_deg and gain_margin_db, got {sorted(rq)}'
        ) from None
    nc = data.get('nonlinear_check', {}) or {}
    try:
        check = NonlinearCheck(
            sets=tuple(nc.get('sets', ('fig6', 'fig7'))),
            brake_demand=float(nc.get('brake_demand', 4000.0)),
            drive_demand=float(nc.get('drive_demand', 6000.0)),
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'{path}: nonlinear_check: {exc}') from None
    vp = vehicle_from(vals['plant'])
    ctrl = controller_from(vals['controller'])
    drive = actuator_from(vals['drive'], where='drive')
    brake = actuator_from(vals['brake'], where='brake')
    spec = DesignSpec(
        vehicle=vp,
        drive=drive,
        brake=brake,
        controller=ctrl,
        box=box,
        loop_delay=d,
        n_v=n_v,
        req=req,
    )
    setup = SdbmSetup(vehicle=vp, drive=drive, brake=brake, controller=ctrl, loop_delay=d)
    return spec, setup, check
