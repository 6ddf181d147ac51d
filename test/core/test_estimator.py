"""
Tier (a): the reference-speed estimator's free wheel and learned offset, on known inputs.

Four wheels brake and slide (the prediction carries the estimate); one is released as a
reference-speed check releases it.  The estimator must take its speed only once it rolls.
"""

from dataclasses import replace
import math

from sdbm_ros.core.estimator import estimator_step, EstimatorParams
from sdbm_ros.core.vehicle import VehicleParams

DT = 0.005
VP = VehicleParams()
#: the correction rules, taken at once: ``corr_tau``'s lag of the published estimate is tested
#: on its own (test_a_correction_reaches_the_published_estimate_through_its_lag)
P = replace(EstimatorParams(), corr_tau=0.0)


def _run(v0, steps, wheel_of, torques_of, vp=VP, p=P, demand=-4000.0, v_true=None):
    """Step the estimator: wheel_of(k, v_true) gives the 4 wheel speeds; return the estimates."""
    est, prev_ws, out = None, None, []
    for k in range(steps):
        vt = v_true(k) if v_true else v0
        ws = wheel_of(k, vt)
        est = estimator_step(
            None if est is None else est.v_ref, ws, demand, None, p, DT,
            torques=torques_of(k), wheel_prev=prev_ws, vehicle=vp, prev=est,
        )
        prev_ws = ws
        out.append(est)
    return out


def _decel(tb_sum):
    """Return the deceleration [m/s^2] the prediction takes from a sum of brake torques."""
    return tb_sum / (VP.R * VP.k * VP.M)


def _stepped(first, ws0, wheels, torques, v_of, steps):
    """Step the estimator on from ``first`` (wheels ``ws0``); v_of(k): the train [m/s]."""
    out, prev_ws = [first], ws0
    for k in range(steps):
        ws = wheels(k, v_of(k))
        out.append(estimator_step(None, ws, -4000.0, None, P, DT, torques=torques(k),
                                  wheel_prev=prev_ws, vehicle=VP, prev=out[-1]))
        prev_ws = ws
    return out


def _ahead_then(wheels, torques, v0, decel, steps):
    """Start the estimate 1 m/s ahead of a train at v0 that slows at ``decel``; step it."""
    ws0 = wheels(0, v0)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=v0 + 1.0,
                    v_raw=v0 + 1.0)
    out = _stepped(first, ws0, wheels, torques, lambda k: v0 - decel * k * DT, steps)
    return out, v0 - decel * (steps - 1) * DT


def test_a_released_wheel_pulls_the_estimate_down_only_once_it_rolls():
    """A wheel still spinning up (a deep slide on a steep rail) is no vehicle speed yet."""
    # three wheels brake with 2 kN m and slide 0.5 m/s below the train; wheel 1 is released
    # at k = 0 and spins up at 2 m/s^2 relative to the train until it rolls (k = 50)
    def wheels(k, vt):
        w1 = vt - 0.5 + min(2.0 * k * DT, 0.5)
        return (w1, vt - 0.5, vt - 0.5, vt - 0.5)

    def torques(k):
        return ((0.0, 0.0), (0.0, 2000.0), (0.0, 2000.0), (0.0, 2000.0))

    out, v_end = _ahead_then(wheels, torques, 20.0, _decel(6000.0), 200)
    vt = [20.0 - _decel(6000.0) * k * DT for k in range(200)]
    # while it spins up it is free (torques off) but not rolling: the estimate stays ahead
    ahead = [e.v_ref - v for e, v in zip(out[1:50], vt)]
    assert min(ahead) > 0.9, [round(a, 3) for a in ahead[::10]]
    # once it rolls with the train (a settled speed) it pulls the estimate to the train
    assert abs(out[-1].v_ref - v_end) < 0.05, (out[-1].v_ref, v_end)


def test_without_the_settling_rule_the_spinning_wheel_would_have_pulled():
    """The premise of the test above: with a window of +-100 m/s^2 the pull starts at once."""
    global P
    keep, P = P, EstimatorParams(free_rate=100.0, free_rise=100.0)
    try:
        def wheels(k, vt):
            return (vt - 0.5 + min(2.0 * k * DT, 0.5), vt - 0.5, vt - 0.5, vt - 0.5)

        out, _ = _ahead_then(
            wheels, lambda k: ((0.0, 0.0),) + ((0.0, 2000.0),) * 3, 20.0, _decel(6000.0), 50
        )
        assert out[-1].v_ref - (20.0 - _decel(6000.0) * 49 * DT) < 0.5
    finally:
        P = keep


def test_a_settled_free_wheel_corrects_an_estimate_that_ran_ahead():
    out, v_end = _ahead_then(
        lambda k, vt: (vt, vt - 0.5, vt - 0.5, vt - 0.5),
        lambda k: ((0.0, 0.0),) + ((0.0, 2000.0),) * 3, 20.0, _decel(6000.0), 100,
    )
    assert abs(out[-1].v_ref - v_end) < 0.05, (out[-1].v_ref, v_end)


def test_the_offset_is_learned_from_a_check_whose_wheel_corrects_before_it_counts_free():
    """
    A gradient the torques do not tell: the prediction falls 0.2 m/s^2 behind the train.

    Every 2 s one wheel is released; it rolls up to the train while its brake still decays
    (more than ``free_torque``), and is free only afterwards.  The learned offset approaches
    the gradient's 0.2 m/s^2 (it was not learned at all when only a free wheel's corrections
    counted).
    """
    a_grad = 0.2  # m/s^2 the train accelerates beyond what the torques say (a downhill)
    n_per = int(2.0 / DT)
    T_hold = 2000.0
    # the torque that brakes the whole train at 0.5 m/s^2 in the model (the prediction)
    net = 0.5 * VP.R * VP.k * VP.M / 4

    def v_true(k):
        return 30.0 - (0.5 - a_grad) * k * DT

    def wheels(k, vt):
        ph = k % n_per
        rel = ph < int(0.4 / DT)  # the check's release: the wheel rolls up within 0.05 s
        w1 = vt if rel and ph > 10 else vt - 0.3
        return (w1, vt - 0.3, vt - 0.3, vt - 0.3)

    def torques(k):
        ph = k % n_per
        if ph < int(0.4 / DT):
            tb1 = T_hold * math.exp(-ph * DT / 0.07)  # the brake's lag after the release
        else:
            tb1 = net
        return ((0.0, tb1), (0.0, net), (0.0, net), (0.0, net))

    out = _run(30.0, 10 * n_per, wheels, torques, v_true=v_true)
    assert 0.1 < out[-1].bias <= 0.25, out[-1].bias


def _slow_spin_up(p):
    """
    Every wheel slid 3 m/s below a train on a rail that carries almost nothing (mu 0.003).

    The brakes hold 100 N m; wheel 1 is released and the rail pushes it up at 0.3 m/s^2 (98
    mu: what a free wheel gets on mu0 = 0.03, A = 0.1, B = 1.2 at 4 m/s of creep velocity), for
    3 s.  The sensors' noise is a fixed jitter of +-1 mm/s on every wheel (seeded, no chance).
    Returns the largest amount by which the estimate fell below the train [m/s].
    """
    import numpy as np

    rng = np.random.default_rng(17)
    jitter = rng.uniform(-0.001, 0.001, size=(600, 4))
    decel = _decel(300.0)

    def v_true(k):
        return 40.0 - decel * k * DT

    def wheels(k, vt):
        w1 = vt - 3.0 + 0.3 * k * DT
        return tuple(w + j for w, j in zip((w1, vt - 3.0, vt - 3.0, vt - 3.0), jitter[k]))

    ws0 = wheels(0, v_true(0))
    est = replace(estimator_step(None, ws0, -4000.0, None, p, DT), v_ref=v_true(0),
                  v_raw=v_true(0))
    prev_ws, worst = ws0, 0.0
    for k in range(1, 600):
        ws = wheels(k, v_true(k))
        est = estimator_step(None, ws, -4000.0, None, p, DT,
                             torques=((0.0, 0.0),) + ((0.0, 100.0),) * 3,
                             wheel_prev=prev_ws, vehicle=VP, prev=est)
        prev_ws = ws
        worst = max(worst, v_true(k) - est.v_ref)
    return worst


def test_a_released_wheel_the_rail_pushes_up_slowly_does_not_pull_the_estimate_down():
    """The rule that a rolling wheel cannot gain on a decelerating train (free_rise)."""
    assert _slow_spin_up(P) < 0.05


def test_with_a_two_sided_window_the_slowly_spinning_wheel_would_have_pulled():
    """The premise of the test above: +-0.5 m/s^2 takes that wheel for a rolling one."""
    assert _slow_spin_up(EstimatorParams(free_rise=0.5)) > 1.0


def _episode_after_a_short_quiet_spell(learned: int = 0):
    """
    Return the offset learned when the estimate stood 3 m/s ahead after 1 s alone.

    Then wheel 1 is released and rolls with the train: its pull corrects the 3 m/s in one
    episode after 1 s alone, a rate of 3 m/s^2 that no gradient makes.  ``learned``: how many
    episodes the offset has learned from before.  Returns the offset.
    """
    def wheels(k, vt):
        w1 = vt if k >= 200 else vt - 3.5
        return (w1, vt - 3.5, vt - 3.5, vt - 3.5)

    def torques(k):
        return ((0.0, 0.0 if k >= 200 else 2000.0),) + ((0.0, 2000.0),) * 3

    ws0 = wheels(0, 20.0)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=23.0, v_raw=23.0,
                    learned=learned)
    return _stepped(first, ws0, wheels, torques, lambda k: 20.0 - _decel(8000.0) * k * DT,
                    400)[-1].bias


def _ahead_with_a_noisy_free_wheel(steps=60):
    """As above for 0.3 s (a check's free part); the free wheel's encoder noisy (0.02 rad/s)."""
    import numpy as np

    noise = np.random.default_rng(7).normal(scale=0.02 * VP.R, size=steps + 1)
    return _ahead_then(
        lambda k, vt: (vt + noise[k], vt - 0.5, vt - 0.5, vt - 0.5),
        lambda k: ((0.0, 0.0),) + ((0.0, 2000.0),) * 3, 20.0, _decel(6000.0), steps,
    )


def test_a_free_wheel_with_encoder_noise_still_corrects_the_estimate():
    """0.13.0: the settle test's second, slower pair of low-passes (SETTLE_FILTERS)."""
    out, v_end = _ahead_with_a_noisy_free_wheel()
    assert abs(out[-1].v_ref - v_end) < 0.05, (out[-1].v_ref, v_end)


def test_with_the_fast_filters_alone_the_noisy_wheel_would_not_have_settled(monkeypatch):
    """The premise: through the 10/40 ms pair alone the noisy wheel corrects little (0.12.4)."""
    import sdbm_ros.core.estimator as est

    monkeypatch.setattr(est, 'SETTLE_FILTERS', (est.SETTLE_FILTERS[0],) * 2)
    out, v_end = _ahead_with_a_noisy_free_wheel()
    assert out[-1].v_ref - v_end > 0.3, (out[-1].v_ref, v_end)


def _right_beside_a_noisy_free_wheel_sliding_deep():
    """
    Step an estimate that is right while the train barely slows (0.04 m/s^2 by the torques).

    Wheel 1 is free (released), sliding 3 m/s below the train at a constant speed, its encoder
    noisy; the others brake with 200 N m.  Returns the estimate's error after 0.3 s [m/s].
    """
    import numpy as np

    noise = np.random.default_rng(7).normal(scale=0.02 * VP.R, size=61)
    a = _decel(600.0)
    ws0 = (17.0, 19.5, 19.5, 19.5)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=20.0, v_raw=20.0)
    out = _stepped(first, ws0, lambda k, vt: (17.0 + noise[k], vt - 0.5, vt - 0.5, vt - 0.5),
                   lambda k: ((0.0, 0.0),) + ((0.0, 200.0),) * 3, lambda k: 20.0 - a * k * DT, 60)
    return out[-1].v_ref - (20.0 - a * 59 * DT)


def test_the_slower_filters_never_take_a_wheel_that_slides_for_a_rolling_one():
    """0.13.0: SLOW_DECEL_MIN and SLOW_RATE_SHARE (a sliding free wheel does not slow)."""
    assert abs(_right_beside_a_noisy_free_wheel_sliding_deep()) < 0.05


def test_without_their_guard_the_slower_filters_would_have_pulled_it_down(monkeypatch):
    """The premise: unguarded, the slower pair's test passes the sliding wheel (0.13.0 draft)."""
    import sdbm_ros.core.estimator as est

    monkeypatch.setattr(est, 'SLOW_DECEL_MIN', -1e9)
    monkeypatch.setattr(est, 'SLOW_RATE_SHARE', -1e9)
    assert _right_beside_a_noisy_free_wheel_sliding_deep() < -2.0


def test_one_episode_moves_the_learned_offset_by_at_most_a_step():
    """The first episode by at most a gradient's worth, every later one by at most a step."""
    from sdbm_ros.core.estimator import BIAS_STEP_MAX, FIRST_STEP_MAX

    assert _episode_after_a_short_quiet_spell() == -FIRST_STEP_MAX
    assert _episode_after_a_short_quiet_spell(learned=1) == -BIAS_STEP_MAX


def test_without_the_step_bounds_that_episode_would_have_taken_the_whole_bound(monkeypatch):
    """The premise: unbounded, the episode's 3 m/s over 1 s takes the offset to -bias_max."""
    import sdbm_ros.core.estimator as est

    monkeypatch.setattr(est, 'BIAS_STEP_MAX', 100.0)
    monkeypatch.setattr(est, 'FIRST_STEP_MAX', 100.0)
    assert _episode_after_a_short_quiet_spell() == -P.bias_max
    assert _episode_after_a_short_quiet_spell(learned=1) == -P.bias_max


def _first_check_on_an_uphill(learned: int, a_grad: float = 0.15):
    """
    Every wheel slides on an uphill; 1 s in, wheel 1 is released and rolls.

    The torques say 0.5 m/s^2; the train slows by ``a_grad`` [m/s^2] more (the gradient the
    prediction does not know), so after 1 s alone the estimate stands a_grad times 1 s ahead.
    Returns the learned offset after the check's episode.
    """
    net = 0.5 * VP.R * VP.k * VP.M / 4
    n_rel = int(1.0 / DT)

    def wheels(k, vt):
        return ((vt if k >= n_rel + 10 else vt - 0.3), vt - 0.3, vt - 0.3, vt - 0.3)

    def torques(k):
        tb1 = net * math.exp(-(k - n_rel) * DT / 0.07) if k >= n_rel else net
        return ((0.0, tb1), (0.0, net), (0.0, net), (0.0, net))

    ws0 = wheels(0, 20.0)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=20.0, v_raw=20.0,
                    learned=learned)
    train = [20.0]

    def v_of(k):
        # the train as the torques and the gradient slow it (wheel 1's brake decays), the
        # wheels' rotation taking its share (eq. 9: the prediction's own model); called once
        # per step, in order
        train[0] -= DT * (_decel(sum(tb for _, tb in torques(k))) + a_grad) / (
            1.0 + (VP.lam - 1.0) / VP.k)
        return train[0]

    return _stepped(first, ws0, wheels, torques, v_of, n_rel + int(0.8 / DT))[-1].bias


def test_the_first_check_teaches_the_whole_gradient_later_ones_a_share():
    """
    Nothing learned yet: the first episode takes the whole rate its error says.

    Uphill, before the first check the estimate runs ahead of the train and the wheels held at
    the measured reference roll at almost no true creepage (the rail grid's 40 km/h stops
    uphill); a first episode at ``bias_gain`` (0.5) left half the gradient to the next check.
    """
    whole = _first_check_on_an_uphill(0)
    assert abs(-whole - 0.15) < 0.03, whole  # (the sign: uphill slows the train)
    assert abs(_first_check_on_an_uphill(1) - P.bias_gain * whole) < 0.02


def test_a_first_check_that_says_less_than_a_gradient_teaches_only_a_share():
    """Below FIRST_RATE_MIN (5 per mille) the first episode is the sensors' and model's error."""
    from sdbm_ros.core.estimator import FIRST_RATE_MIN

    small = 0.6 * FIRST_RATE_MIN
    assert abs(-_first_check_on_an_uphill(0, small) - P.bias_gain * small) < 0.005
    assert abs(-_first_check_on_an_uphill(0, 2 * FIRST_RATE_MIN) - 2 * FIRST_RATE_MIN) < 0.01


def _start(p):
    """Start from standstill: 4 x 4000 N m of drive; the encoders read ~0 for 0.25 s."""
    a = 4 * 4000.0 / (VP.R * VP.k * VP.M) / (1.0 + (VP.lam - 1.0) / VP.k)  # eqs. (1), (2), (9)

    def wheels(k, vt):
        return [0.002 if k * DT < 0.25 else vt] * 4  # their noise, then rolling with the train

    return a, _run(0.0, 160, wheels, lambda k: [(4000.0, 0.0)] * 4, p=p, demand=4000.0,
                   v_true=lambda k: a * k * DT)


def test_a_start_from_standstill_is_carried_by_the_prediction_until_the_wheels_resolve():
    a, est = _start(P)
    vt = a * 159 * DT
    assert vt > 0.5  # premise: the train is well past the encoders' resolution
    assert abs(est[-1].v_ref - vt) < 0.02
    assert max(e.v_ref for e in est[:50]) <= P.v_resolved  # the prediction alone, up to it


def test_without_it_the_estimate_stays_behind_the_train_for_good():
    a, est = _start(replace(P, v_resolved=0.001))
    vt = a * 159 * DT
    assert vt - est[-1].v_ref > 0.2  # the 0 of the unresolved wheels held it back


def _lagging_start(p):
    """
    Start from standstill; past their first teeth the encoders read late.

    A period measurement is the speed of half a tooth's travel ago (100 teeth: 29 mm of
    rail), a sample's delay on top: 53 ms at 0.3 m/s, 19 ms at 1 m/s.
    """
    a = 4 * 4000.0 / (VP.R * VP.k * VP.M) / (1.0 + (VP.lam - 1.0) / VP.k)  # eqs. (1), (2), (9)
    tooth = 2.0 * math.pi / 100 * VP.R

    def wheels(k, vt):
        lag = tooth / (2.0 * max(vt, 1e-3)) + DT
        return [0.002 if k * DT < 0.25 else max(vt - a * lag, 0.0)] * 4

    return a, _run(0.0, 240, wheels, lambda k: [(4000.0, 0.0)] * 4, p=p, demand=4000.0,
                   v_true=lambda k: a * k * DT)


def test_encoders_that_lag_at_low_speed_do_not_hold_the_estimate_back():
    a, est = _lagging_start(P)
    vt = a * 239 * DT
    assert vt > P.v_resolved + 0.1  # premise: the run ends past the resolution
    assert vt - est[-1].v_ref < 0.025  # a tooth's lag at 1 m/s


def test_resolved_at_the_first_teeth_the_estimate_follows_the_lag_for_good():
    a, est = _lagging_start(replace(P, v_resolved=0.3))
    vt = a * 239 * DT
    assert vt - est[-1].v_ref > 0.05  # the lagging readings pulled it down; nothing lifts it


def _drive_then_brake(p):
    """Wheels that spin 0.4 m/s ahead while driven; braking begins, the drive decays."""
    v0 = 8.0

    def torques(k):
        td = 4000.0 * math.exp(-k * DT / 0.1)
        return [(td, 2000.0)] * 4

    def wheels(k, vt):
        # the wheels stay ahead while their drive still beats the brake
        return [vt + (0.4 if torques(k)[0][0] > 2000.0 else 0.0)] * 4

    first = estimator_step(None, [v0] * 4, 4000.0, None, p, DT)
    out, prev_ws = [first], [v0] * 4
    for k in range(40):
        ws = wheels(k, v0)
        out.append(estimator_step(None, ws, -4000.0, None, p, DT, torques=torques(k),
                                  wheel_prev=prev_ws, vehicle=VP, prev=out[-1]))
        prev_ws = ws
    return out


def test_wheels_still_driven_when_braking_begins_do_not_lift_the_estimate():
    est = _drive_then_brake(P)
    assert max(e.v_ref for e in est) < 8.0 + 0.03


def test_bounded_by_every_wheel_the_estimate_would_have_risen_to_the_driven_ones():
    # a drive 2000 N m above the brake still counts as agreeing with it: the driven wheels bound
    est = _drive_then_brake(replace(P, free_torque=2500.0))
    assert max(e.v_ref for e in est) > 8.0 + 0.08  # at the estimate's rise bound


def test_a_correction_reaches_the_published_estimate_through_its_lag():
    """corr_tau: the published estimate takes the prediction at once and a correction lagged."""
    p = EstimatorParams()
    assert p.corr_tau > 0.0  # shipped on
    decel = _decel(4000.0)
    torques = ((0.0, 1000.0),) * 4

    def run(params):
        # the estimate starts 0.03 m/s below the train; wheel 1 rolls with the train (the
        # braking bound lifts the estimate to it), the others slide 0.1 m/s below it
        ws0 = (20.0,) + (19.9,) * 3
        est = [replace(estimator_step(None, ws0, -4000.0, None, params, DT), v_ref=19.97,
                       v_raw=19.97)]
        prev_ws = ws0
        for k in range(1, 201):
            v = 20.0 - decel * k * DT
            ws = (v,) + (v - 0.1,) * 3
            est.append(estimator_step(None, ws, -4000.0, None, params, DT, torques=torques,
                                      wheel_prev=prev_ws, vehicle=VP, prev=est[-1]))
            prev_ws = ws
        return est

    lagged, at_once = run(p), run(replace(p, corr_tau=0.0))
    # the estimator's own estimate is the same: the lag is in what it publishes only
    assert all(abs(a.v_raw - b.v_ref) < 1e-12 for a, b in zip(lagged, at_once))
    # each sample's rise beyond the prediction's fall: at once up to the rise bound (0.0075
    # m/s a sample), lagged a few per cent of the 0.03 m/s

    def rises(est):
        return [b.v_ref - a.v_ref + decel * DT for a, b in zip(est, est[1:])]
    assert max(rises(at_once)) > 0.007
    assert max(rises(lagged)) < 0.2 * max(rises(at_once)), max(rises(lagged))
    # it approaches from below, and after five time constants it has all but e^-5 of it
    assert all(a.v_ref <= b.v_ref + 1e-12 for a, b in zip(lagged, at_once))
    k5 = int(round(5 * p.corr_tau / DT))
    assert 0.0 <= at_once[k5].v_ref - lagged[k5].v_ref < 0.03 * math.exp(-4.0)
    assert abs(lagged[-1].v_ref - at_once[-1].v_ref) < 1e-4


def _late_partial_checks(a_grad=0.15, alone_s=20.0, free_s=0.05, gap_s=8.0):
    """
    Every wheel slides on an uphill for ``alone_s``; then two checks, ``gap_s`` apart.

    Each check's wheel rolls with the train for ``free_s`` only, once its brake is free (the
    release ended as it does at 160 km/h, where a released wheel rolls up late), so its pull
    corrects only part of the error the prediction gathered.  Returns (the learned offset after
    each check's episode, the estimate's error [m/s] after the first check).
    """
    net = 0.5 * VP.R * VP.k * VP.M / 4
    checks = (int(alone_s / DT), int((alone_s + gap_s) / DT))
    n_rel = int(0.3 / DT)  # the brake decays below free_torque, then the wheel rolls
    n_free = int(free_s / DT)

    def released(k):
        return next((k - c for c in checks if 0 <= k - c < n_rel + n_free), None)

    def wheels(k, vt):
        r = released(k)
        return ((vt if r is not None and r >= 10 else vt - 0.3), vt - 0.3, vt - 0.3, vt - 0.3)

    def torques(k):
        r = released(k)
        tb1 = net if r is None else (net * math.exp(-r * DT / 0.07) if r < n_rel else 0.0)
        return ((0.0, tb1), (0.0, net), (0.0, net), (0.0, net))

    ws0 = wheels(0, 30.0)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=30.0, v_raw=30.0)
    train = [30.0]

    def v_of(k):
        # the train as the torques and the gradient slow it (as _first_check_on_an_uphill)
        train[0] -= DT * (_decel(sum(tb for _, tb in torques(k))) + a_grad) / (
            1.0 + (VP.lam - 1.0) / VP.k)
        return train[0]

    trains = []
    out = _stepped(first, ws0, wheels, torques, lambda k: trains.append(v_of(k)) or trains[-1],
                   checks[1] + int(1.0 / DT))
    after_first = checks[0] + int(1.0 / DT)
    return ((out[after_first].bias, out[-1].bias),
            out[after_first].v_ref - trains[after_first - 1])


def test_a_check_that_corrects_part_of_a_late_error_still_teaches_the_whole_gradient():
    """
    0.15.1: the rest of an error gathered over 20 s was taken for a rate of the 8 s since.

    At 160 km/h the released wheels roll up too late for the estimator to take them as rolling
    for more than a few samples; their pull corrects part of the error, and the next check the
    rest.  The offset must learn the gradient from both (measured on the rail grid with encoder
    noise, 20 per mille uphill from 160 km/h: -0.26 m/s^2 learned against -0.196, the estimate
    fell behind the train and every wheel locked at 3.3 km/h).
    """
    (b1, b2), err = _late_partial_checks()
    assert err > 0.5, err  # the premise: the first check corrected only part of the error
    assert abs(-b1 - 0.15) < 0.02, b1  # the first teaches the whole gradient, and no more
    assert abs(-b2 - 0.15) < 0.02, b2  # the second finds it right (what the first left counts)


def test_without_counting_what_a_pull_left_those_checks_would_have_learned_it_wrong(monkeypatch):
    """The premise: the partial correction took its part of the error for the whole."""
    monkeypatch.setattr('sdbm_ros.core.estimator.LEFT_MIN', math.inf)
    (b1, _), _ = _late_partial_checks()
    assert -b1 < 0.12, b1  # two thirds of the gradient
