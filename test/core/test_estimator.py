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
P = EstimatorParams()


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


def _ahead_then(wheels, torques, v0, decel, steps):
    """Start the estimate 1 m/s ahead of a train at v0 that slows at ``decel``; step it."""
    ws0 = wheels(0, v0)
    first = replace(estimator_step(None, ws0, -4000.0, None, P, DT), v_ref=v0 + 1.0)
    out, prev_ws = [first], ws0
    for k in range(steps):
        vt = v0 - decel * k * DT
        ws = wheels(k, vt)
        out.append(estimator_step(None, ws, -4000.0, None, P, DT, torques=torques(k),
                                  wheel_prev=prev_ws, vehicle=VP, prev=out[-1]))
        prev_ws = ws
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
    """The premise of the test above: with free_rate = 100 m/s^2 the pull starts at once."""
    global P
    keep, P = P, EstimatorParams(free_rate=100.0)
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
