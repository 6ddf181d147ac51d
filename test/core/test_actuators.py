"""Tier (a): first-order actuator lags, eqs. (19)-(20)."""

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete
from sdbm_ros.core.actuators import ActuatorParams, lag_step
from sdbm_ros.core.errors import ConfigError


@pytest.mark.parametrize('tau,dt', [(0.07, 0.005), (0.008, 0.001), (0.05, 0.02)])
def test_exact_zoh_discretisation_matches_scipy(tau, dt):
    p = ActuatorParams(tau=tau, T_max=1e9)
    # tau dT/dt + T = T_ref  ->  A = -1/tau, B = 1/tau
    Ad, Bd, *_ = cont2discrete(
        (np.array([[-1 / tau]]), np.array([[1 / tau]]), np.eye(1), np.zeros((1, 1))), dt, 'zoh'
    )
    T, Ts = 0.0, 0.0
    rng = np.random.default_rng(0)
    for ref in rng.uniform(0, 5000, 200):
        T = lag_step(T, ref, dt, p)
        Ts = Ad[0, 0] * Ts + Bd[0, 0] * ref
        assert T == pytest.approx(Ts, rel=1e-12, abs=1e-9)


def test_step_response_is_the_analytic_lag():
    p = ActuatorParams(tau=0.05)
    T = 0.0
    for _ in range(10):
        T = lag_step(T, 1000.0, 0.005, p)
    assert T == pytest.approx(1000.0 * (1 - math.exp(-0.05 / 0.05)), rel=1e-12)


def test_limits_drive_only_drives_brake_only_brakes():
    p = ActuatorParams(tau=0.0, T_max=3000.0)
    assert lag_step(500.0, -2000.0, 0.001, p) == 0.0
    assert lag_step(0.0, 9000.0, 0.001, p) == 3000.0
    assert lag_step(100.0, float('nan'), 0.001, p) == 0.0


def test_rate_limit():
    p = ActuatorParams(tau=0.0, rate_limit=10000.0)
    assert lag_step(0.0, 5000.0, 0.01, p) == pytest.approx(100.0)
    assert lag_step(5000.0, 0.0, 0.01, p) == pytest.approx(4900.0)


def test_bad_parameters_are_named():
    with pytest.raises(ConfigError, match='tau'):
        ActuatorParams(tau=-0.1)
    with pytest.raises(ConfigError, match='T_max'):
        ActuatorParams(tau=0.1, T_max=0.0)
