"""
Tier (c): real node processes over real DDS, started with `sdbm launch`.

Checked from the topics.
"""

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import time

from graph_helpers import BIN, env_for, launch, Observer, RELAXED_WATCHDOGS
import numpy as np
import pytest
from sdbm_ros.bag.reader import read_bag


@pytest.mark.long
@pytest.mark.parametrize('intra', [[], ['--no-intra-process']], ids=['in-process', 'dds-only'])
def test_sim_time_is_reproducible_and_equals_the_offline_closed_loop(tmp_path, domain_id, intra):
    """
    Two SDBMs in sim time give bit-identical runs, equal to the core's offline closed loop.

    (one sample of loop delay), whether the composed nodes hand their samples over in-process
    or through DDS.
    """
    bag = tmp_path / 'run'
    p = launch(
        # twice real time: lockstep makes the run the same at any pace. Judged from the bag:
        # an observer in the test's process (a Python node beside the graph) lost 2900 of 4400
        # samples with a busy loop beside the suite (CI, 2026-12-21); the recorder must keep
        # every one
        ['--sdbms', '2', '--scenario', 'fig6', '--sim-time', '--composed', *intra,
         '--real-time-factor', '2', '--record', str(bag)],
        domain_id,
        tmp_path,
    )
    out, _ = p.communicate(timeout=240)
    assert p.returncode == 0, out
    runs = read_bag(bag).runs
    c1, c2 = (np.column_stack([c.t, c.cols['s'], c.cols['v_s']])
              for c in (runs[ns].series['wheel/creep'] for ns in ('/sdbm1', '/sdbm2')))
    # the run ends at the sample its driver finished at (fig6: 22.0 s), the same for both; the
    # clock stops when the driver's status reaches the plant, which comes on another path than
    # the torques: at that sample or one tick after (one SDBM 4409 samples, the other 4410, in
    # a clean-clone CI run, 2026-12-21)
    fin = []
    for ns in ('/sdbm1', '/sdbm2'):
        reports = runs[ns].health['driver'].reports
        fin.append(next(r[3]['finished_stamp_ns'] for r in reports
                        if r[3].get('finished_stamp_ns', 0) > 0) / 1e9)
    assert fin[0] == fin[1] and fin[0] > 21.0, fin
    for c in (c1, c2):
        assert fin[0] <= c[-1, 0] <= fin[0] + 0.005 + 1e-9, (c[-1, 0], fin)
    c1, c2 = (c[c[:, 0] <= fin[0] + 1e-9] for c in (c1, c2))
    # every sample of the whole run, on the 5 ms grid, both SDBMs alike
    assert len(c1) == len(c2) == round(fin[0] / 0.005) + 1, (len(c1), len(c2), fin)
    np.testing.assert_allclose(c1[:, 0], np.arange(len(c1)) * 0.005, atol=1e-9)
    np.testing.assert_array_equal(c1, c2)  # same stamps, same values: reproducible
    from sdbm_ros.core.closed_loop import SdbmSetup, simulate
    from sdbm_ros.core.config import config_path
    from sdbm_ros.core.param_specs import (
        actuator_from,
        controller_from,
        read_params_file,
        vehicle_from,
    )
    from sdbm_ros.core.scenario import load_scenario

    vals = read_params_file(config_path('sdbm.yaml'))
    setup = SdbmSetup(
        vehicle_from(vals['plant']),
        actuator_from(vals['drive'], where='drive'),
        actuator_from(vals['brake'], where='brake'),
        controller_from(vals['controller']),
        loop_delay=1,
    )
    sc = load_scenario('fig6')
    tr = simulate(setup, sc.creep, sc.demand_at, v0=sc.v0, duration=c1[-1, 0] + 0.01)
    idx = np.round(c1[:, 0] / 0.005).astype(int)
    idx = idx[idx < len(tr.t)]
    np.testing.assert_allclose(c1[: len(idx), 0], tr.t[idx], atol=1e-9)
    np.testing.assert_allclose(c1[: len(idx), 1], tr.s[idx], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(c1[: len(idx), 2], tr.v_s[idx], rtol=1e-9, atol=1e-12)


SHORT_GOOD = """name: short_good
creep: dry
initial: {v: 3.0}
demand:
  - {t: 0.0, torque: 800.0}
  - {t: 1.5, torque: -1500.0, ramp: 0.3}
end: {standstill_hold: 0.5, max_duration: 20.0}
"""


@pytest.mark.walltime
def test_low_demand_gets_exactly_the_demand_composed(tmp_path, domain_id):
    """
    Judged from the bag, not from an observer in the test's process.

    The observer (a Python node beside the graph, discovered late and starved by the suite's
    other processes) saw 95 of the 300 driving samples in a clean-clone CI run (2026-12-25); the
    recorder keeps every one.
    """
    sc = tmp_path / 'short_good.yaml'
    sc.write_text(SHORT_GOOD.replace('v: 3.0', 'v: 1.5'))  # about 4 s of braking, not 8
    pf = tmp_path / 'relaxed.yaml'
    pf.write_text(RELAXED_WATCHDOGS)
    bag = tmp_path / 'run'
    p = launch(['--scenario', str(sc), '--composed', '--wall-time', '--params', str(pf),
                '--record', str(bag)], domain_id, tmp_path)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0, out
    run = read_bag(bag).runs['/sdbm1']
    dem_s, ref_b_s, ref_d_s = (run.series[t] for t in
                               ('driver/torque_demand', 'brake/torque_ref', 'drive/torque_ref'))

    def at(s, col, t):  # the latest sample of a topic at or before each stamp t (zero-order hold)
        i = np.clip(np.searchsorted(s.t, t, side='right') - 1, 0, s.t.size - 1)
        return s.cols[col][i]

    t = ref_b_s.t
    dem = at(dem_s, 'demand', t)
    ref_b, ref_d = ref_b_s.cols['T_B_ref'], at(ref_d_s, 'T_D_ref', t)
    drive = dem == 800.0
    brake = dem == -1500.0
    # 1.5 s of driving at 200 Hz is 300 ticks; the braking at 1500 N m lasts longer
    assert drive.sum() > 250 and brake.sum() > 250, (drive.sum(), brake.sum())
    assert np.all(ref_d[drive][5:] == 800.0)  # after the pipeline delay, exactly the demand
    assert np.all(ref_b[brake][5:] == 1500.0)
    tb = run.series['brake/torque'].cols['T_B']
    assert abs(tb[-1] - 1500.0) < 1.0  # the brake's lag has settled on the demand
    modes = set(run.series['controller/mode'].cols['mode'])
    assert not {'skid_protection', 'slide_protection', 'fault'} & modes, modes


@pytest.mark.walltime
@pytest.mark.parametrize('intra', [True, False], ids=['in-process', 'dds-only'])
def test_a_composed_wall_time_run_with_nobody_listening_starts_and_finishes(
    tmp_path, domain_id, intra
):
    """
    No recorder, no observer: the driver sees its loop connected.

    Inside a composed process the nodes take their inputs without a DDS reader, which no graph
    query counts; a driver that asked the graph alone waited for good.
    """
    sc = tmp_path / 'tiny.yaml'
    # a stop of about 2 s: the test is about the start and the end (SHORT_GOOD's 10 s of
    # braking from 3 m/s cost the wall-time part 15 s)
    sc.write_text(SHORT_GOOD.replace('v: 3.0', 'v: 1.0').replace('torque: 800.0', 'torque: 0.0')
                  .replace('t: 1.5, torque: -1500.0', 't: 0.2, torque: -3000.0'))
    p = launch(
        ['--composed', '--wall-time', '--scenario', str(sc), '--duration', '45']
        + ([] if intra else ['--no-intra-process']),
        domain_id,
        tmp_path,
        start_delay=0.0,
    )
    out, _ = p.communicate(timeout=90)
    assert p.returncode == 0 and 'every scenario finished' in out, out[-2000:]
    assert re.search(r'/sdbm1: finished, scenario t = \d', out), out[-2000:]


def _policies(pid: int) -> set:
    out = set()
    for t in os.listdir(f'/proc/{pid}/task'):
        try:
            out.add((os.sched_getscheduler(int(t)), os.sched_getparam(int(t)).sched_priority))
        except ProcessLookupError:
            pass
    return out


@pytest.mark.walltime
def test_a_wall_time_launch_runs_its_nodes_on_the_real_time_scheduler(tmp_path, domain_id,
                                                                      sdbm_cmd):
    """
    Issue #19 point 3: the graph on SCHED_FIFO 20, the recorder one below; the bag says so.

    A tick whose thread woke while both cores ran other programs waited for a time slice
    (2.5-4.7 ms): 4 of 5 recorded fig7 runs with `sdbm param` and `bag info` calls alongside
    failed the check's 99.9 %. This machine's tests run as root, so the priority is granted.
    """
    sc = tmp_path / 'short.yaml'
    sc.write_text(SHORT_GOOD.replace('v: 3.0', 'v: 1.0'))
    bag = tmp_path / 'bag'
    p = launch(['--composed', '--wall-time', '--scenario', str(sc), '--record', str(bag),
                '--duration', '45'], domain_id, tmp_path, start_delay=0.0)
    try:
        seen = {}
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and len(seen) < 2 and p.poll() is None:
            for pid, cmd in _children(p.pid):
                for name in ('sdbm_graph', 'recorder'):
                    if f'sdbm_ros.nodes {name}' in cmd and name not in seen:
                        pol = _policies(pid)  # set once its nodes exist: every thread
                        if pol and all(x[0] == os.SCHED_FIFO for x in pol):
                            seen[name] = pol
            time.sleep(0.2)
        out, _ = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, out[-2000:]
    assert seen == {'sdbm_graph': {(os.SCHED_FIFO, 20)}, 'recorder': {(os.SCHED_FIFO, 19)}}, (
        seen, out[-2000:])
    assert 'real-time priority' not in out  # granted: nothing to say
    env = env_for(domain_id, tmp_path)
    crit = tmp_path / 'strict.yaml'
    crit.write_text('min_on_time: 1.5\n')  # a rate criterion that fails: what does it say
    r = subprocess.run([sdbm_cmd, 'bag', 'check', str(bag), '--criteria', str(crit)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert 'scheduler SCHED_FIFO 20' in r.stdout, r.stdout
    assert '[FAIL] plant ticks on time' in r.stdout and 'default scheduler' not in r.stdout
    # refused (the right to real-time priority taken away): said once, the run goes on, the bag
    # and the check say so
    bag2 = tmp_path / 'bag2'
    p2 = subprocess.run(
        ['setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice', str(BIN / 'sdbm'),
         'launch', '--log-dir', str(tmp_path / 'launch2'), '--composed', '--wall-time',
         '--scenario', str(sc), '--record', str(bag2), '--duration', '45'],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert p2.returncode == 0, p2.stdout[-2000:] + p2.stderr[-2000:]
    assert p2.stderr.count('real-time priority 20 refused (Operation not permitted)') == 1, (
        p2.stderr)
    r = subprocess.run([sdbm_cmd, 'bag', 'check', str(bag2), '--criteria', str(crit)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert ('scheduler default (SCHED_FIFO 20 refused: Operation not permitted)' in r.stdout
            and 'the plant ran on the default scheduler (SCHED_FIFO 20 refused' in r.stdout), (
        r.stdout)


def test_a_launch_without_a_domain_gets_one_of_its_own_and_says_which(tmp_path):
    """Two users on one host never share the default domain 0 by accident."""
    sc = tmp_path / 'short_good.yaml'
    sc.write_text(SHORT_GOOD)
    env = env_for(0, tmp_path)
    del env['ROS_DOMAIN_ID']
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'launch', '--composed', '--scenario', str(sc), '--log-dir',
         str(tmp_path / 'launch')],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r'not set: this run uses (\d+) \(export ROS_DOMAIN_ID=\1 ', r.stdout)
    assert m, r.stdout
    assert 10 <= int(m.group(1)) < 100


#: a stop of 40 s of simulated time (36 s after the retune below): the test's 20 s of wall time
#: end it mid-stop however quick the start-up (from 15 m/s it took 27.7 s, and a start-up
#: 2 s shorter than before let the retuned run reach its end in CI)
SLIDE = """name: long_slide
creep: fig6
initial: {v: 20.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.2}
end: {standstill_hold: 1.0, max_duration: 60.0}
"""


@pytest.mark.walltime
def test_runtime_parameter_change_from_another_process(tmp_path, domain_id, sdbm_cmd):
    # (in the serial wall-time part although the loop runs in lockstep: the 20 s of wall time
    # must hold the start-up, slide protection and two `sdbm param set` calls; in the parallel
    # part beside a busy loop the run had ended before the second call, 2026-12-21)
    sc = tmp_path / 'slide.yaml'
    sc.write_text(SLIDE)
    # the shipped loops with fixed references (the adhesion-seeking reference would stand below
    # s_ref, which then only bounds it), so that a change of s_ref shows in the creepage.
    # Simulated time at real time (the default): the retune is what a user does to a running
    # graph, and lockstep makes what the loop does of it independent of this 2-core machine's
    # stalls (in wall time, seen in CI on an idle machine: a stall kicked the brake reference to
    # the demand while the watchdogs held; the wall-time figures are bench/graph.py's)
    fixed = tmp_path / 'fixed.yaml'
    fixed.write_text(
        '/**/controller:\n  ros__parameters:\n'
        '    s_seek: {enabled: false}\n    v_s_seek: {enabled: false}\n'
    )
    bag = tmp_path / 'run'
    obs = Observer(['/sdbm1', '/sdbm2'], domain_id)
    env = env_for(domain_id, tmp_path)
    try:
        # two SDBMs side by side (one process each); only /sdbm1 is retuned
        p = launch(
            [
                '--scenario',
                str(sc),
                '--duration',
                '20',
                '--sdbms',
                '2',
                '--composed',
                '--record',
                str(bag),
                '--params',
                str(fixed),
            ],
            domain_id,
            tmp_path,
        )
        obs.wait_for(
            lambda: any(m == 'slide_protection' for _, m in obs.modes['/sdbm1']),
            30,
            'slide protection',
        )
        time.sleep(3.0)
        t_change = obs.array('/sdbm1', 'wheel/creep')[-1, 0]
        n_modes = len(obs.modes['/sdbm1'])
        r = subprocess.run(
            [sdbm_cmd, 'param', 'set', '/sdbm1/controller', 's_ref', '0.2', '--timeout', '15'],
            env=env,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert r.returncode == 0, r.stderr
        bad = subprocess.run(
            [sdbm_cmd, 'param', 'set', '/sdbm1/controller', 'wsp.T', '0.5', '--timeout', '15'],
            env=env,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert bad.returncode == 1 and 'T_V > T' in bad.stderr
        n_refs = len(obs.array('/sdbm1', 'brake/torque_ref'))

        # the rest at once, as separate users would: each is a new process that must discover the
        # graph, and one after another they outlast a loaded machine's scenario
        def param(*args, timeout='15'):
            return subprocess.Popen(
                [sdbm_cmd, 'param', *args, '--timeout', timeout],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )

        t0 = time.monotonic()
        calls = {
            'bad': param('set', '/sdbm1/controller', 'wsp.T', '0.5'),
            'get': param('get', '/sdbm1/controller', 's_ref'),
            # mistakes a user makes: the type names in the refusal, did-you-mean, a missing node
            # said at once
            'wrong': param('set', '/sdbm1/controller', 's_ref', 'high'),
            'typo': param('get', '/sdbm1/controller', 'wsp.KR'),
            'gone': param('get', '/sdbm1/controler', 's_ref', timeout='30'),
        }
        done = {}
        for k, c in calls.items():
            out, err = c.communicate(timeout=45)
            done[k] = (c.returncode, out, err)
        t_gone = time.monotonic() - t0
        rc, _, err = done['bad']
        assert rc == 1 and 'T_V > T' in err, err
        rc, out, err = done['get']
        assert rc == 0 and out.strip() == '0.2', err
        rc, _, err = done['wrong']
        assert rc == 1 and "'double'" in err and "'string'" in err, err
        rc, _, err = done['typo']
        assert rc == 2 and "did you mean 'wsp.K_R'" in err, err
        rc, _, err = done['gone']
        assert rc == 2 and "did you mean '/sdbm1/controller'" in err, err
        # a node that is not there is said as soon as the graph can tell (the earlier limit of
        # 25 s held on an idle machine); on a host that steals CPU the five starting and
        # stopping together can leave endpoints without names until their lease runs out,
        # and then the call waits its whole --timeout (measured in CI: 30.85 s); never longer
        assert t_gone < 40.0, t_gone
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 0, out[-3000:]
        # the progress board's real-time factor: about 1, paced (it read 0.0 when the plant's
        # clock, seconds since the epoch, went out in six digits); never faster than the pacing,
        # and slower while the five `sdbm param` processes above start at once on 2 cores
        # (measured in CI on a clean clone: 0.6-0.8 then; the claim is the display, not the
        # machine's speed)
        rtf = [float(x) for x in re.findall(r'/sdbm1 running .* x(\d+\.\d) real time', out)]
        assert rtf and all(0.4 <= x <= 1.3 for x in rtf), (rtf, out[-3000:])
        assert (
            len(obs.array('/sdbm1', 'brake/torque_ref')) > n_refs + 100
        )  # the controller kept running after the refusal
        # up to the stop's own end: on a machine that keeps real time the run (28 s up to
        # 0.12.0, 20 s since) could reach low speed, where the WSP hands the wheel back and the
        # wheel may lock below the cut-off (seen on an idle machine): the first stamp below
        # 1.5 m/s (the cut-off is 0.83 m/s)
        v = obs.array('/sdbm1', 'vehicle/velocity')
        t_low = v[v[:, 1] < 1.5, 0].min() if (v[:, 1] < 1.5).any() else np.inf
        c = obs.array('/sdbm1', 'wheel/creep')
        before = c[(c[:, 0] > t_change - 2.0) & (c[:, 0] < t_change)]
        after = c[(c[:, 0] > t_change + 2.0) & (c[:, 0] < t_low)]
        assert abs(before[:, 1].mean() - 0.3) < 0.03 and len(after) > 200
        assert abs(after[:, 1].mean() - 0.2) < 0.03
        # bumpless (issue #17): the reference moves at its rate limit, the brake reference never
        # kicks to the full demand nor to zero, the mode stays slide protection
        # (up to the stop's own end, as above)
        seq = [m for _, m in obs.modes['/sdbm1'][n_modes:]]
        seq = seq[:seq.index('low_speed')] if 'low_speed' in seq else seq
        assert seq in ([], ['slide_protection']), obs.modes['/sdbm1'][n_modes:]
        rb = obs.array('/sdbm1', 'brake/torque_ref')
        around = rb[(rb[:, 0] > t_change) & (rb[:, 0] < t_change + 3.0)]
        assert len(around) > 300 and around[:, 1].max() < 3500.0 and around[:, 1].min() > 0.0
        other = obs.array('/sdbm2', 'wheel/creep')
        other = other[other[:, 0] > t_change + 2.0]
        assert (
            len(other) > 200 and abs(other[:, 1].mean() - 0.3) < 0.03
        )  # the other namespace is untouched
    finally:
        obs.close()
    # the bag holds the controller's parameters at start and at the change and the reference the
    # loop used at every sample (controller/reference: the change at its rate limit), and `bag
    # check` judges each sample against the reference then in force
    r = subprocess.run([sdbm_cmd, 'bag', 'check', str(bag), '--json'], env=env,
                       capture_output=True, text=True, timeout=120)
    run = {x['namespace']: x for x in json.loads(r.stdout)['sdbms']}['/sdbm1']
    # the run is cut at 20 s (wall), mid-stop (simulated t at most 19 s, v above 5 m/s), and
    # the fixed references of the paper use 0.6-0.7 of the adhesion: the check fails those two,
    # and only those
    failed = {v['criterion'] for v in run['verdicts'] if not v['passed']}
    assert r.returncode == 1 and failed == {
        "the run reached its scenario's end", 'adhesion utilisation'
    }, (failed, r.stderr)
    ref = run['references']['s_ref']
    assert ref['values'] == [0.2, 0.3] and '/sdbm1/controller/reference' in ref['source']
    rec = read_bag(bag).runs['/sdbm1']
    steps = rec.param_steps('controller', 's_ref')
    assert [v for _, v in steps] == [0.3, 0.2]
    assert t_change - 1.0 <= steps[1][0] <= t_change + 15.0  # stamped on the controller's clock
    used = rec.series['controller/reference']
    moving = used.t[(used.cols['s_R'] < 0.3 - 1e-9) & (used.cols['s_R'] > 0.2 + 1e-9)]
    # the reference ramps at ref_rate (0.1 /s: 1 s for 0.1), from the change on
    assert moving.size and steps[1][0] - 0.01 <= moving[0] and 0.8 < moving[-1] - moving[0] < 1.1
    assert abs(run['slide_protection']['mean_error']) < 0.01
    # the same bag judged against a fixed s_R = 0.3 (a criteria file overrides the recording)
    # sees the retune
    c = tmp_path / 'c.yaml'
    c.write_text('s_ref: 0.3\n')
    r2 = subprocess.run([sdbm_cmd, 'bag', 'check', str(bag), '--json', '--criteria', str(c)],
                        env=env, capture_output=True, text=True, timeout=120)
    r2 = {x['namespace']: x for x in json.loads(r2.stdout)['sdbms']}['/sdbm1']
    assert r2['references']['s_ref']['source'] == 'criteria'
    assert r2['slide_protection']['mean_error'] < run['slide_protection']['mean_error'] - 0.01


def _children(pid):
    kids = []
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                stat = (d / 'stat').read_text().split()
                if int(stat[3]) == pid:
                    kids.append(
                        (int(d.name), (d / 'cmdline').read_bytes().replace(b'\0', b' ').decode())
                    )
            except OSError:
                pass
    return kids


def test_a_dead_node_stops_the_launch_with_an_error(tmp_path, domain_id):
    obs = Observer(['/sdbm1'], domain_id)
    try:
        p = launch(['--scenario', 'fig6', '--duration', '60'], domain_id, tmp_path)
        obs.wait_for(lambda: obs.status.get('/sdbm1') == 'running', 30, 'the scenario to run')
        ctrl = [pid for pid, cmd in _children(p.pid) if 'sdbm_ros.nodes controller' in cmd]
        assert len(ctrl) == 1
        os.kill(ctrl[0], signal.SIGKILL)
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 1
        assert '/sdbm1/controller died' in out
        assert not [pid for pid, _ in _children(p.pid)]  # nothing left running
    finally:
        obs.close()


def test_bad_scenario_and_params_are_refused_before_anything_starts(tmp_path, sdbm_cmd, domain_id):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: bad\ncreep: fig6\ndemand:\n  - {t: 0.0, torque: fast}\n')
    r = subprocess.run(
        [sdbm_cmd, 'launch', '--scenario', str(bad)],
        env=env_for(domain_id, tmp_path),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and 'demand[0].torque' in r.stderr
    params = tmp_path / 'p.yaml'
    params.write_text('/**/controller:\n  ros__parameters:\n    wsp: {T: 0.5}\n')
    r = subprocess.run(
        [sdbm_cmd, 'launch', '--params', str(params)],
        env=env_for(domain_id, tmp_path),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and 'T_V > T' in r.stderr
    r = subprocess.run(
        [sdbm_cmd, 'launch', '--scenario', 'nowhere'],
        env=env_for(domain_id, tmp_path),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and 'fig6' in r.stderr  # lists the shipped scenarios
    r = subprocess.run(
        [sdbm_cmd, 'launch', '--no-intra-process'],
        env=env_for(domain_id, tmp_path),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and '--no-intra-process goes with --composed' in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_sim_time_refuses_unequal_rates(tmp_path, sdbm_cmd, domain_id):
    params = tmp_path / 'p.yaml'
    params.write_text('/**/controller:\n  ros__parameters:\n    rate_hz: 100.0\n')
    r = subprocess.run(
        [sdbm_cmd, 'launch', '--params', str(params)],
        env=env_for(domain_id, tmp_path),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and 'one rate_hz' in r.stderr
