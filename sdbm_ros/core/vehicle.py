"""
The n-th part vehicle model of one SDBM, eqs. (1)-(11), and its stiff integrator.

State is the vehicle velocity ``v`` [m/s] and the wheel angular velocity
``omega`` [rad/s].  Inputs are the actual driving torque ``T_D`` and brake
torque ``T_B`` [N m], both >= 0 (the SR drive only drives, the brake only
brakes, section 3.3).

Equations
---------
* eq. (1): dv/dt = -f_x g
* eq. (2): domega/dt = (R f_x k M g / n + T_D - T_B) / I_C
* eq. (3): v_s = v - R omega;  eq. (4): s = v_s / v
* eq. (9): lambda = 1 + I_C n / (M R^2)

Creepage near v = 0
-------------------
Eq. (4) is undefined at v = 0 (the paper: "s is only defined for v > 0").
The model uses the regularised creepage ``s = v_s / sqrt(v^2 + v_reg^2)``
with ``v_reg`` = 0.01 m/s by default.  For v >> v_reg this is eq. (4) to a
relative error of (v_reg/v)^2 / 2 (5e-5 at v = 1 m/s); at v = 0 it turns the
creep force into a very stiff but finite viscous law in v_s, so a wheel
spinning at standstill pushes the vehicle forward and a stopped, braked
vehicle has f_x = 0.  The price is stiffness: the stable creep pole at
standstill is about -g (1 + k/(lambda-1)) f_x'(0) / v_reg (~ -2e5 rad/s
for the paper's vehicle), which is why :func:`integrate` is L-stable.

Physical limits
---------------
* The brake is friction: it can hold the wheel, never turn it backwards.
  When omega = 0 and the brake torque exceeds what drive and creep force
  apply, the wheel is held (domega/dt = 0) and the transmitted brake torque
  is the static friction value.
* The vehicle stops at v = 0 and stays stopped under braking: with omega >= 0
  and v = 0 the creep force cannot pull backwards; v is clamped at 0.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Mapping

from .creep import creep_force_partials, PolachParams
from .errors import check_keys, ConfigError

G = 9.81  # m/s^2, acceleration of gravity


@dataclass(frozen=True)
class VehicleParams:
    """
    Parameters of the n-th part vehicle model (Fig. 3).

    Attributes
    ----------
    M : vehicle mass [kg]
    n : number of SDBMs [-]
    R : nominal wheel radius [m]
    lam : rotation factor lambda [-], eq. (9), > 1
    k : normal-force factor [-] (pitching during braking changes the load)
    g : acceleration of gravity [m/s^2]
    v_reg : creepage regularisation speed [m/s] (see module docstring)

    """

    M: float = 30000.0
    n: int = 4
    R: float = 0.46
    lam: float = 1.1
    k: float = 1.0
    g: float = G
    v_reg: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not math.isfinite(val)
            ):
                raise ConfigError(
                    f'vehicle parameter {f.name!r} must be a finite number, got {val!r}'
                )
        checks = [
            (self.M > 0, 'M (vehicle mass, kg) must be > 0'),
            (
                self.n >= 1 and float(self.n).is_integer(),
                'n (number of SDBMs) must be a whole number >= 1',
            ),
            (self.R > 0, 'R (wheel radius, m) must be > 0'),
            (self.lam > 1.0, 'lam (rotation factor, eq. 9) must be > 1: I_C > 0'),
            (self.k > 0, 'k (normal-force factor) must be > 0'),
            (self.g > 0, 'g must be > 0'),
            (self.v_reg > 0, 'v_reg (creepage regularisation, m/s) must be > 0'),
        ]
        for ok, msg in checks:
            if not ok:
                raise ConfigError(f'vehicle: {msg}, got {self}')

    @classmethod
    def from_inertia(cls, I_C: float, **kw) -> 'VehicleParams':
        """Build from the SDBM's moment of inertia I_C [kg m^2] instead of lambda (eq. 9)."""
        M = kw.get('M', cls.M)
        n = kw.get('n', cls.n)
        R = kw.get('R', cls.R)
        if I_C <= 0:
            raise ConfigError(f'vehicle: I_C (moment of inertia, kg m^2) must be > 0, got {I_C}')
        return cls(lam=1.0 + I_C * n / (M * R * R), **kw)

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str = 'vehicle') -> 'VehicleParams':
        """From a YAML mapping; accepts ``I_C`` in place of ``lam``."""
        check_keys(
            data,
            known={f.name for f in fields(cls)} | {'I_C'},
            where=where,
            what='vehicle parameter',
        )
        data = dict(data)
        try:
            if 'I_C' in data:
                if 'lam' in data:
                    raise ConfigError('give either I_C or lam, not both (they are tied by eq. 9)')
                return cls.from_inertia(data.pop('I_C'), **data)
            return cls(**data)
        except (ConfigError, TypeError) as exc:
            raise ConfigError(f'{where}: {exc}') from None

    @property
    def I_C(self) -> float:
        """SDBM moment of inertia [kg m^2] from eq. (9): (lambda - 1) M R^2 / n."""
        return (self.lam - 1.0) * self.M * self.R**2 / self.n

    @property
    def eta(self) -> float:
        """Return the factor eta = n / (M R (lambda - 1)) [1/(kg m)], eq. (34)."""
        return self.n / (self.M * self.R * (self.lam - 1.0))

    @property
    def creep_torque_gain(self) -> float:
        """R k M g / n [N m]: wheel torque per unit f_x, eq. (2)."""
        return self.R * self.k * self.M * self.g / self.n

    @property
    def rolling_torque_gain(self) -> float:
        """
        Brake torque per unit f_x of a wheel that rolls with the vehicle [N m] (eqs. 1, 2, 9).

        R k M g / n (1 + (lambda - 1) / k): part of the torque decelerates the wheel's own
        rotation.  The demand T asks the creep force T / this of the rail (the ideal stop's and
        ``bag check``'s yardstick).
        """
        return self.creep_torque_gain * (1.0 + (self.lam - 1.0) / self.k)


@dataclass(frozen=True)
class VehicleState:
    """v: vehicle velocity [m/s]; omega: wheel angular velocity [rad/s]."""

    v: float
    omega: float

    @classmethod
    def rolling(cls, v: float, vp: VehicleParams) -> 'VehicleState':
        """Pure rolling at speed v (v_s = 0)."""
        return cls(v=float(v), omega=float(v) / vp.R)

    @classmethod
    def from_creep_velocity(cls, v: float, v_s: float, vp: VehicleParams) -> 'VehicleState':
        """Build a state from the vehicle speed and creep velocity [m/s]."""
        return cls(v=float(v), omega=(float(v) - float(v_s)) / vp.R)


@dataclass(frozen=True)
class Kinematics:
    """
    Derived quantities of a state.

    Creep velocity v_s [m/s] (3), creepage s [-] (4), f_x [-] (12).
    """

    v_s: float
    s: float
    f_x: float


def creepage(v: float, v_s: float, v_reg: float) -> float:
    """Regularised creepage, eq. (4): v_s / sqrt(v^2 + v_reg^2)."""
    return v_s / math.sqrt(v * v + v_reg * v_reg)


def kinematics(x: VehicleState, vp: VehicleParams, cp: PolachParams) -> Kinematics:
    """Return the creep velocity, creepage and creep force coefficient of a state."""
    v_s, s, f = wheel_kinematics(x.v, x.omega, vp, cp)
    return Kinematics(v_s=v_s, s=s, f_x=f)


def wheel_kinematics(v: float, omega: float, vp: VehicleParams, cp: PolachParams):
    """Return (v_s [m/s], s [-], f_x [-]) of a wheel at omega [rad/s] on a body at v [m/s]."""
    v_s = v - vp.R * omega  # eq. (3)
    s = creepage(v, v_s, vp.v_reg)  # eq. (4), regularised
    f, _, _ = creep_force_partials(s, v_s, cp)
    return v_s, s, f


def _wheel(
    v: float,
    nu: float,
    w: float,
    T_D: float,
    T_B: float,
    vp: VehicleParams,
    cp: PolachParams,
    held: bool,
    decide: bool,
    jac: bool,
):
    """
    One wheel's part of eqs. (1)-(2): (f_x, domega/dt, held, df/dv, df/domega).

    ``held`` fixes the brake's friction mode unless ``decide``: True means the wheel is held at
    omega = 0 (domega/dt = 0), False means it turns and eq. (2) applies as is (also, smoothly,
    just past omega = 0, which the integrator needs inside a substep); ``decide`` decides from
    the state.  ``nu`` is the regularised speed sqrt(v^2 + v_reg^2).
    """
    R = vp.R
    v_s = v - R * w
    s = v_s / nu
    f, df_ds, df_dvs = creep_force_partials(s, v_s, cp)
    c = vp.creep_torque_gain
    net = c * f + T_D - T_B
    if decide:
        held = w <= 0.0 and net <= 0.0  # static friction: the brake holds the wheel
    dw = 0.0 if held else net / vp.I_C  # eq. (2)
    if not jac:
        return f, dw, held, 0.0, 0.0
    ds_dv = 1.0 / nu - v_s * v / (nu * nu * nu)
    fv = df_ds * ds_dv + df_dvs
    fw = -R * (df_ds / nu + df_dvs)
    return f, dw, held, fv, fw


def _rhs_wheels(v, ws, T_Ds, T_Bs, vp, cps, grade, helds, decide, jac, dws, hs, jvw, jwv, jww):
    """
    Right-hand side of the body (1) and n wheels (2); optional arrowhead Jacobian.

    The body carries the mean creep force of its wheels: dv/dt = -g (mean f_x,i + grade), so one
    wheel is the paper's n-th part model and n wheels on the same rail with the same torques are
    it exactly.  ``helds``: each wheel's friction mode (1.0 held), used unless ``decide`` (see
    :func:`_wheel`).  Writes domega_i into ``dws``, the modes into ``hs`` and the Jacobian's
    rows J_v,wi, J_wi,v, J_wi,wi into ``jvw``, ``jwv``, ``jww`` (with ``jac``); returns
    (dv, J_vv).  No allocation: the batch engine compiles it for its inner loop.
    """
    m = len(ws)
    nu = math.sqrt(v * v + vp.v_reg * vp.v_reg)
    g = vp.g
    fsum = 0.0
    jvv = 0.0
    k = vp.creep_torque_gain / vp.I_C
    for i in range(m):
        f, dw, h, fv, fw = _wheel(
            v, nu, ws[i], T_Ds[i], T_Bs[i], vp, cps[i], helds[i] != 0.0, decide, jac
        )
        fsum += f
        dws[i] = dw
        hs[i] = 1.0 if h else 0.0
        if jac:
            jvv -= g * fv / m
            jvw[i] = -g * fw / m
            jwv[i] = 0.0 if h else k * fv
            jww[i] = 0.0 if h else k * fw
    dv = -g * (fsum / m + grade)  # eq. (1), with the gradient's share of gravity
    return dv, jvv


def _rhs(
    v: float,
    w: float,
    T_D: float,
    T_B: float,
    vp: VehicleParams,
    cp: PolachParams,
    held: bool | None,
    jac: bool,
):
    """
    Right-hand side of eqs. (1)-(2) for one wheel; optional 2x2 Jacobian (row-major tuple).

    ``held`` as in :func:`_wheel` (None: decide from the state).  Returns (dv, domega, J, held).
    """
    r = new_work(1)
    dv, jvv = _rhs_wheels(
        v, [w], [T_D], [T_B], vp, [cp], 0.0, [1.0 if held else 0.0], held is None, jac,
        r[0], r[1], r[2], r[3], r[4],
    )
    if not jac:
        return dv, r[0][0], None, r[1][0] != 0.0
    return dv, r[0][0], (jvv, r[2][0], r[3][0], r[4][0]), r[1][0] != 0.0


def derivatives(
    x: VehicleState, T_D: float, T_B: float, vp: VehicleParams, cp: PolachParams
) -> tuple[float, float]:
    """(dv/dt [m/s^2], domega/dt [rad/s^2]) of eqs. (1)-(2) with the friction limits."""
    dv, dw, _, _ = _rhs(x.v, x.omega, max(T_D, 0.0), max(T_B, 0.0), vp, cp, None, False)
    return dv, dw


@dataclass(frozen=True)
class StepInfo:
    """What :func:`integrate` did: accepted/rejected substeps and a step-size hint [s]."""

    steps: int
    rejected: int
    h_next: float
    forced: bool = False  # the work bound was reached (see integrate)


@dataclass(frozen=True)
class Tolerances:
    """
    Local error tolerances of the adaptive integrator.

    rtol [-]; atol_v [m/s]; atol_omega [rad/s].  The defaults keep the
    global error on the paper's cases below 1e-4 relative (test_vehicle).
    """

    rtol: float = 1e-6
    atol_v: float = 1e-6
    atol_omega: float = 1e-6
    h_min: float = 1e-9
    max_substeps: int = 2000  # work bound per call (accepted + rejected); see integrate()


# : torques beyond this are refused by :func:`integrate` [N m] (a plant node bounds its inputs far
# lower)
TORQUE_LIMIT = 1e7


_D = 1.0 / (2.0 + math.sqrt(2.0))
_E32 = 6.0 + math.sqrt(2.0)


def integrate(
    x: VehicleState,
    T_D: float,
    T_B: float,
    dt: float,
    vp: VehicleParams,
    cp: PolachParams,
    *,
    h0: float | None = None,
    tol: Tolerances = Tolerances(),
    grade: float = 0.0,
) -> tuple[VehicleState, StepInfo]:
    """
    Advance one SDBM's state (the n-th part model) by ``dt`` [s], torques held (zero-order hold).

    :func:`integrate_wheels` with one wheel; ``grade`` [-] is the gradient (rise over run,
    > 0 uphill).
    """
    v, ws, info = integrate_wheels(
        x.v, [x.omega], [T_D], [T_B], dt, vp, [cp], h0=h0, tol=tol, grade=grade
    )
    return VehicleState(v=v, omega=ws[0]), info


def integrate_wheels(
    v: float,
    omegas,
    T_Ds,
    T_Bs,
    dt: float,
    vp: VehicleParams,
    cps,
    *,
    h0: float | None = None,
    tol: Tolerances = Tolerances(),
    grade: float = 0.0,
) -> tuple[float, list[float], StepInfo]:
    """
    Advance the body speed and every wheel by ``dt`` [s] with torques held constant.

    The body (eq. 1) carries the mean creep force of its wheels (each wheel carries M/n, eq. 2;
    the body feels them all); with one wheel this is the paper's n-th part model.  ``grade``
    [-] adds the gradient's share of gravity, g grade (rise over run, > 0 uphill; small angles).

    Method: the L-stable Rosenbrock pair of order 2(3) by Shampine and
    Reichelt (MATLAB's ode23s) with the analytic Jacobian (an arrowhead: the body couples to
    every wheel, the wheels only to the body, solved in closed form) and adaptive
    substeps.  L-stability keeps it stable at any step for the stiff creep
    pole (thousands of rad/s at low speed, see the module docstring); the
    error control keeps it accurate through the fast transients of a wheel
    that becomes unstable.  The substeps always end exactly at ``dt``.

    Inputs (the others as named):
    v, omegas : body speed [m/s] and the wheels' angular velocities [rad/s] at the start
    T_Ds, T_Bs : actual drive and brake torque per wheel [N m], clipped at 0
    cps : the creep-force set under each wheel
    dt : interval [s], > 0
    h0 : first substep to try [s]; pass the previous call's ``h_next``

    Returns
    -------
    (v, omegas at t + dt, StepInfo)

    Work bound: at most ``tol.max_substeps`` substeps.  Past the bound (never
    seen on physical input; a guard against a pathological corner such as a
    chain of lock crossings) the rest of the interval is done in one
    L-stable step without error control (stable at any step, first-order
    accurate), and ``StepInfo.forced`` says so.  Non-finite torques or state,
    or torques beyond ``TORQUE_LIMIT``, raise ValueError: they are not a
    physical input, and the caller (the plant node) refuses them.

    """
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f'integrate: dt must be > 0 s, got {dt}')
    m = len(omegas)
    if m < 1 or len(T_Ds) != m or len(T_Bs) != m or len(cps) != m:
        raise ValueError('integrate: one torque pair and one creep set per wheel')
    T_Ds = [max(float(t), 0.0) for t in T_Ds]
    T_Bs = [max(float(t), 0.0) for t in T_Bs]
    for T_D, T_B in zip(T_Ds, T_Bs):
        if not (T_D <= TORQUE_LIMIT and T_B <= TORQUE_LIMIT):  # also catches NaN
            raise ValueError(
                f'integrate: torques must be finite and <= {TORQUE_LIMIT:g} N m, got T_D={T_D}, '
                f'T_B={T_B}'
            )
    if not (math.isfinite(v) and all(math.isfinite(w) for w in omegas) and math.isfinite(grade)):
        raise ValueError(f'integrate: state is not finite: v={v}, omega={list(omegas)}')
    wk = new_work(m)
    for i in range(m):
        wk[W_WS][i], wk[W_TD][i], wk[W_TB][i] = float(omegas[i]), T_Ds[i], T_Bs[i]
    v, steps, rejected, h_next, forced = advance_wheels(
        float(v), m, float(dt), vp, list(cps), float(h0) if h0 else 0.0, tol, float(grade), wk,
    )
    info = StepInfo(steps=steps, rejected=rejected, h_next=h_next, forced=forced)
    return v, list(wk[W_WS]), info


#: rows of the integrator's work array (one column per wheel): the wheel speeds (in and out),
#: the torques, and the stages' scratch
(W_WS, W_TD, W_TB, W_WN, W_F0, W_F1, W_F2, W_HELD, W_FREE, W_JVW, W_JWV, W_JWW, W_B, W_C,
 W_D, W_K1, W_K2, W_K3, W_Y, W_R) = range(20)
WORK_ROWS = 20


def new_work(m: int):
    """Return a work array for :func:`advance_wheels`: rows of ``m`` zeros."""
    return [[0.0] * m for _ in range(WORK_ROWS)]


def advance_wheels(v, m, dt, vp, cps, h0, tol, grade, wk):
    """
    Advance the body and ``m`` wheels on checked input: :func:`integrate_wheels`'s method.

    The wheel speeds [rad/s] and the torques [N m] (clipped at 0) are rows ``W_WS``, ``W_TD`` and
    ``W_TB`` of the work array ``wk`` (:func:`new_work`); the new wheel speeds replace row
    ``W_WS``.  ``h0`` 0: no step-size hint.  Returns (v, accepted, rejected, h_next, forced).  It
    allocates nothing: the batch engine (:mod:`sdbm_ros.core.batch`) compiles this very
    function, so the nodes, the offline loops and the engine integrate alike.
    """
    ws, T_Ds, T_Bs, wn = wk[W_WS], wk[W_TD], wk[W_TB], wk[W_WN]
    f0w, f1w, f2w, held, free = wk[W_F0], wk[W_F1], wk[W_F2], wk[W_HELD], wk[W_FREE]
    jvw, jwv, jww, b, c, d = wk[W_JVW], wk[W_JWV], wk[W_JWW], wk[W_B], wk[W_C], wk[W_D]
    k1w, k2w, k3w, y, r = wk[W_K1], wk[W_K2], wk[W_K3], wk[W_Y], wk[W_R]
    t = 0.0
    h = min(h0 if h0 > 0.0 else dt, dt)
    steps = rejected = 0
    h_next = h
    rtol, atv, atw = tol.rtol, tol.atol_v, tol.atol_omega
    forced = False
    for i in range(m):
        free[i] = 0.0
    while t < dt:
        if steps + rejected >= tol.max_substeps and not forced:
            forced = True  # work bound reached: finish in one step, accepted whatever its error
            h = dt - t
        h_try = h
        last = forced or t + h >= dt * (1.0 - 1e-12)
        if last:
            h = dt - t
        # the friction mode is fixed for the whole substep, so the stages see smooth dynamics
        f0v, jvv = _rhs_wheels(v, ws, T_Ds, T_Bs, vp, cps, grade, free, True, True, f0w, held,
                               jvw, jwv, jww)
        # W = I - h d J (arrowhead), solved in closed form: eliminate each wheel, then the body
        hd = h * _D
        a = 1.0 - hd * jvv
        for i in range(m):
            b[i] = -hd * jvw[i]  # W[v, wi]
            c[i] = -hd * jwv[i]  # W[wi, v]
            d[i] = 1.0 - hd * jww[i]  # W[wi, wi]
        schur = a - _dot_over(b, c, d, m)
        k1v = _solve(f0v, f0w, b, c, d, schur, m, k1w)
        for i in range(m):
            y[i] = ws[i] + 0.5 * h * k1w[i]
        f1v, _ = _rhs_wheels(v + 0.5 * h * k1v, y, T_Ds, T_Bs, vp, cps, grade, held, False,
                             False, f1w, r, r, r, r)
        for i in range(m):
            r[i] = f1w[i] - k1w[i]
        x2v = _solve(f1v - k1v, r, b, c, d, schur, m, k2w)
        k2v = x2v + k1v
        for i in range(m):
            k2w[i] = k2w[i] + k1w[i]
        vn = v + h * k2v
        for i in range(m):
            wn[i] = ws[i] + h * k2w[i]
        f2v, _ = _rhs_wheels(vn, wn, T_Ds, T_Bs, vp, cps, grade, held, False, False, f2w, y, y,
                             y, y)
        for i in range(m):
            r[i] = f2w[i] - _E32 * (k2w[i] - f1w[i]) - 2.0 * (k1w[i] - f0w[i])
        k3v = _solve(f2v - _E32 * (k2v - f1v) - 2.0 * (k1v - f0v), r, b, c, d, schur, m, k3w)
        ev = h / 6.0 * (k1v - 2.0 * k2v + k3v)
        err = abs(ev) / (atv + rtol * max(abs(v), abs(vn)))
        for i in range(m):
            ew = h / 6.0 * (k1w[i] - 2.0 * k2w[i] + k3w[i])
            err = max(err, abs(ew) / (atw + rtol * max(abs(ws[i]), abs(wn[i]))))
        if forced:
            err = 0.0
        if (err <= 1.0 or h <= tol.h_min) and not forced and h > 10.0 * tol.h_min:
            # a wheel would turn backwards inside this step: the brake locks it at omega = 0
            # first.  Redo the step up to the earliest (secant) crossing time, so the next
            # substep starts held; no Zeno chain of tiny steps.
            cross = math.inf
            for i in range(m):
                if wn[i] < 0.0 and ws[i] > atw:
                    cross = min(cross, ws[i] / (ws[i] - wn[i]))
            if cross < math.inf:
                rejected += 1
                h = max(h * cross, tol.h_min)
                continue
        if err <= 1.0 or h <= tol.h_min:
            for i in range(m):
                if wn[i] <= atw and held[i] == 0.0 and T_Bs[i] > 0.0:
                    wn[i] = 0.0  # landed on the lock within tolerance
            t = dt if last else t + h
            # friction limits: projection onto v >= 0, omega >= 0 (see module docstring)
            v = vn if vn > 0.0 else 0.0
            for i in range(m):
                ws[i] = wn[i] if wn[i] > 0.0 else 0.0
            steps += 1
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.8 * err ** (-1.0 / 3.0)))
            h_next = max(h * fac, h_try) if last else h * fac
            h = h_next
        else:
            rejected += 1
            h = max(h * max(0.2, 0.8 * err ** (-1.0 / 3.0)), tol.h_min)
    return v, steps, rejected, min(h_next, dt), forced


def _rhs_wheel(v, w, T_D, T_B, vp, cp, grade, held, decide, jac):
    """
    :func:`_rhs_wheels` for one wheel, on scalars: (dv, domega, held, J_vv, J_vw, J_wv, J_ww).

    The same operations in the same order as the m-wheel form with m = 1 (``test_vehicle``
    checks the two integrators agree bit for bit).
    """
    nu = math.sqrt(v * v + vp.v_reg * vp.v_reg)
    g = vp.g
    k = vp.creep_torque_gain / vp.I_C
    f, dw, h, fv, fw = _wheel(v, nu, w, T_D, T_B, vp, cp, held, decide, jac)
    jvv = jvw = jwv = jww = 0.0
    if jac:
        jvv = 0.0 - g * fv / 1.0
        jvw = -g * fw / 1.0
        jwv = 0.0 if h else k * fv
        jww = 0.0 if h else k * fw
    dv = -g * ((0.0 + f) / 1.0 + grade)  # eq. (1), with the gradient's share of gravity
    return dv, dw, h, jvv, jvw, jwv, jww


def advance_wheel(v, w, T_D, T_B, dt, vp, cp, h0, tol, grade):
    """
    :func:`advance_wheels` for one SDBM (the paper's n-th part model), on scalars.

    Returns (v, omega, accepted, rejected, h_next, forced).  The same method, step for step and
    operation for operation (``test_vehicle`` holds the two to the same bits): without arrays
    the batch engine's inner loop runs about six times faster.
    """
    t = 0.0
    h = min(h0 if h0 > 0.0 else dt, dt)
    steps = rejected = 0
    h_next = h
    rtol, atv, atw = tol.rtol, tol.atol_v, tol.atol_omega
    forced = False
    while t < dt:
        if steps + rejected >= tol.max_substeps and not forced:
            forced = True  # work bound reached: finish in one step, accepted whatever its error
            h = dt - t
        h_try = h
        last = forced or t + h >= dt * (1.0 - 1e-12)
        if last:
            h = dt - t
        f0v, f0w, held, jvv, jvw, jwv, jww = _rhs_wheel(v, w, T_D, T_B, vp, cp, grade, False,
                                                        True, True)
        hd = h * _D
        a = 1.0 - hd * jvv
        b = -hd * jvw
        c = -hd * jwv
        d = 1.0 - hd * jww
        schur = a - (0.0 + b * c / d)
        k1v = (f0v - (0.0 + b * f0w / d)) / schur
        k1w = (f0w - c * k1v) / d
        f1v, f1w, _, _, _, _, _ = _rhs_wheel(v + 0.5 * h * k1v, w + 0.5 * h * k1w, T_D, T_B, vp,
                                             cp, grade, held, False, False)
        r = f1w - k1w
        x2v = (f1v - k1v - (0.0 + b * r / d)) / schur
        k2w = (r - c * x2v) / d
        k2v = x2v + k1v
        k2w = k2w + k1w
        vn = v + h * k2v
        wn = w + h * k2w
        f2v, f2w, _, _, _, _, _ = _rhs_wheel(vn, wn, T_D, T_B, vp, cp, grade, held, False, False)
        r = f2w - _E32 * (k2w - f1w) - 2.0 * (k1w - f0w)
        k3v = (f2v - _E32 * (k2v - f1v) - 2.0 * (k1v - f0v) - (0.0 + b * r / d)) / schur
        k3w = (r - c * k3v) / d
        ev = h / 6.0 * (k1v - 2.0 * k2v + k3v)
        err = abs(ev) / (atv + rtol * max(abs(v), abs(vn)))
        ew = h / 6.0 * (k1w - 2.0 * k2w + k3w)
        err = max(err, abs(ew) / (atw + rtol * max(abs(w), abs(wn))))
        if forced:
            err = 0.0
        if (err <= 1.0 or h <= tol.h_min) and not forced and h > 10.0 * tol.h_min:
            # a wheel would turn backwards inside this step: the brake locks it at omega = 0
            # first (see advance_wheels)
            if wn < 0.0 and w > atw:
                rejected += 1
                h = max(h * min(math.inf, w / (w - wn)), tol.h_min)
                continue
        if err <= 1.0 or h <= tol.h_min:
            if wn <= atw and not held and T_B > 0.0:
                wn = 0.0  # landed on the lock within tolerance
            t = dt if last else t + h
            v = vn if vn > 0.0 else 0.0
            w = wn if wn > 0.0 else 0.0
            steps += 1
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.8 * err ** (-1.0 / 3.0)))
            h_next = max(h * fac, h_try) if last else h * fac
            h = h_next
        else:
            rejected += 1
            h = max(h * max(0.2, 0.8 * err ** (-1.0 / 3.0)), tol.h_min)
    return v, w, steps, rejected, min(h_next, dt), forced


def _dot_over(b, c, d, m):
    """Return sum(b_i c_i / d_i), in order (the arrowhead's Schur complement)."""
    acc = 0.0
    for i in range(m):
        acc += b[i] * c[i] / d[i]
    return acc


def _solve(rv, rw, b, c, d, schur, m, xw):
    """Solve the arrowhead system W x = r in closed form: return x_v, write x_wi into ``xw``."""
    xv = (rv - _dot_over(b, rw, d, m)) / schur
    for i in range(m):
        xw[i] = (rw[i] - c[i] * xv) / d[i]
    return xv


class VehicleSim:
    """
    One body and its n wheels, advanced interval by interval.

    The step that the vehicle simulator node and the offline loop
    (:func:`sdbm_ros.core.closed_loop.simulate_vehicle`) share, so both advance the same state
    in the same order: the creep-force set under each wheel, the mean gradient, the coupled
    integration (:func:`integrate_wheels`), then each wheel's angle (the encoder's input), the
    distance run, and the rail conditioning of sliding wheels.  ``rail`` is a
    :class:`sdbm_ros.core.track.RailState` (or None: every wheel on ``creep``, level track);
    ``offsets`` are the wheels' distances behind the vehicle's front [m].
    """

    def __init__(self, vp: VehicleParams, n: int, v0: float, creep: PolachParams,
                 rail=None, offsets=None):
        self.vp, self.n, self.creep, self.rail = vp, int(n), creep, rail
        self.offsets = [float(o) for o in offsets] if offsets else [0.0] * self.n
        self.v = float(v0)
        self.ws = [self.v / vp.R] * self.n
        self.angles = [0.0] * self.n  # wheel angles [rad]
        self.pos = 0.0  # distance run by the vehicle's front [m]
        self.h: float | None = None  # the integrator's next step size
        self.forced = 0  # intervals where the integrator's work bound was reached

    def creeps(self) -> list[PolachParams]:
        """Return the creep-force set under every wheel."""
        if self.rail is None:
            return [self.creep] * self.n
        return [self.rail.creep_at(self.pos - o) for o in self.offsets]

    def kinematics(self, cps: list[PolachParams] | None = None) -> list[Kinematics]:
        """Return every wheel's creep velocity, creepage and creep force, eqs. (3)-(4)."""
        cps = self.creeps() if cps is None else cps
        return [kinematics(VehicleState(self.v, w), self.vp, c) for w, c in zip(self.ws, cps)]

    def grade(self) -> float:
        """Return the mean gradient under the wheels as rise over run [-]."""
        if self.rail is None:
            return 0.0
        return sum(self.rail.grade_at(self.pos - o) for o in self.offsets) / self.n

    def advance(self, T_D, T_B, dt: float, kins: list[Kinematics] | None = None) -> StepInfo:
        """
        Advance by ``dt`` s with the torques held (raises ValueError on non-finite input).

        ``kins``: the wheels' kinematics at the interval's start when the caller has them.
        """
        cps = self.creeps()
        kins = self.kinematics(cps) if kins is None else kins
        v, ws, info = integrate_wheels(
            self.v, self.ws, T_D, T_B, dt, self.vp, cps, h0=self.h, grade=self.grade()
        )
        self.h = info.h_next
        step = 0.5 * (self.v + v) * dt  # trapezoidal distance, as the angles
        for i in range(self.n):
            self.angles[i] += 0.5 * (self.ws[i] + ws[i]) * dt
            if self.rail is not None:
                o = self.offsets[i]
                self.rail.wheel_passed(self.pos - o, self.pos + step - o, kins[i].s)
        self.pos += step
        self.v, self.ws = v, ws
        self.forced += int(bool(info.forced))
        return info
