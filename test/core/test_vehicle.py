"""Tier (a): vehicle model eqs. (1)-(11) and the stiff integrator against scipy Radau."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from sdbm_ros.core.creep import creep_force, NAMED_SETS
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.vehicle import derivatives, integrate, kinematics, VehicleParams, VehicleState

VP = VehicleParams()  # the paper's vehicle: M=30000, n=4, R=0.46, lambda=1.1, k=1


def test_rotation_factor_and_inertia_eq9():
    assert VP.I_C == pytest.approx(0.1 * 30000 * 0.46**2 / 4)
    back = VehicleParams.from_inertia(VP.I_C)
    assert back.lam == pytest.approx(1.1)
    assert VehicleParams.from_mapping({'I_C': 158.7, 'M': 30000.0}).lam == pytest.approx(
        1 + 158.7 * 4 / (30000 * 0.46**2)
    )
    assert VP.eta == pytest.approx(4 / (30000 * 0.46 * 0.1))  # eq. (34)


def test_bad_vehicle_parameters_are_named():
    with pytest.raises(ConfigError, match='lam'):
        VehicleParams(lam=1.0)
    with pytest.raises(ConfigError, match='either I_C or lam'):
        VehicleParams.from_mapping({'I_C': 100.0, 'lam': 1.2})
    with pytest.raises(ConfigError, match='unknown vehicle parameter.*mass'):
        VehicleParams.from_mapping({'mass': 1.0})


def test_creep_velocity_dynamics_match_eq10_and_eq11():
    cp = NAMED_SETS['fig6']
    x = VehicleState(v=15.0, omega=30.0)
    k = kinematics(x, VP, cp)
    dv, dw = derivatives(x, 1200.0, 300.0, VP, cp)
    dvs = dv - VP.R * dw  # eq. (5)
    eq10 = -k.f_x * VP.g * (1 + VP.k / (VP.lam - 1)) - VP.eta * (1200.0 - 300.0)
    assert dvs == pytest.approx(eq10, rel=1e-12)
    ds = (dv * (1 - k.s) - VP.R * dw) / x.v  # eq. (7)
    eq11 = (-k.f_x * VP.g * (1 + VP.k / (VP.lam - 1) - k.s) - VP.eta * (1200.0 - 300.0)) / x.v
    assert ds == pytest.approx(eq11, rel=1e-6)  # rel error of the regularisation (v_reg/v)^2


# ---------------------------------------------------------------- reference
def _ref_rhs(held, TD, TB, cp):
    """Eqs. (1)-(2) written again from the vector creep force, independent of the core's _rhs."""

    def f(t, y):
        v, w = y
        v_s = v - VP.R * w
        s = v_s / math.sqrt(v * v + VP.v_reg**2)
        fx = float(creep_force(s, v_s, cp))
        dw = 0.0 if held else (VP.R * fx * VP.k * VP.M / VP.n * VP.g + TD - TB) / VP.I_C
        return [-fx * VP.g, dw]

    return f


def radau_reference(x0, TD, TB, cp, ts):
    """solve_ivp Radau, tight tolerances, with an event where the brake locks the wheel."""
    lock = lambda t, y: y[1]  # noqa: E731
    lock.terminal, lock.direction = True, -1
    sol = solve_ivp(
        _ref_rhs(False, TD, TB, cp),
        (0, ts[-1]),
        [x0.v, x0.omega],
        method='Radau',
        rtol=1e-10,
        atol=1e-12,
        dense_output=True,
        events=lock,
    )
    segs = [(sol.t[-1], sol.sol)]
    if sol.status == 1:  # wheel locked: omega stays 0 (constant torques never release it here)
        t_lock = sol.t[-1]
        s2 = solve_ivp(
            _ref_rhs(True, TD, TB, cp),
            (t_lock, ts[-1]),
            [sol.y[0, -1], 0.0],
            method='Radau',
            rtol=1e-10,
            atol=1e-12,
            dense_output=True,
        )
        segs.append((ts[-1], s2.sol))
    out = []
    for t in ts:
        for t_end, so in segs:
            if t <= t_end + 1e-12:
                out.append(so(t))
                break
    return np.array(out)


CASES = [  # (creep set, T_D, T_B, duration, node rate) -- the paper's Fig. 5 cases, full stops
    ('fig5', 0.0, 2000.0, 40.0, 1000.0),  # stable braking to standstill
    ('fig5', 0.0, 2500.0, 32.0, 200.0),  # stable braking, 200 Hz
    ('fig5', 0.0, 4000.0, 33.0, 1000.0),  # wheel locks, then the locked wheel slides to a stop
    ('fig5', 0.0, 3500.0, 33.0, 200.0),
    ('fig5', 2500.0, 0.0, 20.0, 1000.0),  # driving, stable phase
    ('fig5', 3000.0, 0.0, 12.0, 200.0),  # driving into a skid
    ('fig7', 0.0, 3000.0, 30.0, 200.0),
]


@pytest.mark.parametrize('name,TD,TB,T,rate', CASES)
def test_integrator_matches_radau_over_a_full_run(name, TD, TB, T, rate):
    cp = NAMED_SETS[name]
    dt = 1.0 / rate
    x0 = VehicleState.rolling(20.0, VP)
    x, h = x0, None
    n = int(round(T * rate))
    out = np.empty((n, 2))
    for i in range(n):
        x, info = integrate(x, TD, TB, dt, VP, cp, h0=h)
        h = info.h_next
        out[i] = x.v, x.omega
    ts = np.arange(1, n + 1) * dt
    ref = radau_reference(x0, TD, TB, cp, ts)
    vs, vs_ref = out[:, 0] - VP.R * out[:, 1], ref[:, 0] - VP.R * ref[:, 1]
    # relative error: sup-norm of the difference over sup-norm of the reference
    assert np.max(np.abs(out[:, 0] - ref[:, 0])) / np.max(np.abs(ref[:, 0])) < 1e-3
    assert np.max(np.abs(vs - vs_ref)) / np.max(np.abs(vs_ref)) < 1e-3
    if TB > 0:
        assert out[-1, 0] == pytest.approx(0.0, abs=1e-3)  # a full stop
        assert ref[-1, 0] == pytest.approx(0.0, abs=1e-3)


def test_brake_never_turns_the_wheel_backwards_and_stopped_vehicle_stays():
    cp = NAMED_SETS['fig6']
    x = VehicleState.rolling(2.0, VP)
    for _ in range(5000):  # 5 s at 1 kHz with a brake far above adhesion
        x, _ = integrate(x, 0.0, 8000.0, 1e-3, VP, cp)
        assert x.omega >= 0.0 and x.v >= 0.0
    assert x.v == 0.0 and x.omega == 0.0
    for _ in range(1000):  # stays stopped, any brake torque, any step
        x, _ = integrate(x, 0.0, 3000.0, 5e-3, VP, cp)
    assert (x.v, x.omega) == (0.0, 0.0)


def test_drive_from_standstill_moves_the_vehicle_forward():
    cp = NAMED_SETS['fig6']
    x = VehicleState(0.0, 0.0)
    for _ in range(2000):
        x, _ = integrate(x, 1000.0, 0.0, 1e-3, VP, cp)
    assert x.v > 0.5  # ~ T/(R M/n ...) within 2 s
    assert kinematics(x, VP, cp).v_s < 0.0


def test_stiff_standstill_is_stable_at_large_steps():
    """At v ~ 0 the creep pole is ~ -2e5 rad/s; a 5 ms step must not blow up."""
    cp = NAMED_SETS['dry']
    x = VehicleState(0.02, 0.0)
    for _ in range(100):
        x, info = integrate(x, 0.0, 100.0, 5e-3, VP, cp)
        assert math.isfinite(x.v) and 0.0 <= x.v <= 0.02
    assert info.steps <= 3


def test_integrate_refuses_non_finite_and_absurd_torques_and_bounds_its_work():
    """Issue #12, finding 5: a huge or non-finite torque used to hang the integrator."""
    import math
    import time as _time

    import pytest as _pytest
    from sdbm_ros.core.creep import NAMED_SETS as _SETS
    from sdbm_ros.core.vehicle import integrate as _integrate
    from sdbm_ros.core.vehicle import (
        Tolerances,
        TORQUE_LIMIT,
    )
    from sdbm_ros.core.vehicle import VehicleParams as _VP
    from sdbm_ros.core.vehicle import VehicleState as _VS

    vp, cp = _VP(), _SETS['fig6']
    x = _VS(v=0.3, omega=0.3 / vp.R * 0.999)
    for bad in (math.nan, math.inf, 1e12):
        with _pytest.raises(ValueError):
            _integrate(x, 0.0, bad, 0.005, vp, cp)
    t0 = _time.perf_counter()
    y, info = _integrate(
        x, 0.0, TORQUE_LIMIT, 0.005, vp, cp
    )  # the largest accepted torque, near the lock
    assert (
        _time.perf_counter() - t0 < 1.0
        and info.steps + info.rejected <= Tolerances().max_substeps + 1
    )
    assert y.omega == 0.0 and math.isfinite(y.v)
    # a tight work bound still finishes the interval, and says it was forced
    y, info = _integrate(
        _VS.rolling(20.0, vp), 4000.0, 0.0, 0.5, vp, cp, tol=Tolerances(max_substeps=3)
    )
    assert info.forced and math.isfinite(y.v) and math.isfinite(y.omega)


def test_an_ordinary_stop_with_the_brake_applied_ends_in_bounded_work():
    """
    Issue #12, finding 5.

    The offline loop at the moment the train stops, and standing after it.
    """
    import time as _time

    from sdbm_ros.core.closed_loop import SdbmSetup, simulate
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.creep import PolachParams
    from sdbm_ros.core.param_specs import (
        actuator_from,
        controller_from,
        read_params_file,
        vehicle_from,
    )

    vals = read_params_file(config_path('sdbm.yaml'))
    setup = SdbmSetup(
        vehicle_from(vals['plant']),
        actuator_from(vals['drive'], where='drive'),
        actuator_from(vals['brake'], where='brake'),
        controller_from(vals['controller']),
    )
    cp = PolachParams(mu0=0.24539, A=0.20200, B=0.37909, KA=250.0, KS=100.0)
    t0 = _time.perf_counter()
    tr = simulate(setup, cp, -3059.287, v0=13.5718, duration=25.0)
    assert _time.perf_counter() - t0 < 20.0
    assert tr.v[-1] == 0.0 and tr.t[-1] == 25.0


def test_the_one_wheel_integrator_is_the_m_wheel_one_bit_for_bit():
    """advance_wheel (the batch engine's, on scalars) against advance_wheels with m = 1."""
    from sdbm_ros.core.vehicle import advance_wheel, advance_wheels, new_work, Tolerances, W_TB
    from sdbm_ros.core.vehicle import W_TD, W_WS

    vp = VehicleParams()
    rng = np.random.default_rng(5)
    tight = Tolerances(max_substeps=3)  # the work bound's forced step too
    kinds = {'locks': 0, 'forced': 0, 'rejected': 0}
    for k in range(3000):
        cp = NAMED_SETS[('fig6', 'dry', 'oil', 'leaves')[k % 4]]
        v = float(rng.choice([0.0, rng.uniform(0.0, 1.0), rng.uniform(0.0, 45.0)]))
        w = max(v / vp.R - float(rng.uniform(-2.0, 40.0)), 0.0) * float(rng.random() < 0.9)
        if k % 5 == 1:  # nearly stopped, braked hard: the lock crossings
            w = float(rng.uniform(0.0, 0.5))
        T_D = float(rng.uniform(0.0, 6000.0)) * float(rng.random() < 0.3)
        T_B = float(rng.uniform(0.0, 12000.0))
        h0 = float(rng.choice([0.0, 1e-4, 0.005]))
        tol = tight if k % 7 == 0 else Tolerances()
        grade = float(rng.choice([0.0, -0.02, 0.02]))
        one = advance_wheel(v, w, T_D, T_B, 0.005, vp, cp, h0, tol, grade)
        wk = new_work(1)
        wk[W_WS][0], wk[W_TD][0], wk[W_TB][0] = w, T_D, T_B
        many = advance_wheels(v, 1, 0.005, vp, [cp], h0, tol, grade, wk)
        assert (one[0], one[1], *one[2:]) == (many[0], wk[W_WS][0], *many[1:]), k
        kinds['locks'] += one[1] == 0.0 < w
        kinds['forced'] += bool(one[5])
        kinds['rejected'] += one[3] > 0
    assert min(kinds.values()) >= 20, kinds  # premise: every branch was taken
