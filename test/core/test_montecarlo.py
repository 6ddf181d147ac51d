"""Tier a: the Monte Carlo's cases, box and figures (no ROS)."""

import math

import numpy as np
import pytest
from sdbm_ros.bag.check import Criteria
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.montecarlo import Box, case, case_scenario, case_setup, DEFAULT_BOX, figures
from sdbm_ros.core.track import ideal_stop
from sdbm_ros.core.vehicle import VehicleParams


def test_case_k_depends_on_seed_and_k_only_and_stays_in_the_box():
    box = Box.from_mapping({}, where='t')
    a = [case(box, 5, k) for k in range(200)]
    assert a[:10] == [case(box, 5, k) for k in range(10)]
    assert case(box, 6, 0) != a[0]
    for c in a:
        for name, (lo, hi) in box.ranges.items():
            assert lo <= c[name] <= hi, (name, c)
    share = sum(c['kind'] == 'driving' for c in a) / len(a)
    assert abs(share - DEFAULT_BOX['driving_share']) < 0.1


@pytest.mark.parametrize('data, words', [
    ({'mu0': [0.3, 0.1]}, 'mu0'),
    ({'A': [0.1, 1.5]}, 'A'),
    ({'v0': [0.0, 10.0]}, 'v0'),
    ({'driving_share': 2}, 'driving_share'),
    ({'mu': [0.1, 0.2]}, 'unknown'),
    ([1, 2], 'mapping'),
])
def test_a_bad_box_names_its_field(data, words):
    with pytest.raises(ConfigError, match=words):
        Box.from_mapping(data, where='box.yaml')


def test_a_rolling_stop_on_dry_rail_uses_the_whole_ideal():
    """The ideal stop counts the wheel's own rotation (eq. 9): a stop the demand limits is 1."""
    box = Box.from_mapping({'mu0': [0.3, 0.3], 'brake_demand': [3000, 3000], 'v0': [10, 10],
                            'driving_share': 0.0}, where='t')
    from sdbm_ros.tools.vehicle_study import _setup, param_files

    setup, _, _ = _setup(param_files(None))
    c = case(box, 1, 0)
    st, _ = case_setup(c, setup)
    sc = case_scenario(c, box)
    f = figures([simulate_scenario(st, sc)], sc, st, Criteria())
    assert f['lockups'] == 0 and f['slide_p95_error'] is None  # no slide on this rail
    # what is left is the brake's lag (70 ms and one sample) at 10 m/s: under 1 m of 28 m
    assert 0.97 < f['utilisation'] <= 1.0, f


def test_ideal_stop_of_a_rolling_wheel_is_the_demand_over_the_rotating_mass():
    vp = VehicleParams()
    T = 2000.0  # N m, far below the peak of this rail
    from sdbm_ros.core.creep import PolachParams

    cp = PolachParams(mu0=0.3, A=0.4, B=0.6)
    t, x = ideal_stop(lambda d: cp, lambda d: 0.0, 10.0, lambda tt: -T, vp, dt=0.001)
    # dv/dt = -T n / (R M (k + lambda - 1)) for a rolling wheel (eqs. 1, 2, 9)
    a = T * vp.n / (vp.R * vp.M * (vp.k + vp.lam - 1.0))
    assert math.isclose(x, 10.0 ** 2 / (2 * a), rel_tol=2e-3)


def test_command_activity_on_a_known_sequence():
    """Tier (a): steps counted only between slide-protection samples, the checks left out."""
    from sdbm_ros.core.montecarlo import brake_command_activity

    Ts = 0.005
    mode = np.array(['braking'] * 10 + ['slide_protection'] * 400 + ['speed_check'] * 20
                    + ['slide_protection'] * 400)
    T = np.zeros(mode.size)
    T[10:410] = 1000.0 + 10.0 * (np.arange(400) % 2)  # a 10 N m flutter
    T[410:430] = 0.0  # the check's release
    T[430:] = 1000.0  # after it: steady, but the first second is the wheel's return
    T[430 + 100] = 1500.0  # a kick inside the second after the check: not counted
    a = brake_command_activity(T, mode, Ts)
    assert a['samples'] == 399 + 200  # the window: the check's last sample and 199 after it
    assert a['step_max_Nm'] == 10.0 and a['step_p99_Nm'] == 10.0
    assert abs(a['total_variation_Nm_per_s'] - 399 * 10.0 / (a['samples'] * Ts)) < 1e-9
    assert a['at_zero_share'] == 0.0
    assert brake_command_activity(T, np.array(['braking'] * mode.size), Ts) is None


def test_a_rail_that_cannot_stop_the_train_has_no_ideal_stop_and_says_so_quickly():
    """0.11.1: 20 per mille downhill on mu0 0.03, B 1.2 took 9 minutes to compute, and an hour."""
    import math
    import time

    from sdbm_ros.core.creep import PolachParams
    from sdbm_ros.core.track import ideal_stop
    from sdbm_ros.core.vehicle import VehicleParams

    vp = VehicleParams()
    cp = PolachParams(mu0=0.03, A=0.1, B=1.2)
    t0 = time.process_time()
    t, x = ideal_stop(lambda d: cp, lambda d: -0.02, 11.1, lambda tt: -6000.0, vp)
    assert (t, x) == (math.inf, math.inf)
    assert time.process_time() - t0 < 60.0  # was 9 minutes: the peak above the start speed
    t, x = ideal_stop(lambda d: cp, lambda d: 0.0, 11.1, lambda tt: -6000.0, vp)  # level: stops
    assert math.isfinite(x) and x > 0
