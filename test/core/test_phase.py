"""Tier (a): the paper's section-4 statements on Fig. 5."""

import pytest
from sdbm_ros.core.creep import NAMED_SETS
from sdbm_ros.core.phase import FIG5_VEHICLE, run_constant_torque

CP = NAMED_SETS['fig5']


@pytest.mark.parametrize('T_B', [1000.0, 2000.0, 2500.0])
def test_braking_up_to_2500_is_stable_to_standstill(T_B):
    r = run_constant_torque(0.0, T_B, FIG5_VEHICLE, CP)
    assert r.outcome == 'stable' and r.end == 'standstill'
    assert max(r.s[r.v > 1.0]) < 0.1  # stays on the rising branch, s small


@pytest.mark.parametrize('T_B', [3500.0, 4000.0])
def test_braking_3500_and_more_locks_the_wheel(T_B):
    r = run_constant_torque(0.0, T_B, FIG5_VEHICLE, CP)
    assert r.outcome == 'unstable' and r.end == 'wheel_locked'
    assert r.onset_time < 1.0
    assert max(r.s[r.v > 1.0]) > 0.99  # s -> 1: lock-up while the vehicle still moves


@pytest.mark.parametrize('T_D', [1000.0, 2000.0])
def test_driving_up_to_2000_is_stable(T_D):
    r = run_constant_torque(T_D, 0.0, FIG5_VEHICLE, CP)
    assert r.outcome == 'stable' and r.end in ('horizon', 'v_max')


def test_driving_2500_is_first_stable_then_unstable_later():
    r = run_constant_torque(2500.0, 0.0, FIG5_VEHICLE, CP)
    assert r.outcome == 'unstable_later'
    assert r.settle_time < 1.0 and r.onset_time > 30.0  # settled early, crossed much later
    assert r.onset_v > 40.0 and r.end == 'skid'


@pytest.mark.parametrize('T_D', [3000.0, 3500.0])
def test_driving_3000_and_more_skids_quickly(T_D):
    r = run_constant_torque(T_D, 0.0, FIG5_VEHICLE, CP)
    assert r.outcome in ('unstable', 'unstable_later')
    assert r.onset_time < 6.0 and r.end == 'skid' and r.t[-1] < 20.0
    # v_s runs away while v hardly changes (the paper's observation behind eq. 21)
    assert abs(r.v[-1] - r.onset_v) < 10.0 and r.v_s[-1] <= -15.0


def test_the_quasi_static_limit_holds_the_operating_point_at_the_creep_force_peak():
    """
    At the peak creepage, T_B = the limit keeps v_s constant.

    The wheel decelerates with the vehicle; checked on the model's own right-hand side
    (eqs. 1-2). 3000 N m in Fig. 5 is 0.25 % under it.
    """
    from sdbm_ros.core.creep import NAMED_SETS, peak
    from sdbm_ros.core.phase import FIG5_VEHICLE, quasi_static_limit
    from sdbm_ros.core.vehicle import derivatives, VehicleState

    vp, cp = FIG5_VEHICLE, NAMED_SETS['fig5']
    for v in (20.0, 10.0, 3.0):
        lim = quasi_static_limit(v, vp, cp)
        s_pk = peak(v, cp)[0]
        x = VehicleState(v=v, omega=v * (1 - s_pk) / vp.R)
        rate = []
        for T in (0.99 * lim, lim, 1.01 * lim):
            dv, dw = derivatives(x, 0.0, T, vp, cp)
            rate.append(dv - vp.R * dw)  # d v_s / dt
        assert abs(rate[1]) < 1e-3 * abs(rate[2] - rate[0]) * 50, rate
        assert rate[0] < 0 < rate[2]
    assert 3000.0 < quasi_static_limit(20.0, vp, cp) < 3010.0
    assert quasi_static_limit(10.0, vp, cp) > quasi_static_limit(20.0, vp, cp)
