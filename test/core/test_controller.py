"""Tier (a): the lead compensator (54), its discretisation and the WSP/WKP supervisor."""

import numpy as np
import pytest
from scipy import signal
from sdbm_ros.core.controller import (
    controller_step,
    controller_tf_z,
    ControllerParams,
    ControllerState,
    lead_tustin,
    loop_filter,
    loop_gain,
    loop_step,
    LoopParams,
    LoopState,
    MODES,
)
from sdbm_ros.core.errors import ConfigError


@pytest.mark.parametrize(
    'TV,T,Ts', [(0.13, 0.0065, 0.005), (0.021, 0.005, 0.005), (0.5, 0.05, 0.001)]
)
def test_tustin_lead_matches_scipy_bilinear(TV, T, Ts):
    numd, dend, _ = signal.cont2discrete(([TV, 1.0], [T, 1.0]), Ts, method='bilinear')
    numd = np.ravel(numd) / dend[0]
    dend = np.ravel(dend) / dend[0]
    b0, b1, a1 = lead_tustin(TV, T, Ts)
    np.testing.assert_allclose([b0, b1], numd, rtol=1e-12)
    np.testing.assert_allclose([1.0, a1], dend, rtol=1e-12)


def test_implemented_loop_equals_its_transfer_function():
    """
    loop_step while limiting.

    (unclipped) is the LTI system controller_tf_z the design tool analyses.
    """
    lp = LoopParams(K_R=5000.0, T_V=0.1, T=0.01, T_I=0.4, schedule='speed', v_ref=5.0)
    Ts = 0.005
    num, den = _limiting_equals_tf(lp, 10.0, Ts, seed=3)
    b0, b1, a1 = lead_tustin(lp.T_V, lp.T, Ts)
    np.testing.assert_allclose(
        np.roots(den), sorted([1.0, -a1], reverse=True)
    )  # integrator pole at z = 1


@pytest.mark.parametrize('v', [0.8, 1.05, 3.0])
def test_below_its_low_speeds_the_loop_runs_what_the_design_check_analyses(v):
    """
    v_sched_low, v_filter_low: the gain falls with v^2, the filter's time constant grows as 1/v.

    At a constant speed the implemented loop (its measurement filter included) is the LTI
    system controller_tf_z gives the design check at that speed.
    """
    lp = LoopParams(K_R=62000.0, T_V=0.13, T=0.0065, T_I=0.5, T_F=0.0075, schedule='speed',
                    v_ref=10.0, v_sched_low=1.0, v_filter_low=1.1)
    plain = LoopParams(K_R=62000.0, T_V=0.13, T=0.0065, T_I=0.5, T_F=0.0075, schedule='speed',
                       v_ref=10.0)
    assert loop_gain(lp, v) == pytest.approx(62000.0 * v / 10.0 * min(1.0, v / 1.0))
    assert loop_gain(plain, v) == pytest.approx(62000.0 * v / 10.0)
    assert loop_filter(lp, v) == pytest.approx(0.0075 * max(1.0, 1.1 / v))
    assert loop_filter(plain, v) == 0.0075
    _limiting_equals_tf(lp, v, 0.005, seed=5)


def _limiting_equals_tf(lp, v, Ts, seed):
    """Run loop ``lp`` limiting at speed v on seeded noise; assert it is controller_tf_z."""
    offset = 1e6
    num, den = controller_tf_z(lp, v, Ts)
    e = 0.01 * np.random.default_rng(seed).standard_normal(400)
    _, st0 = loop_step(LoopState(), 0.0, 0.0, v, lp, Ts)  # its key: no runtime change
    # the filters start from rest (zero state), as lfilter does
    st = LoopState(integ=offset, limiting=True, started=True, key=st0.key)
    u = []
    for ek in e:
        out, st = loop_step(st, ek, 1e9, v, lp, Ts)
        u.append(out)
    np.testing.assert_allclose(
        np.array(u) - offset, signal.lfilter(num, den, e), rtol=1e-8, atol=1e-6
    )
    return num, den


def test_the_apply_rate_slows_only_the_rise_of_a_limiting_loop():
    """
    brake_apply_rate (issue #17, the valve's wear): rise <= max_rise a sample, fall at once.

    At every sample of an error that swings about the reference (4 Hz), the limited loop gives
    exactly what the free loop would give from the same state, capped at the last output plus
    the limit: the rise is capped, a fall never (a release as fast as the loop asks).
    """
    lp = LoopParams(K_R=20000.0, T_V=0.1, T=0.01, T_I=0.4)
    Ts, rise = 0.005, 150.0
    e = 0.1 * np.sin(2 * np.pi * 4.0 * Ts * np.arange(400))
    st = LoopState(e_prev=0.0, l_prev=0.0, integ=2000.0, limiting=True, started=True,
                   u_prev=2000.0)
    capped = falls = 0
    for ek in e:
        u_free, _ = loop_step(st, ek, 4000.0, 10.0, lp, Ts)
        u, nxt = loop_step(st, ek, 4000.0, 10.0, lp, Ts, max_rise=rise)
        assert u == pytest.approx(min(u_free, st.u_prev + rise), abs=1e-9)
        capped += u_free > st.u_prev + rise + 1e-9
        falls += u < st.u_prev - 2 * rise  # a release of more than twice the limit in a sample
        st = nxt
    assert capped > 10 and falls > 5  # both cases happened
    with pytest.raises(ConfigError, match='brake_apply_rate'):
        ControllerParams(wsp=lp, wkp=lp, brake_apply_rate=-1.0)
    with pytest.raises(ConfigError, match='brake_apply_window'):
        ControllerParams(wsp=lp, wkp=lp, brake_apply_window=-1.0)


def test_lead_compensator_rules_are_enforced():
    with pytest.raises(ConfigError, match='T_V > T'):
        LoopParams(K_R=1.0, T_V=0.01, T=0.02)
    with pytest.raises(ConfigError, match='T > 0'):
        LoopParams(K_R=1.0, T_V=0.01, T=0.0)
    with pytest.raises(ConfigError, match='schedule'):
        LoopParams(K_R=1.0, T_V=0.1, T=0.01, schedule='fast')
    lp = LoopParams(K_R=1000.0, T_V=0.1, T=0.01, schedule='speed', v_ref=10.0)
    assert lp.gain(20.0) == pytest.approx(2000.0) and lp.gain(0.0) == pytest.approx(50.0)


CP = ControllerParams(
    wsp=LoopParams(K_R=62000.0, T_V=0.13, T=0.0065, T_I=0.5, schedule='speed'),
    wkp=LoopParams(K_R=9100.0, T_V=0.021, T=0.005, T_I=0.5),
)


def test_good_adhesion_gets_exactly_the_demand():
    st = ControllerState()
    for _ in range(200):
        out, st = controller_step(st, -1500.0, 15.0, 0.01, 0.15, CP)
    assert out.T_B_ref == 1500.0 and out.T_D_ref == 0.0 and out.mode == 'braking'
    for _ in range(200):
        out, st = controller_step(st, 2000.0, 15.0, -0.005, -0.075, CP)
    assert out.T_D_ref == 2000.0 and out.T_B_ref == 0.0 and out.mode == 'traction'


def test_takeover_is_bumpless_and_never_exceeds_the_demand():
    st = ControllerState()
    us = []
    for k in range(1300):  # 6.5 s: shorter than the release supervision's 7 s
        s = min(0.02 + 0.0005 * k, 0.6)  # creepage runs up through s_R (0.1 per second)
        out, st = controller_step(st, -4000.0, 15.0, s, s * 15.0, CP)
        us.append(out.T_B_ref)
    us = np.array(us)
    assert us.max() <= 4000.0 and us.min() >= 0.0
    first = int(np.argmax(us < 4000.0))
    steps = np.abs(np.diff(us))
    # no jump at the takeover: the first limited sample moves no more than the loop moves later
    assert (
        4000.0 - us[first] <= 1.5 * steps[first:first + 20].max() and 4000.0 - us[first] < 100.0
    )
    assert us[-1] < 1000.0 and st.mode == 'slide_protection'


def test_low_speed_gets_full_brake_demand_and_fault_is_fail_safe():
    st = ControllerState()
    out, st = controller_step(st, -4000.0, 0.5, 0.9, 0.45, CP)
    assert out.T_B_ref == 4000.0 and out.mode == 'low_speed'
    out, st = controller_step(ControllerState(), -3000.0, 10.0, float('nan'), 0.0, CP)
    assert out.mode == 'fault' and out.T_B_ref == 3000.0
    out, st = controller_step(ControllerState(), 3000.0, 10.0, 0.0, 0.0, CP, valid=False)
    assert out.mode == 'fault' and out.T_D_ref == 0.0
    out, st = controller_step(ControllerState(), 0.0, 10.0, 0.0, 0.0, CP)
    assert out.mode == 'idle' and out.T_B_ref == 0.0 == out.T_D_ref


def test_a_brake_vented_too_long_gets_the_full_demand_until_the_driver_releases():
    """
    Issue #12, finding 11.

    Release supervision (max_vent_time, vent_fraction), not adhesion-limited braking.
    """
    st = ControllerState()
    refs, modes = [], []
    for k in range(
        int(9.0 * CP.rate_hz)
    ):  # a wheel that keeps sliding (s stuck far above s_R): the WSP vents
        out, st = controller_step(st, -4000.0, 15.0, 0.8, 12.0, CP)
        refs.append(out.T_B_ref)
        modes.append(out.mode)
    refs = np.array(refs)
    t = np.arange(refs.size) / CP.rate_hz
    vented = refs < CP.vent_fraction * 4000.0
    first = int(np.argmax(vented))
    trip = first + int(CP.max_vent_time * CP.rate_hz)
    assert vented[first:trip].all() and 'slide_protection' in modes[:trip]
    assert np.all(refs[trip + 2:] == 4000.0) and modes[-1] == 'release_lockout'
    assert t[trip] - t[first] == pytest.approx(CP.max_vent_time, abs=2.0 / CP.rate_hz)
    out, st = controller_step(
        st, 0.0, 15.0, 0.8, 12.0, CP
    )  # the driver releases: supervision resets
    assert not st.lockout and st.vent_time == 0.0
    out, st = controller_step(st, -4000.0, 15.0, 0.8, 12.0, CP)
    assert out.mode != 'release_lockout'


def test_a_wheel_vented_without_coming_back_checks_the_reference_speed_at_once():
    """
    0.15.3: the creepage read far above the reference while every brake was vented.

    The estimate 0.29 m/s above a train crawling downhill at 1.2-1.5 m/s: the wheels truly
    rolled, braked wheels that roll correct nothing, and the safety timer locked them.  Now a
    wheel the timer has counted for VENT_CHECK_S releases for a check at once (and again, while
    it lasts); the timer still trips at max_vent_time for a wheel that never comes back (a
    stuck valve).  Without the estimator's checks (check_period 0) nothing changes.
    """
    from dataclasses import replace as _replace
    from sdbm_ros.core.controller import VENT_CHECK_S

    def run(p, seconds=9.0):
        st = ControllerState(sdbm_index=1)
        refs, modes = [], []
        for _ in range(int(seconds * p.rate_hz)):
            out, st = controller_step(st, -4000.0, 1.5, 0.8, 1.2, p)  # s stuck far above s_R
            refs.append(out.T_B_ref)
            modes.append(out.mode)
        return np.array(refs), modes

    p = _replace(CP, check_period=6.0, check_time=0.45)
    refs, modes = run(p)
    vented = refs < p.vent_fraction * 4000.0
    first = int(np.argmax(vented))
    starts = [k for k in range(1, len(modes))
              if modes[k] == 'speed_check' and modes[k - 1] != 'speed_check']
    assert starts, sorted(set(modes))
    assert (starts[0] - first) * p.Ts == pytest.approx(VENT_CHECK_S, abs=3 * p.Ts)
    assert len(starts) >= 3  # while the timer counts, once every VENT_CHECK_S and a release
    assert (starts[1] - starts[0]) * p.Ts < VENT_CHECK_S + 0.45 + 0.2 + 3 * p.Ts
    trip = modes.index('release_lockout')
    assert (trip - first) * p.Ts == pytest.approx(p.max_vent_time, abs=3 * p.Ts)
    assert np.all(refs[trip + 1:] == 4000.0) and all(m == 'release_lockout' for m in modes[trip:])
    _, modes0 = run(CP)  # no checks configured: venting is timed as before, no release
    assert 'speed_check' not in modes0 and 'release_lockout' in modes0


def test_a_lost_or_invalid_demand_brakes_with_the_last_braking_demand_never_less():
    st = ControllerState()
    for _ in range(50):
        out, st = controller_step(st, -2500.0, 15.0, 0.01, 0.15, CP)
    for bad in (float('nan'), -float('inf'), -1e9, 1e9):
        out, s2 = controller_step(st, bad, 15.0, 0.01, 0.15, CP)
        assert (
            out.mode == 'fault'
            and out.T_B_ref == max(2500.0, CP.failsafe_brake)
            and out.T_D_ref == 0.0
        )
    out, s2 = controller_step(st, -2500.0, 15.0, 0.01, 0.15, CP, demand_valid=False)  # stale
    assert out.mode == 'fault' and out.T_B_ref == max(2500.0, CP.failsafe_brake)
    out, s3 = controller_step(s2, -2500.0, 15.0, 0.01, 0.15, CP)  # back: bumpless to the demand
    assert out.mode == 'braking' and out.T_B_ref == 2500.0
    out, _ = controller_step(
        ControllerState(), -2000.0, -1e9, 0.01, 0.15, CP
    )  # implausible speed: fault
    assert out.mode == 'fault' and out.T_B_ref == 2000.0


def test_at_the_cut_off_the_brake_ramps_from_what_protection_held_to_the_demand():
    """A stop that reaches the cut-off in slide protection: no step to the demand (0.7.0)."""
    from sdbm_ros.core.controller import LOW_SPEED_RAMP_S

    # a train that ends its stop: slowing at 0.5 m/s^2 (HANDOVER_DECEL)
    st = ControllerState(mode_id=MODES.index('slide_protection'), brake_prev=1000.0, v_rate=-0.5)
    refs = []
    for _ in range(int(LOW_SPEED_RAMP_S * CP.rate_hz) + 5):
        out, st = controller_step(st, -4000.0, 0.5, 0.9, 0.45, CP)
        assert out.mode == 'low_speed'
        refs.append(out.T_B_ref)
    steps = np.diff([1000.0] + refs)
    assert steps.max() <= 4000.0 / (LOW_SPEED_RAMP_S * CP.rate_hz) + 1e-9
    assert refs[0] < 1100.0 and refs[-1] == 4000.0


def _check_runs(modes):
    """Return the length of each run of 'speed_check' in ``modes`` [samples]."""
    runs, n = [], 0
    for m in modes:
        if m == 'speed_check':
            n += 1
        elif n:
            runs.append(n)
            n = 0
    return runs


def test_a_speed_check_release_lasts_its_check_time_while_the_wheel_rolls_up():
    """
    0.7.0: the release lasted only until the loop stopped limiting (about 0.3 s).

    The wheel rolls up (s = 0) as soon as the brake is off; the loop, whose output the release
    overrides, stops limiting then, which ended the release before a brake that held 4 kN m was
    below the estimator's free torque.
    """
    from dataclasses import replace as _replace

    p = _replace(CP, check_period=6.0, check_time=0.45)
    st = ControllerState()
    modes = []
    for k in range(int(8.0 * p.rate_hz)):
        in_release = modes[-1:] == ['speed_check']
        s = 0.0 if in_release else 0.35  # sliding past s_R, rolled up once released
        out, st = controller_step(st, -4000.0, 15.0, s, s * 15.0, p)
        modes.append(out.mode)
    runs = _check_runs(modes)
    assert runs, sorted(set(modes))
    assert all(abs(r - 0.45 * p.rate_hz) <= 1 for r in runs), runs


def _release_lengths(tau, brake_left=0.0, v=15.0, seconds=14.0):
    """
    Return how long each check's release lasts [s] (the train at ``v`` [m/s], steady).

    Released, the wheel rolls up from a slide at s = 0.35 as a wheel does whose creep force
    is proportional to its creep velocity: towards ``v`` with the time constant ``tau`` [s];
    the brake it reports is ``brake_left`` [N m] while released.
    """
    from dataclasses import replace as _replace

    p = _replace(CP, check_period=6.0, check_time=0.45)
    st = ControllerState()
    w_slide = 0.65 * v
    w, modes = w_slide, []
    for _ in range(int(seconds * p.rate_hz)):
        released = modes[-1:] == ['speed_check']
        w = w + min(p.Ts / tau, 1.0) * (v - w) if released else w_slide
        T_B = brake_left if released else 4000.0
        v_s = v - w
        # (the wheel's omega feeds only the adhesion estimate: a radius of 0.5 m will do)
        out, st = controller_step(st, -4000.0, v, v_s / v, v_s, p, wheel=(w / 0.5, 0.0, T_B))
        modes.append(out.mode)
    return [n * p.Ts for n in _check_runs(modes)]


def test_a_check_release_lasts_while_its_wheel_still_rolls_up_within_check_extend_s():
    """
    0.12.0: at 160 km/h a released wheel rose at 0.9-1.9 m/s^2 past the release's end.

    The estimator never took it as rolling, and for 60 s no check corrected the estimate.
    """
    from sdbm_ros.core.controller import CHECK_EXTEND_S

    quick = _release_lengths(tau=0.05)  # rising below 0.3 m/s^2 after 0.29 s: check_time
    assert quick and all(abs(r - 0.45) <= 0.006 for r in quick), quick
    slow = _release_lengths(tau=0.1)  # ... after 0.52 s: past check_time, within the extension
    assert slow and all(0.5 <= r <= 0.45 + CHECK_EXTEND_S - 0.03 for r in slow), slow
    crawl = _release_lengths(tau=0.5)  # ... after 1.8 s: the release ends at the extension's end
    assert crawl and all(abs(r - 0.45 - CHECK_EXTEND_S) <= 0.006 for r in crawl), crawl
    held = _release_lengths(tau=0.05, brake_left=80.0)  # a brake not yet free: extended
    assert held and all(abs(r - 0.45 - CHECK_EXTEND_S) <= 0.006 for r in held), held
    # the extension never makes two SDBMs' releases overlap
    from sdbm_ros.core.controller import CHECK_FREE_TORQUE, CHECK_STAGGER
    from sdbm_ros.core.estimator import EstimatorParams

    assert 0.45 + CHECK_EXTEND_S < CHECK_STAGGER * 0.45
    # "free" means for the release what it means for the estimator
    assert CHECK_FREE_TORQUE == EstimatorParams().free_torque


def _return_from_a_check(v):
    """Return the largest brake-reference step [N m] in the 0.3 s after a check at ``v`` [m/s]."""
    from dataclasses import replace as _replace

    p = _replace(CP, check_period=6.0, check_time=0.45)
    st = ControllerState()
    refs, modes = [], []
    for _ in range(int(7.0 * p.rate_hz)):
        # sliding past s_R, rolled up once released, and still rolling after the release
        s = 0.0 if 'speed_check' in modes[-100:] else 0.35
        out, st = controller_step(st, -4000.0, v, s, s * v, p)
        refs.append(out.T_B_ref)
        modes.append(out.mode)
    end = max(i for i, m in enumerate(modes) if m == 'speed_check') + 1
    return max(abs(b - a) for a, b in zip(refs[end - 1:end + 60], refs[end:end + 60]))


def test_near_standstill_the_brake_returns_from_a_check_on_a_ramp():
    """Below SOFT_RETURN_V (9 km/h) the loop's step back to the demand locked wheels."""
    from sdbm_ros.core.controller import LOW_SPEED_RAMP_S, SOFT_RETURN_V

    ramp_step = 4000.0 * CP.Ts / LOW_SPEED_RAMP_S
    assert _return_from_a_check(SOFT_RETURN_V - 0.1) <= ramp_step + 1e-9
    assert _return_from_a_check(SOFT_RETURN_V + 0.1) > 10 * ramp_step  # the premise: a step


def _engages(v, s):
    """Return True if 0.2 s at speed ``v`` and creepage ``s`` (s_R = 0.03) engage the WSP."""
    from dataclasses import replace as _replace

    p = _replace(CP, s_ref=0.03, check_period=0.0)
    st = ControllerState()
    modes = []
    for _ in range(int(0.2 * p.rate_hz)):
        out, st = controller_step(st, -4000.0, v, s, s * v, p)
        modes.append(out.mode)
    return 'slide_protection' in modes


def test_near_standstill_the_wsp_takes_over_only_from_a_creep_velocity():
    """A tooth's lag of the encoder at 1 m/s reads as creepage 0.02-0.04 (ENGAGE_V_S_MIN)."""
    from sdbm_ros.core.controller import ENGAGE_V_S_MIN

    s = 0.04  # past s_R = 0.03
    assert not _engages(0.9 * ENGAGE_V_S_MIN / s, s)
    assert _engages(1.1 * ENGAGE_V_S_MIN / s, s)  # the premise: a real creep velocity does


def _check_starts(stray, seconds=40.0):
    """
    Return when the checks' releases begin in ``seconds`` of slide protection [s].

    The train slows at 0.5 m/s^2 from 45 m/s; the reference speed the controller reads runs
    ahead of it at ``stray`` [m/s^2] (0: it is right), and each check's release brings it back
    to the train's within the check time.
    """
    from dataclasses import replace as _replace

    p = _replace(CP, check_period=6.0, check_time=0.45)
    st = ControllerState()
    modes, starts, err = [], [], 0.0
    for k in range(int(seconds * p.rate_hz)):
        t = k * p.Ts
        in_release = modes[-1:] == ['speed_check']
        if in_release and modes[-2:-1] != ['speed_check']:
            starts.append(round(t - p.Ts, 3))
        err = max(err - 4.0 * p.Ts, 0.0) if in_release else err + stray * p.Ts
        v = 45.0 - 0.5 * t + err
        s = 0.0 if in_release else 0.35
        out, st = controller_step(st, -4000.0, v, s, s * v, p)
        modes.append(out.mode)
    return starts


def test_checks_that_find_the_reference_speed_right_come_less_often():
    from sdbm_ros.core.controller import CHECK_BACKOFF

    starts = _check_starts(0.0, seconds=80.0)  # from 45 m/s to 5 m/s
    assert starts[0] == pytest.approx(6.0 - 0.45, abs=0.02)  # the first after one period
    assert len(starts) >= 4
    # each right check doubles the period, up to CHECK_BACKOFF times it
    want = [min(6.0 * 2.0 ** (i + 1), 6.0 * CHECK_BACKOFF) for i in range(len(starts) - 1)]
    assert CHECK_BACKOFF * 6.0 in want  # the premise: the cap is reached
    assert np.allclose(np.diff(starts), want, atol=0.02), (np.diff(starts), want)


def test_checks_that_correct_it_keep_the_configured_period():
    starts = _check_starts(0.03)  # 0.18 m/s per period: between CHECK_RIGHT and CHECK_WRONG
    assert len(starts) >= 6
    assert np.allclose(np.diff(starts), 6.0, atol=0.02)


def test_checks_that_correct_it_by_much_come_twice_as_often():
    """0.11.1: downhill_100's estimate lagged 0.8 m/s while the learned offset converged."""
    from sdbm_ros.core.controller import CHECK_WRONG

    starts = _check_starts(0.2)  # 1.1 m/s by the first check, 0.6 m/s per half period
    assert 0.2 * 3.0 > CHECK_WRONG  # the premise
    assert starts[0] == pytest.approx(6.0 - 0.45, abs=0.02)
    assert len(starts) >= 10
    assert np.allclose(np.diff(starts), 3.0, atol=0.02)


def _release_starts(index, v0, decel=0.5, seconds=6.0):
    """
    Return when the checks' releases of SDBM ``index`` begin [s] as the train slows.

    In slide protection from ``v0`` [m/s] at ``decel`` [m/s^2]; each release lets the wheel roll.
    """
    from dataclasses import replace as _replace
    from sdbm_ros.core.controller import check_offset

    p = _replace(CP, check_period=6.0, check_time=0.45)
    st = ControllerState(check_clock=check_offset(index, p), sdbm_index=index)
    modes, starts = [], []
    for k in range(int(seconds * p.rate_hz)):
        t = k * p.Ts
        in_release = modes[-1:] == ['speed_check']
        if in_release and modes[-2:-1] != ['speed_check']:
            starts.append(t - p.Ts)
        v = v0 - decel * t
        s = 0.0 if in_release else 0.35
        out, st = controller_step(st, -4000.0, v, s, s * v, p)
        modes.append(out.mode)
    return starts


def test_a_last_check_comes_as_the_speed_falls_towards_the_cut_off():
    """
    0.11.1: the estimate 0.2 m/s behind the train handed over at 3.7 km/h; every wheel locked.

    As the reference speed falls through FINAL_CHECK_SHARE times the cut-off a wheel checks,
    staggered by its index as the clocks are, unless it checked within FINAL_CHECK_GAP.
    """
    from sdbm_ros.core.controller import CHECK_STAGGER, FINAL_CHECK_GAP, FINAL_CHECK_SHARE

    from sdbm_ros.core.controller import FIRST_CHECK_S

    v_final = FINAL_CHECK_SHARE * CP.v_cutoff
    t_cross = (5.0 - v_final) / 0.5  # 6.67 s: SDBM 1's first check (FIRST_CHECK_S) long past
    starts = _release_starts(1, 5.0, seconds=8.0)
    assert len(starts) == 2 and abs(starts[0] - FIRST_CHECK_S) <= 2 * CP.Ts, starts
    assert t_cross - (starts[0] + 0.45) > FINAL_CHECK_GAP  # the premise
    assert abs(starts[1] - t_cross) <= 2 * CP.Ts, starts
    # SDBM 2, its clock 0.675 s + 4 s at the crossing: its turn, a stagger later (its clock's
    # own turn would have come at 4.875 s)
    t2 = (3.67 - v_final) / 0.5
    starts = _release_starts(2, 3.67)
    assert starts and abs(starts[0] - (t2 + CHECK_STAGGER * 0.45)) <= 2 * CP.Ts, starts
    # SDBM 3's clock released it at 4.2 s: no check again at the crossing 0.47 s after that
    # (nor, with the gap of 4 s, 2.47 s after)
    for v0, gap in ((4.0, 0.47), (5.0, 2.47)):
        starts = _release_starts(3, v0, seconds=9.0)  # its turn: a stagger past the crossing
        assert starts[0] == pytest.approx(6.0 - 0.45 - 2 * CHECK_STAGGER * 0.45, abs=2 * CP.Ts)
        t_c = (v0 - v_final) / 0.5
        assert t_c - starts[0] == pytest.approx(gap, abs=0.02)  # the premise
        assert len(starts) == 1, starts
    # without the estimator's checks (check_period 0) nothing changes
    out, _ = controller_step(ControllerState(), -4000.0, v_final - 0.01, 0.35, 0.35, CP)
    assert out.mode != 'speed_check'


def _handover_speed(decel, v0=1.2):
    """Return the speed [m/s] at which a wheel in slide protection is handed the full demand."""
    st = ControllerState()
    for k in range(int(60.0 * CP.rate_hz)):
        v = max(v0 - decel * k * CP.Ts, 0.0)
        out, st = controller_step(st, -4000.0, v, 0.35, 0.35 * v, CP)
        if out.mode == 'low_speed':
            return v
        assert v == 0.0 or out.mode == 'slide_protection', (v, out.mode)
    return None


def test_the_cut_off_hands_over_only_to_a_train_that_ends_its_stop():
    """
    0.11.2: a train at the cut-off slowing at 0.05 m/s^2 (mu0 0.03 on a 20 per mille downhill).

    The full demand locked every wheel, and the locked wheels let the train gather speed again
    above the cut-off; now the protection holds on to HANDOVER_FLOOR of the cut-off speed.
    """
    from sdbm_ros.core.controller import HANDOVER_DECEL, HANDOVER_FLOOR

    assert _handover_speed(0.5) == pytest.approx(CP.v_cutoff, abs=0.5 * CP.Ts + 1e-9)
    assert _handover_speed(0.25) == pytest.approx(CP.v_cutoff, abs=0.25 * CP.Ts + 1e-9)
    crawl = 0.2 * HANDOVER_DECEL
    assert _handover_speed(crawl) == pytest.approx(HANDOVER_FLOOR * CP.v_cutoff,
                                                   abs=crawl * CP.Ts + 1e-9)
    # a brake applied below the cut-off (not in protection) gets the demand at once
    out, _ = controller_step(ControllerState(), -4000.0, 0.6, 0.35, 0.21, CP)
    assert out.mode == 'low_speed' and out.T_B_ref == 4000.0
