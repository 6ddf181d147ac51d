"""
Tier (c): faults and hostile input on real node processes (issue #12): braking is never lost.

Each test reproduces one finding of issue #12 on the nodes as they run; the
test process is an outside sender (a hostile or broken publisher, or the
driver itself) and watches the graph from outside.
"""

import math
import os
import signal
import subprocess
import time

from graph_helpers import (
    DemandLoop,
    env_for,
    Injector,
    launch,
    LaunchOutput,
    Observer,
    RELAXED_WATCHDOGS,
    start_nodes,
    stop_nodes,
)
import numpy as np

BRAKE_DRY = """name: brake_dry
creep: dry
initial: {v: 15.0}
demand:
  - {t: 0.0, torque: -4000.0}
end: {standstill_hold: 1.0, max_duration: 40.0}
"""
BRAKE_SLIDE = BRAKE_DRY.replace('creep: dry', 'creep: fig6').replace(
    'name: brake_dry', 'name: brake_slide'
)
NO_DRIVER = ('plant', 'brake', 'drive', 'controller')

#: the longest a surviving node may go without publishing after a peer's SIGKILL [s]: its
#: samples come at 40-200 Hz. Before the loopback profile (config/fastdds_localhost.xml, issue
#: #21) a peer killed while it held its shared-memory port's mutex stopped every writer towards
#: it for 1 s (Fast DDS's interprocess lock timeout) and more: the brake 1.0-2.0 s in CI and in
#: a reproduction; the controller 2.8 s once
MAX_SURVIVOR_GAP_S = 0.25


def _max_gap(stamps: np.ndarray, t0: float, t1: float) -> float:
    s = stamps[(stamps >= t0) & (stamps <= t1)]
    return float(np.diff(s).max()) if len(s) > 1 else float('inf')


def _after(a: np.ndarray, t0: float) -> np.ndarray:
    return a[a[:, 0] > t0]


def _scenario(tmp, text):
    f = tmp / 'sc.yaml'
    f.write_text(text)
    return str(f)


def _future_stamps_and_a_clock_stepping_back(obs, inj, drv):
    """Check finding 1: 30 ms of zeros stamped 1e6 s ahead on the demand and brake reference."""
    obs.wait_for(
        lambda: len(obs.array('/sdbm1', 'brake/torque')) > 50, 30, 'the brake to answer'
    )
    drv.value = -3000.0
    obs.wait_for(
        lambda: obs.array('/sdbm1', 'brake/torque')[-1, 1] > 2900.0, 10, 'the brake to apply'
    )
    future = inj.now_ns() + int(1e6 * 1e9)
    t_inj = inj.now_ns() * 1e-9
    m_inj = time.monotonic()
    for _ in range(6):  # 30 ms at 200 Hz
        inj.torque('/sdbm1/driver/torque_demand', 0.0, future)
        inj.torque('/sdbm1/brake/torque_ref', 0.0, future)
        time.sleep(0.005)
    m_end = time.monotonic()
    drv.stamp_offset_ns = -int(0.2e9)  # the driver's clock steps back 0.2 s: still heard
    time.sleep(1.5)
    obs.sync('/sdbm1')
    ref = _after(obs.array('/sdbm1', 'brake/torque_ref'), t_inj + 0.05)
    ref = ref[
        ref[:, 0] < t_inj + 100.0
    ]  # the observer also hears the injected samples themselves
    tb = _after(obs.array('/sdbm1', 'brake/torque'), t_inj + 0.3)
    # the controller kept the real demand: every sample (a rejected demand is no fault; only
    # no good one for demand_timeout, 0.5 s here, is). 0.12.0 made one exception, a rejected
    # demand while no good one came for 10 ms, seen in CI as one sample of 4000 N m when
    # this test's own 200 Hz thread (the driver here) paused (the pause is in the message)
    paused = drv.longest_pause(m_inj - 0.01, m_end + 0.02)
    assert len(ref) > 100 and set(ref[:, 1]) == {3000.0}, (paused, ref[ref[:, 1] != 3000.0])
    assert len(tb) > 100 and tb[:, 1].min() > 2950.0  # the brake never released
    drv.value = -2000.0  # a later good sample is always taken
    time.sleep(0.5)
    obs.sync('/sdbm1')
    ref = obs.array('/sdbm1', 'brake/torque_ref')
    assert ref[ref[:, 0] < t_inj + 100.0][-1, 1] == 2000.0
    time.sleep(1.0)
    rejected = [
        float(v.get('demand.rejected', 0)) for _, _, _, v in obs.diag['/sdbm1/controller']
    ]
    # counted and reported on /diagnostics: all six, unless the controller fell 10 demand
    # samples behind (its subscription keeps the last 10, as docs/interface.md says, so DDS
    # drops the oldest unread one without telling anyone). Such a stall also delays the
    # controller's answers to the plant: the plant's loop latency (p99 of the diagnostics
    # window that holds the injection) is the evidence. Seen in CI with the host stealing
    # 24.7 % of the CPU: 5 counted
    lat = [
        float(v.get('latency_p99_us', 'nan'))
        for t, _, _, v in obs.diag['/sdbm1/plant']
        if m_inj < t < m_end + 2.2
    ]
    stalled = not lat or max(lat) > 10e3 or not all(np.isfinite(lat))
    assert rejected and max(rejected) >= (1 if stalled else 6), (rejected, lat)
    assert max(rejected) <= 6, rejected  # the good samples were never counted as bad


def _non_finite_and_absurd_inputs(obs, inj, drv, plant):
    """Check findings 3 and 4: NaN, -inf, -1e9 demands and v = -1e9 never reduce braking."""
    obs.wait_for(
        lambda: len(obs.array('/sdbm1', 'brake/torque_ref')) > 50,
        30,
        'the controller to answer',
    )
    drv.value = -2500.0
    time.sleep(1.0)
    for bad in (float('nan'), -math.inf, -1e9):
        t0 = time.time()
        n0 = len(obs.modes['/sdbm1'])
        drv.value = bad
        # a rejected demand holds the last good one until demand_timeout (0.5 s here), then
        # the fault (issue #21: a rejected sample is no fault by itself)
        obs.wait_for(lambda: 'fault' in [m for _, m in obs.modes['/sdbm1'][n0:]], 10,
                     f'the fault ({bad})')
        time.sleep(0.1)
        obs.sync('/sdbm1')
        ref = _after(obs.array('/sdbm1', 'brake/torque_ref'), t0 + 0.05)
        ref = ref[ref[:, 0] < t0 + 100.0]  # not the first phase's samples stamped 1e6 s ahead
        assert len(ref) > 50, bad
        # fault: the brake gets the last braking demand, at least the fail-safe 4000 N m; never
        # 1e9
        assert ref[:, 1].min() >= 2500.0 and ref[:, 1].max() <= 4000.0, (
            bad,
            ref[:, 1].min(),
            ref[:, 1].max(),
        )
        assert ref[-1, 1] == 4000.0
        assert obs.modes['/sdbm1'][-1][1] == 'fault'
        drv.value = -2500.0
        time.sleep(0.5)
        obs.sync('/sdbm1')
        ref = obs.array('/sdbm1', 'brake/torque_ref')
        assert ref[ref[:, 0] < t0 + 100.0][-1, 1] == 2500.0  # leaving the fault
    # an absurd measured speed beside the plant's valid stream is junk: rejected and counted (the
    # test reads the log), never a mode change. 0.12.4 and earlier took it and faulted on it
    # where its stamp let the wall-time loop compute it: by chance (the test failed 1 run in 3)
    n_modes = len(obs.modes['/sdbm1'])
    _absurd_speeds(inj, 20)
    time.sleep(0.3)
    obs.sync('/sdbm1')
    assert obs.modes['/sdbm1'][n_modes:] == [], obs.modes['/sdbm1'][n_modes:]
    # a plant whose speed is only ever absurd (stopped, the absurd sender alone): a fault (full
    # brake) after stale_timeout (0.5 s here), never "low speed" (protection off)
    os.kill(plant.pid, signal.SIGSTOP)
    try:
        _absurd_speeds(inj, 100)
    finally:
        os.kill(plant.pid, signal.SIGCONT)
    obs.sync('/sdbm1')  # the plant's samples again, and what the controller said before them
    modes = [m for _, m in obs.modes['/sdbm1'][n_modes:]]
    assert 'fault' in modes and 'low_speed' not in modes, modes


def _absurd_speeds(inj, n):
    """Send ``n`` pairs of v = -1e9 m/s and s = 0 on /sdbm1's measurements, 10 ms apart."""
    for _ in range(n):
        st = inj.now_ns()
        inj.publish(
            '/sdbm1/vehicle/velocity', 'geometry_msgs/msg/TwistStamped', (-1e9, 0, 0, 0, 0, 0), st
        )
        inj.publish('/sdbm1/wheel/creep', 'geometry_msgs/msg/Vector3Stamped', (0.0, 0.0, 0.0), st)
        time.sleep(0.01)


def test_future_stamps_a_clock_stepping_back_and_absurd_inputs_never_reduce_braking(
    tmp_path, domain_id
):
    """
    Findings 1, 3 and 4, one after the other on one graph (two tests with the same graph before).

    The plant, brake, drive and controller as processes; the test is the driver.
    """
    obs = Observer(['/sdbm1'], domain_id)
    inj = Injector(obs)
    # the test is the driver: a pause of its thread past a 50 ms demand watchdog would brake with
    # failsafe_brake (right, but not this test's claim), so the watchdogs are relaxed
    pf = tmp_path / 'relaxed.yaml'
    pf.write_text(RELAXED_WATCHDOGS)
    procs = start_nodes(
        tmp_path, domain_id, _scenario(tmp_path, BRAKE_DRY), nodes=NO_DRIVER, params=str(pf)
    )
    try:
        drv = DemandLoop(inj)
        _future_stamps_and_a_clock_stepping_back(obs, inj, drv)
        _non_finite_and_absurd_inputs(obs, inj, drv, procs['plant'])
        drv.stop()
    finally:
        stop_nodes(procs)
        obs.close()
    log = (tmp_path / 'nodes' / 'controller.log').read_text()
    assert 'v: rejected a sample (implausible)' in log, log[-3000:]


def test_controller_killed_mid_braking_leaves_the_brake_to_the_driver(tmp_path, domain_id):
    """
    Finding 2: the brake goes to the driver's braking demand when its reference stops.

    And says so.
    """
    obs = Observer(['/sdbm1'], domain_id)
    procs = start_nodes(tmp_path, domain_id, _scenario(tmp_path, BRAKE_SLIDE))
    try:
        obs.wait_for(
            lambda: any(m == 'slide_protection' for _, m in obs.modes['/sdbm1']),
            40,
            'slide protection',
        )
        t_slide = time.time()  # the torque's stamps are the wall clock of this wall-time graph
        # the mode and the torque come on different topics, discovered apart: wait for both
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque')[:, 0] > t_slide + 1.0).sum() > 20,
            20,
            'the brake torque 1 s into slide protection',
        )
        tb = obs.array('/sdbm1', 'brake/torque')
        assert tb[-1, 1] < 3000.0  # the WSP holds the brake below the 4000 N m demand
        procs['controller'].send_signal(signal.SIGKILL)
        t_kill = time.time()
        # judged on the brake's own stamps, waited for: under load the observer (this process,
        # every topic of the SDBM at 200 Hz) can fall a second behind the graph, and a fixed sleep
        # then saw no sample at all (CI, the host stealing 20.8 % of the CPU)
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque')[:, 0] > t_kill + 0.5).sum() > 20,
            20,
            'the brake torque 0.5 s after the kill',
        )
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque')[:, 1] > 3900.0).sum() > 20,
            20,
            "the driver's 4000 N m at the brake",
        )
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque')[:, 0] > t_kill + 2.0).sum() > 20,
            20,
            'the brake torque 2 s after the kill',
        )
        tb = obs.array('/sdbm1', 'brake/torque')
        after = tb[tb[:, 0] > t_kill]
        full = after[after[:, 1] > 3900.0]
        # within 0.5 s the driver's 4000 N m, and it stays
        assert full[0, 0] < t_kill + 0.5, full[0, 0] - t_kill
        assert after[after[:, 0] >= full[0, 0], 1].min() > 3900.0
        # and the brake never stopped publishing (its watchdog's samples come at 40 Hz)
        gap = _max_gap(tb[:, 0], t_kill - 0.5, t_kill + 2.0)
        assert gap < MAX_SURVIVOR_GAP_S, gap
        obs.wait_for(
            lambda: [m for _, lvl, m, _ in obs.diag['/sdbm1/brake'] if lvl > 0][-1:]
            and 'fail-safe' in [m for _, lvl, m, _ in obs.diag['/sdbm1/brake'] if lvl > 0][-1],
            10,
            "the brake's fail-safe on /diagnostics",
        )
    finally:
        stop_nodes(procs)
        obs.close()


def test_the_plant_rejects_absurd_torques_and_keeps_ticking(tmp_path, domain_id):
    """Finding 5: 1e12 N m and NaN torques used to hang the integrator."""
    obs = Observer(['/sdbm1'], domain_id)
    inj = Injector(obs)
    procs = start_nodes(tmp_path, domain_id, _scenario(tmp_path, BRAKE_DRY))
    try:
        obs.wait_for(
            lambda: len(obs.array('/sdbm1', 'vehicle/velocity')) > 100, 40, 'the plant to tick'
        )
        t0 = time.time()
        for bad in (1e12, float('nan'), float('inf')):
            for _ in range(10):
                inj.torque('/sdbm1/brake/torque', bad)
                inj.torque('/sdbm1/drive/torque', bad)
                time.sleep(0.005)
        time.sleep(1.0)
        obs.sync('/sdbm1')
        v = _after(obs.array('/sdbm1', 'vehicle/velocity'), t0)
        assert len(v) > 150  # still at its rate
        assert np.all(np.isfinite(v[:, 1])) and v[:, 1].min() >= 0.0
        assert procs['plant'].poll() is None
    finally:
        stop_nodes(procs)
        obs.close()


def _children(pid):
    from pathlib import Path

    out = []
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                st = (d / 'stat').read_text().split()
                if int(st[3]) == pid and st[2] != 'Z':
                    out.append(int(d.name))
            except (OSError, IndexError):
                pass
    return out


def _alive(pid):
    try:
        return open(f'/proc/{pid}/stat').read().split()[2] != 'Z'
    except OSError:
        return False


def test_a_second_launch_on_a_live_namespace_is_refused(tmp_path, domain_id, sdbm_cmd):
    """Finding 6: two launches on one domain used to share /sdbm1."""
    obs = Observer(['/sdbm1'], domain_id)
    first = launch(
        ['--scenario', 'fig6', '--composed', '--wall-time', '--duration', '40'],
        domain_id,
        tmp_path / 'a',
    )
    try:
        obs.wait_for(
            lambda: obs.status.get('/sdbm1') in ('running', 'waiting'), 30, 'the first launch'
        )
        r = subprocess.run(
            [
                sdbm_cmd,
                'launch',
                '--scenario',
                'fig6',
                '--composed',
                '--log-dir',
                str(tmp_path / 'b'),
            ],
            env=env_for(domain_id, tmp_path),
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and '/sdbm1' in r.stderr and 'already live' in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and 'Traceback' not in r.stderr
        assert first.poll() is None  # the first run goes on
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=30)
        obs.close()


def test_the_graph_dies_with_its_launcher_on_sigkill_and_sighup(tmp_path, domain_id):
    """Finding 7: the children used to run on after SIGKILL or SIGHUP of the launcher."""
    for sig, extra in ((signal.SIGKILL, []), (signal.SIGHUP, ['--composed'])):
        obs = Observer(['/sdbm1'], domain_id)
        try:
            p = launch(
                ['--scenario', 'fig6', '--wall-time', '--duration', '60', *extra],
                domain_id,
                tmp_path / sig.name,
            )
            obs.wait_for(lambda: obs.status.get('/sdbm1') == 'running', 40, 'the scenario to run')
            kids = _children(p.pid)
            assert kids
            os.kill(p.pid, sig)
            p.communicate(timeout=30)
            deadline = time.monotonic() + 8
            while time.monotonic() < deadline and any(_alive(k) for k in kids):
                time.sleep(0.1)
            assert not [k for k in kids if _alive(k)], sig
        finally:
            obs.close()


def test_a_hung_node_is_noticed_by_the_launcher(tmp_path, domain_id):
    """
    Finding 5: a node that stops ticking (here.

    Stopped with SIGSTOP) while its process lives on.
    """
    obs = Observer(['/sdbm1'], domain_id)
    try:
        p = launch(['--scenario', 'fig6', '--wall-time', '--duration', '60'], domain_id, tmp_path)
        launched = LaunchOutput(p)
        assert launched.said_running(40), ''.join(launched.lines)
        # the plant has reported since the launcher was connected: the claim is the liveness
        # watchdog, 6 s after a node's last report. A plant stopped before the launcher heard it
        # is the start-up path's, 25 s after the start (seen in CI: this test then took 27 s;
        # and once with the observer's first plant report in hand, which the launcher, whose
        # node starts after the nodes, had not had)
        m = time.monotonic()
        obs.wait_for(lambda: any(r[0] > m + 1.5 for r in obs.diag.get('/sdbm1/plant', [])), 20,
                     "the plant's reports after the launcher's")
        plant = [
            k
            for k in _children(p.pid)
            if 'sdbm_ros.nodes plant' in open(f'/proc/{k}/cmdline').read().replace('\0', ' ')
        ]
        assert len(plant) == 1
        os.kill(plant[0], signal.SIGSTOP)
        t0 = time.monotonic()
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            raise AssertionError('the launcher did not notice: ' + launched.text()) from None
        out = launched.text()
        assert p.returncode == 1 and '/sdbm1/plant stopped reporting (no /diagnostics for' in (
            out), out
        assert time.monotonic() - t0 < 20  # 6 s without reports, then the graph's stop
    finally:
        obs.close()


def test_a_silent_plant_leaves_the_controller_braking_with_the_full_demand(tmp_path, domain_id):
    """
    The measurements' watchdog.

    The controller keeps its references going, in fault, full demand.
    """
    obs = Observer(['/sdbm1'], domain_id)
    procs = start_nodes(tmp_path, domain_id, _scenario(tmp_path, BRAKE_SLIDE))
    try:
        obs.wait_for(
            lambda: any(m == 'slide_protection' for _, m in obs.modes['/sdbm1']),
            40,
            'slide protection',
        )
        procs['plant'].send_signal(signal.SIGKILL)
        t_kill = time.time()
        # waited for, not slept on: the observer can lag the graph on a loaded host
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque_ref')[:, 0] > t_kill + 0.2).sum() > 10,
            20,
            'the references 0.2 s after the kill',
        )
        ref = obs.array('/sdbm1', 'brake/torque_ref')
        late = ref[ref[:, 0] > t_kill + 0.2]
        assert late[0, 0] < t_kill + 0.7, late[0, 0] - t_kill  # they kept coming (40 Hz)
        obs.wait_for(
            lambda: (obs.array('/sdbm1', 'brake/torque_ref')[:, 0] > t_kill + 2.0).sum() > 10,
            20,
            'the references 2 s after the kill',
        )
        gap = _max_gap(obs.array('/sdbm1', 'brake/torque_ref')[:, 0], t_kill - 0.5, t_kill + 2.0)
        assert gap < MAX_SURVIVOR_GAP_S, gap  # and never stopped
        assert np.all(late[:, 1] == 4000.0)  # references keep coming: the full demand
        obs.wait_for(lambda: obs.modes['/sdbm1'][-1][1] == 'fault', 10, 'the mode fault')
    finally:
        stop_nodes(procs)
        obs.close()


def test_a_composed_node_still_hears_a_publisher_outside_its_process(tmp_path, domain_id):
    """
    In a composed process the nodes feed each other without DDS (nodes/intra.py).

    A sender outside the process (a standard tool, or here a hostile one) must still reach them:
    the composed controller rejects and counts an absurd measured speed from outside (as junk
    beside its plant's valid stream: no mode change; until 0.12.4 a fault, where the sample's
    stamp let the loop compute it, by chance).
    """
    obs = Observer(['/sdbm1'], domain_id)
    inj = Injector(obs)
    p = launch(
        ['--scenario', _scenario(tmp_path, BRAKE_DRY), '--composed', '--wall-time',
         '--duration', '30'],
        domain_id,
        tmp_path,
    )
    try:
        obs.wait_for(
            lambda: len(obs.array('/sdbm1', 'brake/torque_ref')) > 50, 30, 'the graph to run'
        )
        n_modes = len(obs.modes['/sdbm1'])
        log_file = tmp_path / 'launch' / 'sdbm1_sdbm_graph.log'
        end = time.time() + 8.0
        while time.time() < end and 'v: rejected a sample (implausible)' not in (
            log_file.read_text()
        ):
            _absurd_speeds(inj, 10)
        obs.sync('/sdbm1')
        assert obs.modes['/sdbm1'][n_modes:] == [], obs.modes['/sdbm1'][n_modes:]
        log = log_file.read_text()
        assert 'v: rejected a sample (implausible)' in log, log[-2000:]
        assert '/sdbm1/vehicle/velocity: a publisher outside this process' in log, log[-2000:]
    finally:
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=30)
        obs.close()


STUCK_NODE = """
import re
import sys

from rclpy.node import Node
from sdbm_ros.nodes.base import run


class Stuck(Node):
    def __init__(self):
        super().__init__('stuck')
        self.create_timer(0.2, lambda: print('spinning', flush=True))

    def destroy_node(self):
        # a C call that holds the GIL and does not return, as a Fast DDS DataWriter deletion or
        # publish can when its peers stop at the same moment (catastrophic backtracking)
        re.match(r'(a+)+$', 'a' * 64 + 'b')


sys.exit(run(Stuck, ['stuck']))
"""


def test_a_node_whose_middleware_clean_up_hangs_is_ended_by_its_shutdown_watchdog(
    tmp_path, domain_id
):
    """
    After the stop signal the kernel's alarm ends a node that cannot finish (never a leftover).

    No Python timer can: the call that hangs holds the GIL.
    """
    import sys

    from sdbm_ros.core.schedule import SHUTDOWN_GRACE_S

    script = tmp_path / 'stuck.py'
    script.write_text(STUCK_NODE)
    p = subprocess.Popen(
        [sys.executable, str(script)],
        env=env_for(domain_id, tmp_path),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == 'spinning'
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(timeout=SHUTDOWN_GRACE_S + 10)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == -signal.SIGALRM, p.returncode
    assert SHUTDOWN_GRACE_S - 0.5 < took < SHUTDOWN_GRACE_S + 1.5, took


#: the hostile tests' watchdogs [s], and the premise on the sender's valid stream: its longest
#: gap stays 0.1 s under them (a gap that a watchdog may catch would make a fault right); the
#: sender, a Python process writing junk on four topics beside its 200 Hz stream, paused 118 ms
#: in CI with the suite's other processes on the two cores
HOSTILE_WATCHDOG_S = 0.3
SENDER_GAP_MAX_S = HOSTILE_WATCHDOG_S - 0.1


def _hostile_run(tmp_path, domain_id, mode):
    """Run the controller, brake and drive; a sender process plays plant and driver, attacks."""
    import json
    import sys

    # the observer hears outputs that are not attacked only: subscribed to the attacked
    # inputs, it took the flood's 4400 samples/s in Python beside the controller on this
    # 2-core machine
    heard = ('brake/torque',) if mode == 'junk' else ('brake/torque', 'brake/torque_ref')
    obs = Observer(['/sdbm1'], domain_id, topics=heard)
    # watchdogs of HOSTILE_WATCHDOG_S (50 ms by default): the junk that switched the protection
    # off did so for its whole second, which 0.3 s still catches, while the 50 ms default also
    # caught stalls of this 2-core machine running three nodes, the sender and the observer (seen
    # in CI)
    wd = tmp_path / 'watchdogs.yaml'
    w = HOSTILE_WATCHDOG_S
    wd.write_text(
        f'/**/controller:\n  ros__parameters:\n    stale_timeout: {w}\n    demand_timeout: {w}\n'
        f'/**/brake:\n  ros__parameters:\n    ref_timeout: {w}\n'
        f'/**/drive:\n  ros__parameters:\n    ref_timeout: {w}\n'
    )
    procs = start_nodes(tmp_path, domain_id, _scenario(tmp_path, BRAKE_SLIDE),
                        nodes=('brake', 'drive', 'controller'), params=str(wd))
    try:
        time.sleep(2.0)  # the nodes are up and matched before the sender starts
        sender = subprocess.run(
            [sys.executable, os.path.join(os.path.dirname(__file__), '..', 'hostile_sender.py'),
             mode, '3.0', '1.5', '1.5'],
            env=env_for(domain_id, tmp_path), capture_output=True, text=True, timeout=120,
        )
        assert sender.returncode == 0, sender.stderr[-2000:]
        run = json.loads(sender.stdout.strip().splitlines()[-1])
        time.sleep(0.3)
        return obs, run
    finally:
        stop_nodes(procs)


def test_junk_beside_a_valid_stream_never_switches_slide_protection_off(tmp_path, domain_id):
    """
    Issue #21: garbage payloads interleaved with valid 200 Hz samples, for 1.5 s.

    Empty, truncated, random, wrong-endian and well-framed non-finite or absurd samples of the
    valid samples' own stamps, on every input of the controller, brake and drive: slide
    protection holds throughout (no fault, the brake below the demand, at the plant's rate), and
    the junk is counted.
    """
    obs, run = _hostile_run(tmp_path, domain_id, 'junk')
    try:
        # the premise: the sender's valid stream never paused for as long as a watchdog (else a
        # fault would be right)
        assert run['max_gap_s'] < SENDER_GAP_MAX_S, run
        t0, t1 = run['hostile_from'], run['hostile_to']
        # the modes while the sender ran (it stops at t1 + 1.5 s: then the controller faults, as
        # it must without measurements), as the observer received them, on the wall clock (the
        # controller's log pauses after 5 changes in 1 s: a flap at start-up hid the rest in CI)
        modes = list(obs.modes['/sdbm1'])
        # while the junk flows and after it, until the sender stops: slide protection throughout
        # (a fault before the junk begins is no part of this claim: seen once in CI, a 2-core
        # machine's stall at start-up while the sender's valid stream had no gap)
        before = [m for t, m in modes if t < t0]
        assert before and before[-1] == 'slide_protection', modes
        assert all(m == 'slide_protection' for t, m in modes if t0 <= t < t1 + 1.4), modes
        # the brake's torque (brake/torque_ref itself carries the junk, and the observer hears
        # it too): the brake followed the protected reference throughout
        tb = obs.array('/sdbm1', 'brake/torque')
        during = tb[(tb[:, 0] > t0) & (tb[:, 0] < t1)]
        # the brake's samples while the junk flows against the same run's valid-only 1.5 s
        # before it, which ran at the plant's rate (the premise). Up to 0.12.0 the junk cost up to
        # 8 % of the ticks, in one gap of 50-130 ms at its start: the brake's and the drive's
        # first log line ("rejected a sample") paid rclpy's first-log cost (base.warm_logging)
        # while their readers, 5 valid samples deep beside the junk, overflowed. Measured
        # 2026-12-21 with the warm-up, beside a busy loop on one core: 298-300 of 300, the
        # longest gap 15 ms. What the protection needs: no fault, the mode, every tick
        pre = tb[(tb[:, 0] > t0 - 1.5) & (tb[:, 0] < t0)]
        assert len(pre) >= 0.95 * 200 * 1.5, len(pre)
        assert len(during) / (t1 - t0) >= 0.95 * len(pre) / 1.5, (len(during), len(pre))
        assert np.diff(during[:, 0]).max() < 0.025, np.diff(during[:, 0]).max()
        assert np.isfinite(during[:, 1]).all() and during[:, 1].max() < 3000.0
        for node in ('controller', 'brake', 'drive'):
            log = (tmp_path / 'nodes' / f'{node}.log').read_text()
            faults = [
                ln for ln in log.splitlines()
                if 'fault: ' in ln and t0 <= float(ln.split('[')[2].split(']')[0]) < t1 + 1.4
            ]
            assert not faults, (node, faults)
            assert 'rejected a sample' in log, (node, log[-2000:])  # the junk is counted
    finally:
        obs.close()


def test_valid_samples_at_ten_times_the_rate_duplicated_or_out_of_order_keep_the_loop(
    tmp_path, domain_id
):
    """Issue #21: a second sender of valid samples: the loop keeps its 200 Hz and protection."""
    from graph_helpers import cpu_ticks, steal_share

    before = cpu_ticks()
    obs, run = _hostile_run(tmp_path, domain_id, 'flood')
    steal = steal_share(before, cpu_ticks())
    try:
        # the premise: the sender kept its rate (no gap a watchdog may catch)
        assert run['max_gap_s'] < SENDER_GAP_MAX_S, run
        t0, t1 = run['hostile_from'], run['hostile_to']
        ref = obs.array('/sdbm1', 'brake/torque_ref')
        during = ref[(ref[:, 0] > t0) & (ref[:, 0] < t1)]
        rate = len(during) / (t1 - t0)
        # one tick per period, not ten: the claim is the ceiling. Below: the flood is 2200
        # samples/s more through a Python node, and a node's reader keeps the last 10 samples
        # (PERIODIC_SUB_QOS), 4.5 ms of the flood, so every longer stall of the controller's
        # process loses plant samples to it. Measured: idle 200 Hz; in CI on a clean clone with
        # 6-10 % of the CPU stolen by the host 187; beside a busy loop on one core 176; with
        # 24-26 % stolen (2026-12-21, two clean-clone runs) 142 and 150. The floor says the
        # loop keeps running: 160 on a host that steals at most 10 %, 120 beyond (the share is
        # measured over this test's run); protection is judged below on every host
        floor = 160.0 if steal is None or steal <= 0.10 else 120.0
        assert floor <= rate <= 210, (rate, steal)
        log = (tmp_path / 'nodes' / 'controller.log').read_text()
        # the flood's window and the 1.4 s after it: a stall at the sender's start, before the
        # flood, is not this test's claim (seen in CI: no sample for 200 ms 0.27 s into the
        # sender's stream, 2.7 s before the flood, while the sender's own gaps stayed < 40 ms)
        faults = [ln for ln in log.splitlines()
                  if 'fault: ' in ln and t0 <= float(ln.split('[')[2].split(']')[0]) < t1 + 1.4]
        assert not faults, faults
        assert during[:, 1].max() < 3000.0
    finally:
        obs.close()
