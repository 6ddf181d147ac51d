"""Tier (a): the design check over the box and speed range; the shipped config passes."""

from dataclasses import replace

import numpy as np
import pytest
from sdbm_ros.core.config import config_path
from sdbm_ros.core.creep import NAMED_SETS
from sdbm_ros.core.design import (
    _gain_limit,
    _stable_gains,
    analyse_point,
    load_design_config,
    nonlinear_tracking,
    open_loop,
    verify_loop,
)
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.schedule import LOOP_DELAY_SAMPLES

SPEC, SETUP, CHECK = load_design_config(config_path('design.yaml'))


@pytest.mark.parametrize('kind', ['wsp', 'wkp'])
def test_shipped_config_passes_over_the_whole_box_and_speed_range(kind):
    rep = verify_loop(kind, SPEC)
    assert (
        SPEC.controller.rate_hz == 200.0 and SPEC.loop_delay == LOOP_DELAY_SAMPLES == 1
    )  # the graph's delay
    # every corner plus the sigma_max point at every speed, and every corner at five creepages of
    # the adaptive reference's range below the box (the full Polach slope)
    extra = 5 * 32 if kind == 'wsp' else 0
    assert len(rep.points) == SPEC.n_v * (33 + extra)
    assert sum(p.params.get('slope') == 'full' for p in rep.points) == SPEC.n_v * extra
    assert rep.passed, rep.worst.as_dict()
    assert rep.worst.bandwidth_rad_s > rep.worst_pole  # the paper's rule of thumb
    assert SPEC.box.contains(NAMED_SETS['fig6']) and SPEC.box.contains(NAMED_SETS['fig7'])


def test_closed_loop_poles_agree_with_a_time_domain_simulation_of_the_linear_loop():
    """An independent check of the z-domain algebra: iterate the difference equations."""
    kind, v = 'wsp', 3.0
    params = {'mu0': 0.15, 'A': 0.15, 'B': 0.95, 'k': 1.1, 's0': 0.1}
    pr = analyse_point(kind, v, params, SPEC)
    num, den = open_loop(kind, v, pr.pole, SPEC)
    char = np.polyadd(den, num)
    # impulse response of 1/char decays like the largest root
    from scipy import signal

    y = signal.lfilter([1.0], char, np.r_[1.0, np.zeros(3000)])
    rate = np.exp(np.log(np.abs(y[2000:2800]).max() / np.abs(y[1000:1800]).max()) / 1000)
    assert rate == pytest.approx(pr.max_pole_radius, abs=2e-3)


def test_the_schur_cohn_verdict_equals_the_roots_on_random_polynomials():
    rng = np.random.default_rng(21)
    checked, verdicts = 0, []
    for _ in range(400):
        n = int(rng.integers(1, 9))
        num, den = rng.normal(size=n), np.r_[1.0, rng.normal(scale=0.6, size=n)]
        ks = np.exp(rng.uniform(-4.0, 4.0, size=8))
        radius = np.array([np.max(np.abs(np.roots(np.polyadd(den, k * num)))) for k in ks])
        clear = np.abs(radius - 1.0) > 1e-9  # not decided by round-off
        got = _stable_gains(num, den, ks)
        assert np.array_equal(got[clear], (radius < 1.0)[clear])
        checked += int(clear.sum())
        verdicts += list(got[clear])
    assert checked > 3000 and 0.1 < np.mean(verdicts) < 0.9  # both verdicts, often


def test_gain_limits_of_loops_with_known_margins():
    # L = 0.5 k / (z - 0.5): the pole 0.5 (1 - k) leaves the circle at k = 3; down: none
    assert _gain_limit([0.5], [1.0, -0.5], True) == pytest.approx(3.0, rel=1e-8)
    assert _gain_limit([0.5], [1.0, -0.5], False) == 0.0
    # an unstable plant, L = k / (z - 1.5): stable for 0.5 < k < 2.5
    assert _gain_limit([1.0], [1.0, -1.5], True) == pytest.approx(2.5, rel=1e-8)
    assert _gain_limit([1.0], [1.0, -1.5], False) == pytest.approx(0.5, rel=1e-8)
    # a complex pair, den + k num = z^2 - z + 0.5 k: |poles|^2 = 0.5 k, stable up to k = 2
    assert _gain_limit([0.5], [1.0, -1.0, 0.0], True) == pytest.approx(2.0, rel=1e-8)


def test_design_stable_at_v_min_but_unstable_at_higher_speed_is_flagged():
    lp = replace(
        SPEC.controller.wsp,
        schedule='none',
        K_R=SPEC.controller.wsp.K_R * SPEC.box.v[0] / SPEC.controller.wsp.v_ref,
    )
    worst = {'mu0': 0.15, 'A': 0.15, 'B': 0.95, 'k': 1.1, 's0': 0.1}
    assert analyse_point('wsp', SPEC.box.v[0], worst, SPEC, loop=lp).stable  # fine at v_min ...
    rep = verify_loop('wsp', SPEC, lp)
    assert not rep.passed and not rep.worst.stable  # ... but not over the speed range
    assert rep.worst.v > 2 * SPEC.box.v[0]
    assert (
        rep.worst.params['mu0'] == 0.15 and rep.worst.params['A'] == 0.15
    )  # the most unstable corner
    # the speed schedule removes the failure (the shipped design)
    assert verify_loop(
        'wsp', SPEC, replace(lp, schedule='speed', K_R=SPEC.controller.wsp.K_R)
    ).passed


def test_lead_only_leaves_a_steady_state_error_that_integral_action_removes():
    cp = NAMED_SETS['fig6']
    with_i = nonlinear_tracking(SETUP, cp, 'wsp', 4000.0)
    lead = replace(
        SETUP, controller=replace(SETUP.controller, wsp=replace(SETUP.controller.wsp, T_I=0.0))
    )
    without = nonlinear_tracking(lead, cp, 'wsp', 4000.0)
    assert with_i['active'] and without['active']
    assert abs(without['mean_error']) > 0.01  # > 3 % of s_R
    assert abs(with_i['mean_error']) < 0.1 * abs(without['mean_error'])
    wkp = nonlinear_tracking(SETUP, cp, 'wkp', 6000.0)
    assert wkp['active'] and abs(wkp['mean_error']) < 0.05  # m/s


def test_design_config_errors_name_the_field(tmp_path):
    f = tmp_path / 'd.yaml'
    f.write_text(
        f'params: {config_path("sdbm.yaml")}\nbox: '
        f'{config_path("box_slippery.yaml")}\nloop_delay_samples: 1.5\n'
    )
    with pytest.raises(ConfigError, match='loop_delay_samples'):
        load_design_config(f)
    f.write_text(
        f'params: {config_path("sdbm.yaml")}\nbox: {config_path("box_slippery.yaml")}\n'
        'controller: {wsp: {T: 0.5}}\n'
    )
    with pytest.raises(ConfigError, match='T_V > T'):
        load_design_config(f)
    f.write_text('box: x.yaml\n')
    with pytest.raises(ConfigError, match="missing field.*'params'"):
        load_design_config(f)
