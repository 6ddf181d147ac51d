"""
Tier (c): the plant on one host, the controller, actuators and driver on another (issue #12).

Two network namespaces made by the test (``ip netns``, a veth pair, as
root), each a host with its own address; discovery is limited to those
addresses (``ROS_STATIC_PEERS``, localhost range) and Fast DDS uses UDP only
(its shared-memory transport would cross the namespaces).  With 10 % packet
loss (``tc netem``) the protection stays stable and the wheel never locks;
with a 2 s cut the watchdogs engage, braking goes on, and the loop recovers.
Each host records what it sees to its own bag.
"""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

SCENARIO = """name: across_hosts
creep: fig6
initial: {v: 16.0}
demand:
  - {t: 0.0, torque: -4000.0, ramp: 0.2}
end: {standstill_hold: 1.0, max_duration: 70.0}
"""


def _sh(*cmd, check=True):
    return subprocess.run(list(cmd), capture_output=True, text=True, check=check)


def _netns_ok() -> str | None:
    if os.geteuid() != 0:
        return 'needs root (ip netns)'
    if not shutil.which('ip') or not shutil.which('tc'):
        return 'needs iproute2 (ip, tc)'
    probe = f'sdbmprobe{os.getpid()}'
    r = _sh('ip', 'netns', 'add', probe, check=False)
    if r.returncode != 0:
        return f'ip netns is not permitted here: {r.stderr.strip()}'
    _sh('ip', 'netns', 'del', probe, check=False)
    return None


@pytest.fixture
def two_hosts():
    why = _netns_ok()
    if why:
        pytest.skip(why)
    tag = str(os.getpid() % 100000)
    a, b = f'sdbmA{tag}', f'sdbmB{tag}'
    va, vb = f'va{tag}', f'vb{tag}'
    try:
        _sh('ip', 'netns', 'add', a)
        _sh('ip', 'netns', 'add', b)
        _sh('ip', 'link', 'add', va, 'type', 'veth', 'peer', 'name', vb)
        _sh('ip', 'link', 'set', va, 'netns', a)
        _sh('ip', 'link', 'set', vb, 'netns', b)
        for ns, dev, addr in ((a, va, '10.231.7.1/24'), (b, vb, '10.231.7.2/24')):
            _sh('ip', '-n', ns, 'addr', 'add', addr, 'dev', dev)
            _sh('ip', '-n', ns, 'link', 'set', dev, 'up')
            _sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')
        yield {'a': (a, va, '10.231.7.1', '10.231.7.2'), 'b': (b, vb, '10.231.7.2', '10.231.7.1')}
    finally:
        _sh('ip', 'netns', 'del', a, check=False)
        _sh('ip', 'netns', 'del', b, check=False)


def _netem(host, spec: list[str]) -> bool:
    """
    Packet loss with tc netem.

    False where the kernel has no netem (then the loss phase is not run).
    """
    ns, dev, _, _ = host
    r = _sh(
        'ip',
        'netns',
        'exec',
        ns,
        'tc',
        'qdisc',
        'replace',
        'dev',
        dev,
        'root',
        'netem',
        *spec,
        check=False,
    )
    return r.returncode == 0


def _link(host, up: bool) -> None:
    ns, dev, _, _ = host
    _sh('ip', '-n', ns, 'link', 'set', dev, 'up' if up else 'down')


def test_lossy_link_and_a_cut_between_plant_and_controller(two_hosts, tmp_path, domain_id):
    import argparse

    from sdbm_ros.tools.launch import build_commands

    sc = tmp_path / 'sc.yaml'
    sc.write_text(SCENARIO)
    # the watchdogs at 150 ms instead of 50: on a host that steals CPU (13-34 % with both cores
    # busy, measured 2026-12-20) the UDP path between the namespaces stalled for more than 50 ms
    # twelve times in one run (1-3 on an idle host), each a measurement fault that hands the
    # wheel the whole demand, and the creepage then averaged 0.14 against s_R = 0.06 (seen in
    # CI). The link's loss and its 2 s cut are what this test is about; the 50 ms watchdogs
    # are test_failsafe's
    # And a fixed creepage reference of 0.06, near the rail's peak (0.03 at 16 m/s): with the
    # wheel on one host and its brake on the other, the brake torque acts on the wheel only when
    # it has crossed the link (a real wheel and its brake share no network), so the seeking
    # law's creep-force estimate, which takes the brake's own torque, is off by the link's
    # delay, and its reference wandered between 0.015 and 0.17 in runs of this test (on one
    # host it holds 0.034-0.045, as the offline loop does): the README's "Across hosts"
    pf = tmp_path / 'watchdogs.yaml'
    pf.write_text(
        '/**/controller:\n  ros__parameters:\n    stale_timeout: 0.15\n    demand_timeout: 0.15\n'
        '    s_ref: 0.06\n    s_seek: {enabled: false}\n'
        '/**/brake:\n  ros__parameters:\n    ref_timeout: 0.15\n'
        '/**/drive:\n  ros__parameters:\n    ref_timeout: 0.15\n'
        '/**/plant:\n  ros__parameters:\n    torque_timeout: 0.15\n'
    )
    args = argparse.Namespace(
        sdbms=1,
        scenario=str(sc),
        params=str(pf),
        sim_time=False,
        real_time_factor=1.0,
        record=None,
        composed=False,
    )
    cmds = {label.rsplit('/', 1)[-1]: argv for label, argv in build_commands(args, tmp_path)}
    procs = []

    def start(host, argv, name):
        ns, _, me, peer = host
        env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
            ROS_STATIC_PEERS=peer,
            FASTDDS_BUILTIN_TRANSPORTS='UDPv4',
            ROS_LOG_DIR=str(tmp_path / 'log'),
            PYTHONUNBUFFERED='1',
        )
        log = open(tmp_path / f'{name}.log', 'w')
        p = subprocess.Popen(
            ['ip', 'netns', 'exec', ns, *argv], env=env, stdout=log, stderr=subprocess.STDOUT
        )
        procs.append(p)
        return p

    rec = [sys.executable, '-m', 'sdbm_ros.nodes', 'recorder', '--ros-args', '-p']
    try:
        start(two_hosts['a'], rec + [f'output:={tmp_path / "bag_a"}'], 'recorder_a')
        start(two_hosts['b'], rec + [f'output:={tmp_path / "bag_b"}'], 'recorder_b')
        start(two_hosts['a'], cmds['plant'], 'plant')
        for n in ('brake', 'drive', 'controller', 'driver'):
            start(two_hosts['b'], cmds[n], n)
        # wait for the scenario to start (the driver logs it), then degrade the link
        deadline = time.monotonic() + 60
        while 'starts' not in (tmp_path / 'driver.log').read_text():
            assert time.monotonic() < deadline, (tmp_path / 'driver.log').read_text()
            time.sleep(0.2)
        time.sleep(2.0)
        t_loss = time.time()
        lossy_link = all(_netem(h, ['loss', '10%']) for h in two_hosts.values())
        time.sleep(5.0)
        t_cut = time.time()
        for h in two_hosts.values():  # the cut: both ends of the link down for 2 s
            _link(h, False)
        time.sleep(2.0)
        t_back = time.time()
        for h in two_hosts.values():
            _link(h, True)
            _netem(h, ['loss', '0%'])
        deadline = time.monotonic() + 60
        while 'finished' not in (tmp_path / 'driver.log').read_text():
            assert time.monotonic() < deadline, 'the scenario did not finish'
            time.sleep(0.2)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
    from sdbm_ros.bag.reader import read_bag, resample

    run_a = read_bag(tmp_path / 'bag_a').runs[
        '/sdbm1'
    ]  # the plant's host: the wheel as it really moved
    d = resample(run_a)
    t, v, omega, s = d['t'], d['v'], d['omega'], d['s']
    above = v > 1.0
    lossy = (t > t_loss) & (t < t_cut)
    assert lossy.sum() > 500 and above[lossy].all()
    assert (
        omega[lossy].min() > 0.5 and s[lossy].max() < 0.9
    )  # 10 % loss (if netem exists): the wheel never locks
    held = lossy & (t > t_loss + 1.0)
    # and slide protection still holds s near the reference it used (0.06, above), when the
    # plant's host recorded it
    if 's_R' in d:
        assert abs(s[held].mean() - d['s_R'][held].mean()) < 0.05
    assert 0.005 < s[held].mean() < 0.1
    if not lossy_link:
        import warnings

        warnings.warn(
            'tc netem is not available in this kernel: the 10 % loss phase ran on a clean link'
        )
    run_b = read_bag(tmp_path / 'bag_b').runs['/sdbm1']  # the controller's host
    modes = run_b.series['controller/mode']
    cut_modes = set(modes.cols['mode'][(modes.t > t_cut) & (modes.t < t_back + 0.2)])
    assert 'fault' in cut_modes  # the measurements' watchdog engaged
    tb = run_b.series['brake/torque']
    in_cut = (tb.t > t_cut + 0.5) & (tb.t < t_back)
    assert (
        in_cut.sum() > 50 and tb.cols['T_B'][in_cut].min() > 3900.0
    )  # braking goes on: the full demand
    after = modes.cols['mode'][
        modes.t > t_back
    ]  # published on change: the changes after the link is back
    assert (
        len(after)
        and 'fault' not in after[-1:]
        and after[-1] in ('slide_protection', 'braking', 'low_speed')
    )
    assert v[-1] < 0.05  # and the train stopped
