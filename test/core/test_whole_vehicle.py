"""
A whole vehicle offline: the coupled body, rail conditioning, gradient, sensors, estimator.

The offline loop (:func:`sdbm_ros.core.closed_loop.simulate_vehicle`) is what the vehicle
graph computes in simulated time (test/system/test_vehicle_graph.py shows it).
"""

import numpy as np
import pytest
from sdbm_ros.core.closed_loop import simulate_scenario, simulate_vehicle
from sdbm_ros.core.config import config_path
from sdbm_ros.core.design import load_design_config
from sdbm_ros.core.estimator import EstimatorParams
from sdbm_ros.core.scenario import load_scenario
from sdbm_ros.core.sensors import Encoder, EncoderParams
from sdbm_ros.core.track import RailState, track_from_mapping

_, SETUP, _ = load_design_config(config_path('design.yaml'))


def test_the_coupled_vehicle_on_one_rail_is_the_paper_n_th_part_model():
    # every wheel on the same rail with the same torques: the body's mean creep force is each
    # wheel's, so the coupled model reproduces the independent one (to the last bit here)
    sc = load_scenario('fig6')
    ref = simulate_scenario(SETUP, sc)
    for tr in simulate_vehicle(SETUP, sc, 4):
        assert tr.t.size == ref.t.size
        assert np.max(np.abs(tr.v - ref.v)) < 1e-9 and np.max(np.abs(tr.omega - ref.omega)) < 1e-9


def test_wheels_on_different_rail_feel_one_body():
    # a track whose patch the leading wheels meet first: the body speed is one for all wheels,
    # their creep differs
    sc = load_scenario('track_sudden_drop')
    trs = simulate_vehicle(SETUP, sc, 4)
    n = min(t.t.size for t in trs)
    assert all(np.array_equal(trs[0].v[:n], t.v[:n]) for t in trs)
    x = trs[0].x
    i = int(np.argmax(x >= 125.0))  # the leading wheels on the leaves, the trailing ones not
    assert trs[0].s[i] > trs[2].s[i] + 0.05


def test_rail_conditioning_lets_the_trailing_wheels_brake_harder():
    """
    The trade-off of issue #17, point 8, on track_low_adhesion_recovery.

    With the paper's fixed s_R = 0.3 every wheel slides past the track's conditioning threshold
    (|s| >= 0.05) and cleans the leaves for the wheels behind; the adaptive reference holds the
    wheels near the peak (s = 0.01-0.04), below it, so the rail stays as it is, and still stops
    the vehicle shorter (measured: 573 m against 670 m; ideal 542 m).
    """
    from dataclasses import replace

    sc = load_scenario('track_low_adhesion_recovery')
    c = SETUP.controller
    fixed = replace(SETUP, controller=replace(
        c, seek_b=replace(c.seek_b, enabled=False), seek_d=replace(c.seek_d, enabled=False)
    ))

    def on_patch(tr):
        sel = (tr.x > 100.0) & (tr.x < 300.0) & (tr.demand < 0)
        return float(np.mean(tr.T_B[sel]))

    trs = simulate_vehicle(fixed, sc, 4)
    tb = [on_patch(t) for t in trs]
    assert tb[3] > tb[2] > tb[1] > tb[0], tb  # wheel after wheel on cleaner rail
    assert tb[3] > 1.05 * tb[0]
    adaptive = simulate_vehicle(SETUP, sc, 4)
    # measured: 573 m against 670 m (ideal 542 m)
    assert adaptive[0].x[-1] < 0.9 * trs[0].x[-1], (adaptive[0].x[-1], trs[0].x[-1])
    for t in (*trs, *adaptive):
        assert not np.any((t.omega <= 0.0) & (t.v > 1.0))  # no wheel locks


def test_rail_state_cleans_only_under_sliding_wheels():
    tr = track_from_mapping(
        {
            'segments': [
                {'from': 0.0, 'condition': 'dry'},
                {
                    'from': 10.0,
                    'condition': 'leaves',
                    'conditioning': {'per_pass': 0.5, 'min_creepage': 0.05, 'cleans_to': 'dry'},
                },
            ]
        },
        where='t',
    )
    r = RailState(tr)
    mu = r.creep_at(12.5).mu0
    r.wheel_passed(11.0, 14.0, 0.01)  # rolling: nothing cleaned
    assert r.creep_at(12.5).mu0 == mu
    r.wheel_passed(11.0, 14.0, 0.2)  # sliding: half of the contaminant gone
    assert r.creep_at(12.5).mu0 == pytest.approx(0.5 * mu + 0.5 * 0.5)
    assert r.creep_at(5.0).mu0 == 0.5  # the dry rail before is untouched


def test_an_uphill_gradient_shortens_the_stop():
    flat = track_from_mapping({'segments': [{'from': 0.0, 'condition': 'wet'}]}, where='f')
    hill = track_from_mapping(
        {'segments': [{'from': 0.0, 'condition': 'wet', 'gradient': 20.0}]}, where='h'
    )
    import dataclasses

    sc = load_scenario('track_sudden_drop')
    d = {}
    for name, t in (('flat', flat), ('hill', hill)):
        trs = simulate_vehicle(SETUP, dataclasses.replace(sc, track=t), 4)
        d[name] = trs[0].x[-1]
    # 20 per mille is 0.196 m/s^2 more deceleration: a few per cent of a ~1 m/s^2 stop
    assert d['hill'] < 0.95 * d['flat']


def test_the_encoder_measures_the_speed_from_its_edges():
    e = Encoder(EncoderParams(pulses_per_rev=100, window=1, noise=0.0, delay=0), 0.005, 1, 40.0)
    a = 0.0
    out = []
    for k in range(1, 200):
        a += 40.0 * 0.005
        out.append(e.sample(k * 0.005, a, 40.0))
    assert np.allclose(out[5:], 40.0, rtol=1e-3)


def test_with_sensors_and_the_estimator_the_stop_is_stable_and_at_most_8_percent_longer():
    sc = load_scenario('track_sudden_drop')
    true = simulate_vehicle(SETUP, sc, 4)
    est = simulate_vehicle(SETUP, sc, 4, estimator=EstimatorParams())
    for a, b in zip(true, est):
        assert not np.any((b.omega <= 0.0) & (b.v > 1.0))  # no lock-up
        assert b.x[-1] <= 1.08 * a.x[-1], (a.x[-1], b.x[-1])
        braking = (b.demand < 0) & (b.v > 2.0)
        assert np.max(np.abs(b.v_est - b.v)[braking]) < 0.5  # the estimate follows the vehicle
    # the loop does not chatter on sensor noise (the reference-speed checks, mode speed_check,
    # and the second after each are planned: not counted, as sdbm analyze vehicle counts)
    m = est[0].mode
    chk = np.convolve((m == 'speed_check').astype(float), np.ones(200))[: m.size]
    m = m[chk == 0]
    changes = np.sum(m[1:] != m[:-1])
    assert changes < 20, changes


@pytest.mark.long
@pytest.mark.parametrize('mu0,A,B,v_kmh,gradient,least,noise', [
    (0.05, 0.7, 0.15, 160.0, 20.0, 0.8, None),
    (0.12, 0.3, 0.8, 40.0, -20.0, 0.8, None),
    (0.03, 0.3, 0.8, 40.0, -20.0, 0.7, None),
    (0.03, 0.7, 0.15, 160.0, 20.0, 0.9, 0.02),
])
def test_no_wheel_locks_at_the_end_of_a_stop_on_the_grid_rails_that_locked_them(
    tmp_path, mu0, A, B, v_kmh, gradient, least, noise
):
    """
    Four rails of bench/rail_grid.py that locked every wheel: three on 0.11.1, one on 0.15.1.

    The first two: the estimate ran 0.2 m/s behind the train at the end of the stop, so the
    hand-over to the full demand came at 3.7 km/h and the wheels locked above the cut-off
    (3 km/h); the last reference-speed check before the cut-off (controller.FINAL_CHECK_SHARE)
    corrects it.  The third: the train reached the cut-off slowing at 0.05 m/s^2 after 372 s,
    the full demand locked every wheel and their sliding friction let it gather speed again on
    the 20 per mille downhill; the protection now holds on while the train does not slow
    (controller.HANDOVER_DECEL) and the train stops.  The fourth, with 0.02 rad/s of encoder
    noise: the checks' wheels rolled up too late to correct more than part of an estimate that
    ran 8 m/s ahead, the learned offset took the rest for a rate (-0.26 m/s^2 against the
    gradient's -0.196), the estimate fell behind the train and the hand-over came at a true
    0.93 m/s; what a pull left now counts (estimator.LEFT_MIN).
    """
    from dataclasses import replace

    import yaml
    from sdbm_ros.tools.vehicle_study import _setup, measures, param_files

    setup, sensors, estimator = _setup(param_files(None))  # the shipped sensors and estimator
    if noise is not None:
        sensors = replace(sensors, encoder=replace(sensors.encoder, noise=noise))
    track = tmp_path / 'rail.yaml'
    track.write_text(yaml.safe_dump({'name': 'rail', 'segments': [
        {'from': 0.0, 'condition': {'mu0': mu0, 'A': A, 'B': B}, 'gradient': gradient}]}))
    sc_file = tmp_path / 'stop.yaml'
    sc_file.write_text(yaml.safe_dump({
        'name': 'stop', 'track': str(track), 'wheel_positions': [0.0, 2.5, 15.0, 17.5],
        'initial': {'v': round(v_kmh / 3.6, 4)},
        'demand': [{'t': 0.0, 'torque': -6000.0, 'ramp': 0.5}],
        'end': {'standstill_hold': 1.0, 'max_duration': 400.0},
    }))
    sc = load_scenario(str(sc_file))
    trs = simulate_vehicle(setup, sc, 4, sensors=sensors, estimator=estimator)
    m = measures(sc, trs, setup)
    assert m['lockups'] == 0, m
    v_cut = setup.controller.v_cutoff
    for tr in trs:
        above = (tr.demand < 0) & (tr.v > v_cut)
        assert not np.any(above & ((tr.omega < 0.5) | (tr.s > 0.9)))  # bag check's definition
        i = int(np.argmax(tr.mode == 'low_speed'))  # the hand-over
        assert tr.v[i] - tr.v_est[i] < 0.1, (tr.t[i], tr.v[i], tr.v_est[i])
        assert tr.v[-1] < 0.05  # stopped
    assert m['utilisation'] > least, m


def test_the_apply_rate_binds_in_the_catch_and_at_low_speed_only():
    """
    brake_apply_window (issue #17, the valve's wear): the rise limit in the catch, at low speed.

    fig6, the whole vehicle with measured speeds, 20000 N m/s in the shipped window: in the first
    brake_apply_window of each episode of slide protection, and below APPLY_BELOW_V, the brake
    reference rises by at most brake_apply_rate a sample; between, the loop rises freely (the
    chatter of a steady hold is left alone: the limit throughout cost the rail grid's short
    uphill stops up to 0.095 of the adhesion, README).
    """
    from dataclasses import replace

    from sdbm_ros.core.controller import APPLY_BELOW_V
    from sdbm_ros.tools.vehicle_study import _setup, param_files

    setup, sensors, est = _setup(param_files(None))
    assert setup.controller.brake_apply_rate == 0.0  # shipped off (README: why)
    p = replace(setup.controller, brake_apply_rate=20000.0)
    assert p.brake_apply_window > 0.0
    setup = replace(setup, controller=p)
    cap = p.brake_apply_rate * p.Ts
    trs = simulate_vehicle(setup, load_scenario('fig6'), setup.vehicle.n, sensors=sensors,
                           estimator=est)
    free_rises = 0
    for tr in trs:
        mode = np.asarray(tr.mode)
        inside = (mode == 'slide_protection') | (mode == 'speed_check')
        # samples of the episode before each one (the controller's slide_time at that step)
        before = np.zeros(len(mode), dtype=int)
        for k in range(1, len(mode)):
            before[k] = before[k - 1] + 1 if inside[k - 1] else 0
        pair = (mode[1:] == 'slide_protection') & (mode[:-1] == 'slide_protection')
        rise = np.diff(tr.T_B_ref)
        # the estimate, not the true speed, decides: keep 0.3 m/s off the threshold
        window = pair & ((before[1:] * p.Ts < p.brake_apply_window - 1e-9)
                         | (tr.v[1:] < APPLY_BELOW_V - 0.3))
        assert window.sum() > 100
        assert rise[window].max() <= cap + 1e-6, rise[window].max()
        free = (pair & (before[1:] * p.Ts > p.brake_apply_window)
                & (tr.v[1:] > APPLY_BELOW_V + 0.3))
        free_rises += int((rise[free] > cap + 1.0).sum())
    assert free_rises > 0  # outside the window the loop's rise is its own
