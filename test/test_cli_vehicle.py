"""`sdbm analyze vehicle`: a whole vehicle offline, true against measured speed."""

import json
import subprocess

import numpy as np
import pytest

TRACK = """
name: short_patch
segments:
  - {from: 0.0, condition: dry}
  - {from: 20.0, condition: leaves, conditioning: {per_pass: 0.4, min_creepage: 0.05}}
"""
SCENARIO = """
name: short_vehicle
track: TRACK
wheel_positions: [0.0, 2.5, 15.0, 17.5]
initial: {v: 10.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 0.5, max_duration: 60.0}
"""


def test_analyze_vehicle_measures_true_and_measured_speed(sdbm_cmd, tmp_path):
    """
    The paper's fixed s_R = 0.3 (the leading wheels slide and clean the leaves).

    And the shipped adhesion-seeking reference: the stop close to the ideal.
    """
    (tmp_path / 'short_patch.yaml').write_text(TRACK)
    sc = tmp_path / 'short_vehicle.yaml'
    sc.write_text(SCENARIO.replace('TRACK', str(tmp_path / 'short_patch.yaml')))
    cmd = [sdbm_cmd, 'analyze', 'vehicle', '--scenario', str(sc), '--noise', '0.0', '--json']
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)['rows']
    # the reference-speed checks run with measured speeds only; what they cost is a share of
    # what the wheels left on the rail
    assert rows[0]['checks'] == 0 and rows[0]['checks_loss_share'] == 0.0, rows[0]
    for row in rows[1:]:
        assert row['checks'] >= 1 and 0.0 < row['checks_loss_share'] < 1.0, row
    for row in rows:
        assert row['extension'] < 0.1, row  # within 10 % of the ideal stop
        assert max(x for x in row['slide_mean_s'] if x is not None) < 0.1  # near the peak
        # the drop to leaves at 20 m: the leading wheel back in band as bag check measures it
        assert 0.0 <= row['recovery_s'] < 1.0 and row['not_recovered'] == 0, row
        assert row['traction_share'] is None  # no driving
    fixed = tmp_path / 'fixed.yaml'  # the shipped loops with the paper's fixed references
    fixed.write_text(
        '/**/controller:\n  ros__parameters:\n'
        '    s_seek: {enabled: false}\n    v_s_seek: {enabled: false}\n'
    )
    r = subprocess.run(
        [*cmd, '--params', str(fixed)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert 'vehicle runs [' in r.stderr  # progress on stderr
    res = json.loads(r.stdout)
    assert res['sdbms'] == 4
    true, measured, quiet = res['rows']
    assert true['speed'] == 'true speed' and true['estimator_max_error_mps'] is None
    assert 0.0 < measured['estimator_max_error_mps'] < 0.2
    for row in (true, measured, quiet):
        # the ideal takes the rail as the track file gives it; the trailing wheels brake on the
        # rail the leading ones cleaned, so here the vehicle stops a little shorter than that
        assert row['extension'] == row['stop_m'] / row['ideal_m'] - 1.0
        assert -0.2 < row['extension'] < 0.5
        assert abs(row['stop_m'] - true['stop_m']) < 0.05 * true['stop_m']
        tb = row['brake_on_patch_Nm']
        assert tb[3] > 1.5 * tb[0]  # the leading wheels clean the leaves for the trailing ones
        assert abs(row['slide_mean_s'][0] - 0.3) < 0.02  # the leading wheel holds s_R


def test_analyze_vehicle_measures_the_traction_on_fig7(sdbm_cmd):
    r = subprocess.run([sdbm_cmd, 'analyze', 'vehicle', '--scenario', 'fig7', '--json'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    true, measured = json.loads(r.stdout)['rows']
    for row in (true, measured):
        # skid protection holds the traction near the rail's peak (issue #17: >= 0.9)
        assert 0.9 <= row['traction_share'] <= 1.0, row
        assert row['recovery_s'] is None  # no track, no drop
    # fig7 brakes only below the cut-off: no settled slide-protection sample, no step figure
    r = subprocess.run([sdbm_cmd, 'analyze', 'vehicle', '--scenario', 'fig7'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert '| fig7 | true speed |' in r.stdout


def test_analyze_vehicle_refuses_bad_input_in_one_line(sdbm_cmd, tmp_path):
    for args, what in (
        (['--noise', '-1'], '--noise'),
        (['--scenario', 'no_such_scenario'], 'no_such_scenario'),
        (['--params', str(tmp_path / 'missing.yaml')], 'missing.yaml'),
    ):
        r = subprocess.run(
            [sdbm_cmd, 'analyze', 'vehicle', *args], capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 2 and what in r.stderr and r.stderr.count('\n') == 1, r.stderr


def test_the_checks_share_of_the_braking_left_on_the_rail_is_what_they_left():
    """
    ``sdbm analyze vehicle``'s check column on a wheel whose only loss is one check.

    The wheel brakes at the rail's peak at a constant 10 m/s except in one release of 0.5 s,
    where it brakes with nothing, and in the 1 s after it (CHECK_RETURN_S), where it brakes
    with half the peak: what it left on the rail is 0.5 s + 0.5 x 1 s of the peak, every bit
    of it in the check; a second wheel that also leaves 10 % of the peak for 2 s elsewhere
    leaves that much more in all, and no more in the check.
    """
    from types import SimpleNamespace

    from sdbm_ros.core.creep import peaks
    from sdbm_ros.core.scenario import load_scenario
    from sdbm_ros.tools.vehicle_study import _check_loss, CHECK_RETURN_S

    sc = load_scenario('fig6')
    p = SimpleNamespace(Ts=0.005, v_cutoff=0.83)
    t = np.arange(0.0, 10.0, p.Ts)
    pk = float(peaks([10.0], sc.creep)[1][0])
    mode = np.array(['slide_protection'] * t.size, dtype=object)
    rel = (t >= 3.0) & (t < 3.5)
    ret = (t >= 3.5) & (t < 3.5 + CHECK_RETURN_S)
    mode[rel] = 'speed_check'
    f = np.full(t.size, pk)
    f[rel] = 0.0
    f[ret] = 0.5 * pk

    def trace(f):
        return SimpleNamespace(mode=mode, demand=np.full(t.size, -4000.0), v=np.full(t.size, 10.0),
                               x=10.0 * t, f_x=f)

    n, in_chk, total = _check_loss(trace(f), sc, p)
    assert n == 1
    expect = pk * 10.0 * (0.5 + 0.5 * CHECK_RETURN_S)  # peak x distance, 10 m/s
    assert in_chk == pytest.approx(expect, rel=0.01) and total == pytest.approx(in_chk)
    g = np.full(t.size, pk)
    g[(t >= 6.0) & (t < 8.0)] = 0.9 * pk
    g[rel] = 0.0
    g[ret] = 0.5 * pk
    _, in2, tot2 = _check_loss(trace(g), sc, p)
    assert in2 == pytest.approx(expect, rel=0.01)
    assert tot2 - in2 == pytest.approx(0.1 * pk * 10.0 * 2.0, rel=0.01)
