"""
Tier (c): a whole vehicle through the graph (``sdbm launch --vehicle``), recorded and checked.

One simulator for the body and every wheel, the speed estimator, and brake, drive, controller
and driver per SDBM: in simulated time the run equals the offline vehicle loop
(:func:`sdbm_ros.core.closed_loop.simulate_vehicle`) sample for sample.
"""

import json
import re
import subprocess

from graph_helpers import BIN, env_for, launch
import numpy as np
import pytest
from sdbm_ros.bag.reader import read_bag
from sdbm_ros.core.closed_loop import SdbmSetup, Sensors, simulate_vehicle
from sdbm_ros.core.config import config_path
from sdbm_ros.core.controller import MODES
from sdbm_ros.core.param_specs import (
    actuator_from,
    controller_from,
    estimator_from,
    node_values,
    read_params_files,
    sensors_from,
    vehicle_from,
)
from sdbm_ros.core.scenario import load_scenario
from test_graph import _children

# a sudden drop soon after the brake onset (a short run): every axle brakes on the leaves
TRACK = """
name: early_drop
segments:
  - {from: 0.0, condition: dry}
  - {from: 30.0, condition: leaves, conditioning: {per_pass: 0.3, min_creepage: 0.05}}
"""
SCENARIO = """
name: vehicle_drop
track: TRACK
wheel_positions: [0.0, 2.5, 15.0, 17.5]
initial: {v: 12.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.5}
end: {standstill_hold: 1.0, max_duration: 60.0}
"""


def _scenario(tmp_path, v0: float = 12.0, torque: float = -4000.0):
    (tmp_path / 'early_drop.yaml').write_text(TRACK)
    sc = tmp_path / 'vehicle_drop.yaml'
    sc.write_text(
        SCENARIO.replace('TRACK', str(tmp_path / 'early_drop.yaml'))
        .replace('v: 12.0', f'v: {v0}')
        .replace('torque: -4000.0', f'torque: {torque}')
    )
    return sc


def _offline(sc, files, n, *, estimate: bool):
    vals = read_params_files(files)
    setup = SdbmSetup(
        vehicle_from(vals['plant']),
        actuator_from(vals['drive'], where='drive'),
        actuator_from(vals['brake'], where='brake'),
        controller_from(vals['controller']),
        loop_delay=1,
    )
    est = estimator_from(node_values('estimator', {}, where='defaults')) if estimate else None
    sens = sensors_from(vals['vehicle'], 1.0 / vals['plant']['rate_hz'])
    assert isinstance(sens, Sensors)
    return simulate_vehicle(setup, sc, n, sensors=sens, estimator=est)


def _same_as_offline(bag, trs, n):
    b = read_bag(bag)
    for i in range(n):
        c = b.runs[f'/sdbm{i + 1}'].series['wheel/creep']
        idx = np.round(c.t / 0.005).astype(int)
        keep = idx < trs[i].t.size
        assert keep.sum() > 1000
        np.testing.assert_allclose(c.cols['s'][keep], trs[i].s[idx[keep]], rtol=1e-9, atol=1e-12)
    return b


@pytest.mark.long
def test_a_vehicle_with_measured_speeds_composed(tmp_path, domain_id):
    sc_file = _scenario(tmp_path)
    bag = tmp_path / 'bag'
    p = launch(
        [
            '--vehicle',
            '--composed',
            '--scenario',
            str(sc_file),
            '--real-time-factor',
            '3',
            '--record',
            str(bag),
        ],
        domain_id,
        tmp_path,
    )
    out, _ = p.communicate(timeout=400)
    assert p.returncode == 0, out
    assert '/sdbm4' in out and 'summary' in out
    # the recorder is a node of the vehicle's process and takes the periodic topics from the
    # nodes beside it, not over DDS (issue #19): 12 per SDBM
    assert '1 process for 4 SDBMs' in out, out
    logs = list((tmp_path / 'launch').glob('*vehicle_graph*.log'))
    assert len(logs) == 1, sorted(p.name for p in (tmp_path / 'launch').iterdir())
    log = logs[0].read_text()
    assert re.search(
        r'bag closed: \d+ messages on \d+ topics \(48 from the nodes of this', log
    ), log[-2000:]
    env = env_for(domain_id, tmp_path)
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'bag', 'check', str(bag), '--json'],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    report = json.loads(r.stdout)
    rep = {s['namespace']: s for s in report['sdbms']}
    assert set(rep) == {f'/sdbm{i}' for i in range(1, 5)}
    # one body, one stop: said once, in the vehicle's summary (issue #20)
    veh = report['vehicle']
    assert veh['sdbms'] == 4 and veh['lockups'] == 0 and veh['sdbms_passed'] == 4, veh
    assert veh['stopping'] == rep['/sdbm1']['stopping']
    text = subprocess.run(
        [str(BIN / 'sdbm'), 'bag', 'check', str(bag)], capture_output=True, text=True,
        timeout=300, env=env,
    ).stdout
    assert text.count('stop from') == 1 and 'vehicle (4 SDBMs on one body): stop' in text, text
    for ns, s in rep.items():
        assert not s['lockups'], ns
        assert s['estimator']['max_abs_error_mps'] < 0.3, s['estimator']
        # one body: every wheel's stop against the vehicle's ideal stop on the rail as written;
        # the trailing wheels brake on rail the leading ones cleaned, so the vehicle may stop
        # inside it
        assert -0.3 < s['stopping']['distance_extension'] < 1.0, s['stopping']
        drop = s['track']['drops'][0]
        # the leading wheel slides and is back in band within 1 s; a trailing wheel on cleaned
        # rail may not need protection at all
        assert drop['not_needed'] or drop['recovery_s'] < 1.0, drop
    assert rep['/sdbm1']['track']['drops'][0]['recovery_s'] < 1.0
    dists = {s['stopping']['distance_extension'] for s in rep.values()}
    # one vehicle, one stop, one ideal: each SDBM's figure comes from its own copy of the
    # body's speed, and the sums over them differ in the last digits (seen: 2.7e-11, 1e-8); and
    # from its own brake onset in the bag: seen in CI, the recorder missed /sdbm1/wheel/creep at
    # t = 0.005 s (1 of 3084 samples; the check's completeness allows 2 %), which moved that
    # SDBM's onset by one sample and its figure by 1e-4 (one sample's travel is 7e-4 of the stop)
    assert max(dists) - min(dists) < 1e-3, dists
    # the trailing wheels meet the drop later: 15 m at about 11 m/s
    t1, t3 = (rep[ns]['track']['drops'][0]['t_s'] for ns in ('/sdbm1', '/sdbm3'))
    assert t3 > t1 + 1.0, (t1, t3)
    # simulated time is exact: the graph is the offline vehicle loop, sensor noise included
    pf = tmp_path / 'test_params.yaml'
    trs = _offline(load_scenario(sc_file), [config_path('sdbm.yaml'), pf], 4, estimate=True)
    b = _same_as_offline(bag, trs, 4)
    # rail conditioning: each wheel that slid over the leaves left them cleaner for the next
    tb = []
    for i in range(1, 5):
        run = b.runs[f'/sdbm{i}']
        x = run.series['vehicle/velocity']
        pos = np.concatenate(
            [[0.0], np.cumsum(0.5 * (x.cols['v'][1:] + x.cols['v'][:-1]) * 0.005)]
        )
        pos -= [0.0, 2.5, 15.0, 17.5][i - 1]
        brake = run.series['brake/torque']
        on = (np.interp(brake.t, x.t, pos) > 35.0) & (np.interp(brake.t, x.t, x.cols['v']) > 1.0)
        tb.append(float(brake.cols['T_B'][on].mean()))
    # wheel after wheel brakes harder, up to the whole demand (4000 N m) where the rail the
    # wheels ahead cleaned carries it (measured, 0.7.0: 2327 / 3787 / 4000 / 4000 N m; 0.6.0:
    # 2292 / 2524 / 3222 / 3843); the adaptive reference slides less than s_R = 0.3 did, so it
    # cleans less
    assert tb[1] > tb[0] and tb[2] > tb[1] and tb[3] >= tb[2] - 1e-6, tb
    assert tb[3] > 1.5 * tb[0] and tb[3] <= 4000.0 + 1e-6, tb
    v1 = b.runs['/sdbm1'].series['vehicle/velocity'].cols['v']
    v4 = b.runs['/sdbm4'].series['vehicle/velocity'].cols['v']
    n = min(v1.size, v4.size)
    np.testing.assert_array_equal(v1[:n], v4[:n])  # one body
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'bag', 'plot', str(bag), '-o', str(tmp_path / 'p.png')],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0 and (tmp_path / 'p_vehicle.png').stat().st_size > 30000, r.stderr


@pytest.mark.long
def test_a_two_sdbm_vehicle_as_processes_with_the_true_speed(tmp_path, domain_id):
    """Every node its own process, the paper's true speed: the same as the offline loop."""
    sc_file = _scenario(tmp_path, 8.0)
    pf = tmp_path / 'two.yaml'
    pf.write_text(
        '/**/plant:\n  ros__parameters:\n    vehicle.n: 2\n'
        '/**/driver:\n  ros__parameters:\n    start_delay: 2.0\n'
    )
    bag = tmp_path / 'bag'
    p = launch(
        [
            '--vehicle',
            '--true-speed',
            '--params',
            str(pf),
            '--scenario',
            str(sc_file),
            '--real-time-factor',
            '2',
            '--record',
            str(bag),
        ],
        domain_id,
        tmp_path,
    )
    out, _ = p.communicate(timeout=400)
    assert p.returncode == 0, out
    assert '10 processes for 2 SDBMs' in out, out  # the vehicle, 2 x 4 nodes, the recorder
    trs = _offline(load_scenario(sc_file), [config_path('sdbm.yaml'), pf], 2, estimate=False)
    b = _same_as_offline(bag, trs, 2)
    assert 'estimate/velocity' not in b.runs['/sdbm1'].series


def test_vehicle_launch_refuses_a_mismatch_of_sdbms_and_vehicle_n(tmp_path, domain_id):
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'launch', '--vehicle', '--sdbms', '3', '--scenario', 'fig6'],
        capture_output=True,
        text=True,
        timeout=60,
        env=env_for(domain_id, tmp_path),
    )
    assert r.returncode == 2 and 'vehicle.n = 4' in r.stderr and '\n' == r.stderr[-1], r.stderr
    assert r.stderr.count('\n') == 1
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'launch', '--radar', '--scenario', 'fig6'],
        capture_output=True,
        text=True,
        timeout=60,
        env=env_for(domain_id, tmp_path),
    )
    assert r.returncode == 2 and 'go with --vehicle' in r.stderr, r.stderr


@pytest.mark.long
def test_two_cars_of_eight_sdbms_composed_every_node_reports(tmp_path, domain_id):
    """
    Eight SDBMs on one body (two cars), composed and recorded: 34 nodes in one process.

    0.11.0 spread the reports of a process's nodes over slots of 50 ms; the first version gave
    one report a slot, so beyond 20 nodes the last ones never reported, and the launcher
    stopped a healthy two-car run as hung ("no /diagnostics for 6 s").
    """
    pf = tmp_path / 'two_cars.yaml'
    pf.write_text('/**/plant:\n  ros__parameters:\n    vehicle: {M: 60000.0, n: 8}\n'
                  '/**/driver:\n  ros__parameters:\n    start_delay: 2.0\n')
    bag = tmp_path / 'bag'
    p = launch(['--vehicle', '--composed', '--sdbms', '8', '--scenario', 'fig6',
                '--real-time-factor', '1', '--duration', '12', '--params', str(pf),
                '--record', str(bag)], domain_id, tmp_path, start_delay=0)
    out, _ = p.communicate(timeout=120)
    # stopped by --duration (exit 0), not as hung (exit 1): every one of the 34 nodes reported
    assert p.returncode == 0 and 'stopped reporting' not in out, out[-3000:]
    assert '1 process for 8 SDBMs' in out and 'sent no final report' not in out, out[-3000:]
    r = subprocess.run([str(BIN / 'sdbm'), 'bag', 'check', str(bag), '--json'],
                       capture_output=True, text=True, timeout=300,
                       env=env_for(domain_id, tmp_path))
    rep = json.loads(r.stdout)
    assert [s['namespace'] for s in rep['sdbms']] == [f'/sdbm{i}' for i in range(1, 9)]
    # each SDBM ran and its final counts reached the bag (the recorder in-process); how far
    # the 12 s got depends on the machine (simulated time: 604 ticks under the loaded suite in
    # CI, more than 1000 alone), so no count is asserted beyond that; one body, one count
    ticks = {s['timing']['ticks'] for s in rep['sdbms']}
    assert len(ticks) == 1 and min(ticks) > 0, ticks
    assert not any(s['lockups'] for s in rep['sdbms'])


@pytest.mark.walltime
def test_a_hung_estimator_leaves_every_controller_braking_with_the_full_demand(
    tmp_path, domain_id
):
    """
    The estimator stops (SIGSTOP) in wall time: every controller brakes with the full demand.

    No estimate, so every controller's watchdog selects fault, until the launcher notices the
    hung node and stops the graph.
    """
    import os
    import signal
    import time

    from graph_helpers import Observer

    # two SDBMs carry 15 t each: 7000 N m exceeds what the leaves carry; 100 Hz, so that ten
    # processes, the observer and two `sdbm param` calls leave the 2-core machine some headroom
    sc_file = _scenario(tmp_path, 20.0, -7000.0)
    pf = tmp_path / 'two.yaml'
    pf.write_text(
        '/**/plant:\n  ros__parameters:\n    vehicle.n: 2\n    rate_hz: 100.0\n'
        '/**/driver:\n  ros__parameters:\n    start_delay: 2.0\n    rate_hz: 100.0\n'
        + ''.join(
            f'/**/{n}:\n  ros__parameters:\n    rate_hz: 100.0\n'
            for n in ('brake', 'drive', 'controller')
        )
    )
    obs = Observer(['/sdbm1', '/sdbm2'], domain_id)
    try:
        p = launch(
            [
                '--vehicle',
                '--params',
                str(pf),
                '--scenario',
                str(sc_file),
                '--wall-time',
                '--duration',
                '60',
            ],
            domain_id,
            tmp_path,
        )
        obs.wait_for(
            lambda: any(m == 'slide_protection' for _, m in obs.modes['/sdbm1']),
            60,
            'slide protection',
        )
        est = [k for k, cmd in _children(p.pid) if 'sdbm_ros.nodes estimator' in cmd]
        assert len(est) == 1
        # wall time: every thread of a node process, the middleware's too, on SCHED_FIFO 20
        # (nodes/realtime.py; this machine's tests run as root, so it is granted)
        tids = [int(t) for t in os.listdir(f'/proc/{est[0]}/task')]
        assert len(tids) > 3  # the Python thread and Fast DDS's
        assert {(os.sched_getscheduler(t), os.sched_getparam(t).sched_priority)
                for t in tids} == {(os.SCHED_FIFO, 20)}
        # its parameters are tunable while it runs, and refused out of range
        env = env_for(domain_id, tmp_path)
        sdbm = str(BIN / 'sdbm')
        ok = subprocess.run(
            [sdbm, 'param', 'set', '/vehicle/estimator', 'estimator.decel_max', '2.0'],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert ok.returncode == 0, ok.stderr
        bad = subprocess.run(
            [sdbm, 'param', 'set', '/vehicle/estimator', 'estimator.decel_max', '-1.0'],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert bad.returncode == 1, bad.stderr
        os.kill(est[0], signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(3.0)
        fault = MODES.index('fault') + 1  # the mode's number on controller/reference
        for ns in ('/sdbm1', '/sdbm2'):
            ref = obs.array(ns, 'brake/torque_ref')
            late = ref[ref[:, 0] > t_stop + 0.3]
            # the watchdog's references (every 25 ms): the full demand
            assert len(late) > 20 and np.all(late[:, 1] == 7000.0), (ns, len(late), ref[-3:])
            # ... in fault, tick for tick (the stream)
            used = obs.array(ns, 'controller/reference')
            late = used[used[:, 0] > t_stop + 0.3]
            assert len(late) > 20 and np.all(late[:, 3] == fault), (ns, len(late), used[-3:])
        # the latched controller/mode says so too. It is sent once: a sample the observer's
        # reader lost (this process is not on SCHED_FIFO, the ten node processes are) is sent
        # again only at the writer's next heartbeat, up to 3 s later (Fast DDS's default
        # period), so wait for it while the launcher still runs the graph (6 s)
        obs.wait_for(
            lambda: all(obs.modes[ns] and obs.modes[ns][-1][1] == 'fault'
                        for ns in ('/sdbm1', '/sdbm2')),
            max(0.5, t_stop + 5.5 - time.time()),
            'controller/mode: fault',
        )
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 1 and '/vehicle/estimator stopped reporting' in out, out
    finally:
        obs.close()
