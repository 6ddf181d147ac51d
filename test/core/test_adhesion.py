"""
Tier (a): the adhesion-seeking WSP (issue #17) without ROS.

The slope estimator on known curves, the seeking law, the release supervision on a rail that
carries little and with a WSP made to fail, and bumpless retuning.
"""

from dataclasses import replace
import math

import numpy as np
import pytest
from sdbm_ros.core import controller as ctl
from sdbm_ros.core.adhesion import force_estimate, seek_step, SeekParams, SeekState
from sdbm_ros.core.closed_loop import simulate
from sdbm_ros.core.config import config_path
from sdbm_ros.core.creep import PolachParams
from sdbm_ros.core.design import load_design_config
from sdbm_ros.core.scenario import load_scenario
from sdbm_ros.core.vehicle import VehicleParams

_, SETUP, _ = load_design_config(config_path('design.yaml'))
TS = 0.005


def _drive_seek(curve, x0, p, seconds=30.0):
    """Run the seeking law alone on a static curve f(x): the loop follows the reference exactly."""
    st = SeekState()
    xs = []
    for _ in range(int(seconds / TS)):
        x = st.reference(p) if not math.isnan(st.centre) else x0
        st = seek_step(st, p, f=curve(x), x=x, dt=TS, adapt=True)
        xs.append(st.centre)
    return st, np.array(xs)


@pytest.mark.parametrize('peak', [0.02, 0.05, 0.12])
def test_the_law_finds_the_peak_of_a_known_curve(peak):
    """On f = 2 f_max (x/x_p) / (1 + (x/x_p)^2), peak at x_p, margin 0 stands on the peak."""
    f_max = 0.08

    def curve(x):
        r = x / peak
        return 2 * f_max * r / (1 + r * r)

    p = SeekParams(margin=0.0, start=0.05)
    st, xs = _drive_seek(curve, 0.05, p)
    assert abs(st.centre - peak) < 0.1 * peak, (st.centre, peak)
    # the slope estimate at the end: ~0 at the peak, and its sign right on either side
    assert abs(st.slope) * st.centre / f_max < 0.2


def test_the_slope_estimate_is_the_curves_slope():
    """On a straight line f = 0.03 + 0.4 (x - 0.05) the estimate is 0.4, whatever the level."""
    p = SeekParams(gain=0.0)  # estimate only: the centre stays
    st = SeekState()
    for _ in range(int(10.0 / TS)):
        x = st.reference(p)
        st = seek_step(st, p, f=0.03 + 0.4 * (x - 0.05), x=x, dt=TS, adapt=True)
    assert st.centre == p.start and st.slope == pytest.approx(0.4, rel=0.02)


def test_the_margin_stands_past_the_peak_and_the_bounds_hold():
    def curve(x):
        r = x / 0.03
        return 0.16 * r / (1 + r * r)

    st, _ = _drive_seek(curve, 0.05, SeekParams(margin=0.3))
    assert st.centre > 0.035  # past the peak, on the falling side
    st, xs = _drive_seek(lambda x: 0.1 * x, 0.05, SeekParams(hi=0.2))  # rises everywhere
    assert xs.max() <= 0.2 + 1e-12 and st.centre == pytest.approx(0.2)
    st, xs = _drive_seek(lambda x: 0.1 - x, 0.05, SeekParams(lo=0.02))  # falls everywhere
    assert xs.min() >= 0.02 - 1e-12


def test_without_excitation_or_outside_protection_the_reference_holds():
    p = SeekParams()
    st = SeekState(centre=0.04)
    for _ in range(400):
        st = seek_step(st, p, f=0.05, x=0.04, dt=TS, adapt=False)
    assert st.centre == 0.04 and math.isnan(st.slope)
    for _ in range(400):  # no dither in the measured variable: nothing to learn from
        st = seek_step(st, p, f=0.05, x=0.04, dt=TS, adapt=True)
    assert st.centre == 0.04


def test_the_force_estimate_inverts_the_wheel_balance():
    """Eq. (2): I_C domega/dt = R f k M g / n + T_D - T_B."""
    vp = VehicleParams()
    f = 0.07
    T_D, T_B = 0.0, 3000.0
    domega = (vp.creep_torque_gain * f + T_D - T_B) / vp.I_C
    assert force_estimate(domega, T_D, T_B, vp.I_C, vp.creep_torque_gain) == pytest.approx(f)


def _stop(creep, v0, demand, setup=SETUP, duration=60.0):
    return simulate(setup, creep, -demand, v0=v0, duration=duration)


def test_a_rail_that_carries_a_tenth_of_the_demand_for_40_s_neither_locks_nor_trips():
    """
    Issue #17: the release supervision locked the wheel on this rail after 7 s of venting.

    mu0 = 0.03 carries about 10 % of 8 kN m; the WSP vents for the whole stop and must.
    """
    creep = PolachParams(mu0=0.03, A=0.3, B=0.8, KA=250.0, KS=100.0)
    tr = _stop(creep, 13.0, 8000.0)
    brake = tr.v > SETUP.controller.v_cutoff
    assert tr.t[brake][-1] > 40.0  # a long stop
    share = tr.T_B[brake & (tr.t > 2.0)].mean() / 8000.0
    assert share < 0.15, share  # the rail carries little: the brake vented throughout
    assert 'release_lockout' not in set(tr.mode)
    assert not ((tr.s > 0.9) & brake).any() and tr.omega[brake].min() > 0.5  # no lock-up
    for fixed in (False, True):  # also with the paper's fixed reference
        c = SETUP.controller
        st = replace(SETUP, controller=replace(c, seek_b=replace(c.seek_b, enabled=not fixed)))
        tr = _stop(creep, 13.0, 8000.0, st)
        assert 'release_lockout' not in set(tr.mode) and tr.omega[tr.v > 1.0].min() > 0.5


def test_a_wsp_that_vents_while_the_wheel_rolls_is_caught_within_the_limit(monkeypatch):
    """A fault injected into the core step: the brake loop always answers 0 N m."""
    real = ctl.loop_step

    def broken(st, e, demand, v, loop, Ts, **kw):
        u, new = real(st, e, demand, v, loop, Ts, **kw)
        return (0.0, new) if loop is SETUP.controller.wsp else (u, new)

    monkeypatch.setattr(ctl, 'loop_step', broken)
    tr = _stop(PolachParams(mu0=0.5, A=0.4, B=0.6, KA=250.0, KS=100.0), 20.0, 3000.0,
               duration=10.0)
    modes = list(tr.mode)
    assert 'release_lockout' in modes
    t_trip = tr.t[modes.index('release_lockout')]
    assert t_trip <= SETUP.controller.max_vent_time + 0.05, t_trip
    after = tr.t > t_trip + 0.01
    assert np.all(tr.T_B_ref[after] == 3000.0)  # the full demand from then on


def test_a_wheel_the_venting_does_not_bring_back_trips_too():
    """Vented with s stuck far above the reference (a stuck valve, a wrong sensor)."""
    p = SETUP.controller
    st = ctl.ControllerState()
    modes = []
    for _ in range(int(8.0 / TS)):
        out, st = ctl.controller_step(st, -4000.0, 15.0, 0.8, 12.0, p)
        modes.append(out.mode)
    assert modes[-1] == 'release_lockout'


@pytest.mark.parametrize('change', [
    {'s_ref': 0.15},
    {'wsp': {'K_R': 90000.0}},
    {'wsp': {'T_V': 0.08}},
])
def test_retuning_mid_stop_moves_the_brake_reference_without_a_kick(change):
    """Issue #17: s_ref 0.3 -> 0.15 mid-stop kicked the brake reference 1169 -> 0 -> 4000 N m."""
    c = replace(SETUP.controller, seek_b=replace(SETUP.controller.seek_b, enabled=False))
    new = replace(c, **{k: (replace(c.wsp, **v) if k == 'wsp' else v) for k, v in change.items()})
    sc = load_scenario('low_adhesion_stop')
    t_change = 20.0
    # the offline loop with the parameters changed at t_change (as a node applies a set)
    from sdbm_ros.core.actuators import lag_step
    from sdbm_ros.core.vehicle import integrate, kinematics, VehicleState

    vp = SETUP.vehicle
    x = VehicleState.rolling(sc.v0, vp)
    st = ctl.ControllerState()
    T_D = T_B = 0.0
    refs, modes, ts = [], [], []
    prev = (0.0, 0.0)
    for i in range(int(30.0 / TS)):
        t = i * TS
        p = new if t >= t_change else c
        k = kinematics(x, vp, sc.creep)
        out, st = ctl.controller_step(st, sc.demand_at(t), x.v, k.s, k.v_s, p,
                                      wheel=(x.omega, T_D, T_B))
        ref_d, ref_b = prev
        prev = (out.T_D_ref, out.T_B_ref)
        T_D = lag_step(T_D, ref_d, TS, SETUP.drive)
        T_B = lag_step(T_B, ref_b, TS, SETUP.brake)
        refs.append(out.T_B_ref)
        modes.append(out.mode)
        ts.append(t)
        x, _ = integrate(x, T_D, T_B, TS, vp, sc.creep)
    refs, ts = np.array(refs), np.array(ts)
    near = (ts > t_change - 1.0) & (ts < t_change + 2.0)
    step = np.abs(np.diff(refs[near]))
    assert step.max() < 200.0, step.max()  # the p99 target of issue #17 holds even at the change
    assert refs[near].min() > 0.0 and refs[near].max() < 4000.0  # never to 0, never the demand
    assert set(np.array(modes)[near]) == {'slide_protection'}
