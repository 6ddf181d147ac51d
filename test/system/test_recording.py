"""Tier (c): recording the real graph; clean stop, SIGKILL + repair, and the full-rate count."""

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from graph_helpers import BIN, env_for, launch, LaunchOutput, Observer
import numpy as np
import pytest
from test_graph import _children
import yaml


def sdbm(env, *args, timeout=300):
    return subprocess.run(
        [str(BIN / 'sdbm'), *args], capture_output=True, text=True, timeout=timeout, env=env
    )


V_CUT = 3.0 / 3.6


def _check_fig6(d):
    """Fig. 6 as the graph ran it, from the bag (resampled on the plant's samples)."""
    s_R, v_s_R, s, v_s = d['s_R'], d['v_s_R'], d['s'], d['v_s']
    v, omega, dem, ref_d, ref_b = d['v'], d['omega'], d['demand'], d['T_D_ref'], d['T_B_ref']
    t = d['t']
    # select-low: never above the demand
    assert ref_d.max() <= dem.max() + 1e-9 and ref_b.max() <= -dem.min() + 1e-9
    # driving: the wheel skids, then v_s is held near the creep-velocity reference the controller
    # published (adhesion-seeking: near the traction peak, -0.2 to -0.5 m/s here)
    skid = (dem > 0) & (ref_d < dem - 1.0)
    assert skid.sum() > 200, 'skid protection never limited the drive torque'
    held = skid & (t > t[np.argmax(skid)] + 1.0)
    assert abs((v_s - v_s_R)[held].mean()) < 0.1 and -1.0 < v_s_R[held].mean() < -0.1
    # braking: slide protection holds s near its reference (near the creep-force peak, which on
    # fig6's rails rises from s = 0.03 at 8 m/s to 0.1 at 1 m/s: mean 0.06-0.10 measured), the
    # wheel never locks, the train stops
    slide = (dem < 0) & (ref_b < -dem - 1.0) & (v > 2.0)
    assert slide.sum() > 100, 'slide protection never limited the brake torque'
    held = slide & (t > t[np.argmax(slide)] + 1.0)
    assert abs((s - s_R)[held].mean()) < 0.01 and 0.01 <= s_R[held].mean() < 0.15
    braking_above_cut = (dem < 0) & (v > V_CUT + 0.2)
    assert s[braking_above_cut].max() < 0.9 and omega[braking_above_cut].min() > 0.5  # no lock-up
    assert v[-1] < 0.05  # stopped
    assert {'skid_protection', 'slide_protection', 'low_speed'} <= set(d['mode'])


@pytest.mark.long
def test_two_sdbms_fig6_recorded_checked_plotted_and_readable(tmp_path, domain_id):
    """
    Fig. 6 on two SDBMs, every node its own process: recorded, checked, plotted, read back.

    (the fig6-as-processes case of test_graph folded in: the same graph, judged from the bag in
    simulated time; the wall-time figures are bench/graph.py's)
    """
    bag = tmp_path / 'run'
    # the command as it stands: two SDBMs, every node its own process, (default) simulated
    # time
    p = launch(['--sdbms', '2', '--scenario', 'fig6', '--record', str(bag)], domain_id, tmp_path)
    # while it runs, the usual look at it without the ros2 CLI (issue #20), as a user looks at a
    # running graph: once the launcher says it is connected (an echo started in the burst of
    # eleven participants starting gave no output and no exit for 120 s once, in CI), the mode
    # (latched: heard at once), the topics and the plant's rate, all at once (one after
    # another, the list came after the run had ended: seen in CI)
    from concurrent.futures import ThreadPoolExecutor

    launched = LaunchOutput(p)
    assert launched.said_running(180), ''.join(launched.lines)
    env = env_for(domain_id, tmp_path)
    asks = {'echo': ['/sdbm1/controller/mode', '--once'],
            'hz': ['/sdbm1/wheel/creep', '--duration', '3'], 'list': ['-t']}
    with ThreadPoolExecutor(len(asks)) as pool:
        futures = {verb: pool.submit(sdbm, env, 'topic', verb, *args, '--timeout', '60',
                                     timeout=120) for verb, args in asks.items()}
        looks = {verb: f.result() for verb, f in futures.items()}
    p.wait(timeout=300)
    out = launched.text()
    r = looks['echo']
    from sdbm_ros.core.controller import MODES

    m = re.fullmatch(r'data: (\w+)\n---\n', r.stdout)
    assert r.returncode == 0 and m and m.group(1) in MODES, (r.stdout, r.stderr)
    r = looks['hz']
    assert r.returncode == 0 and re.search(r'(average rate: \d+\.\d+ Hz|no new messages)',
                                           r.stdout), (r.stdout, r.stderr)
    r = looks['list']
    assert r.returncode == 0 and '/sdbm1/wheel/creep [geometry_msgs/msg/Vector3Stamped]' in (
        r.stdout), (r.stdout, r.stderr)
    assert p.returncode == 0, out
    assert 'every scenario finished' in out and '11 processes' in out  # with the recorder
    # per-SDBM progress while it runs, and a summary at the end (issue #11)
    assert re.search(r'sdbm launch: /sdbm1 running +t +\d+\.\d+ s +v +\d+\.\d+ m/s +mode ',
                     out), out
    summary = out[out.index('sdbm launch: summary'):]
    # (fig6 ends at 22.0 s: the adhesion-seeking drive reaches a higher speed in its 10 s)
    assert re.search(r'/sdbm1: finished, scenario t = 2\d\.\d\d s', summary), summary
    assert re.search(r'plant ticks \d+, late \d+, missed \d+', summary), summary
    from sdbm_ros.bag.reader import read_bag as read, resample

    for ns in ('/sdbm1', '/sdbm2'):
        _check_fig6(resample(read(bag).runs[ns]))
    env = env_for(domain_id, tmp_path)
    r = sdbm(env, 'bag', 'check', str(bag), '--json')
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr
    rep = json.loads(r.stdout)
    assert [s['namespace'] for s in rep['sdbms']] == ['/sdbm1', '/sdbm2']
    for s in rep['sdbms']:
        assert s['lockups'] == [] and s['slide_protection'] and s['skid_protection']
        # each SDBM's record ends where its own scenario ends (its clock stops), not when the last
        # finishes
        assert s['scenario_end'] and s['scenario_end']['recorded_after_s'] < 0.05, s[
            'scenario_end'
        ]
        assert abs(s['duration_s'] - rep['sdbms'][0]['duration_s']) < 0.05
        # the plant's last health report is its final count: every recorded sample a tick
        assert s['timing']['ticks'] == s['samples'], (s['timing'], s['samples'])
    # two identical SDBMs in simulated time: identical judgements, the mode's changes and the
    # scenario's end included (both stamped on the plant's timeline, issue #20). What depends
    # on how long the recorder ran past each scenario's end (each plant's clock stops with its
    # scenario, the launcher then stops them one after another: a few samples apart, seen in
    # CI: 4409 against more) is the record's length, not a judgement: left out, and bounded
    # above

    def judged(s):
        ns = s['namespace']
        s = {k: v for k, v in s.items()
             if k not in ('samples', 'duration_s', 'completeness', 'timing', 'namespace')}
        s['scenario_end'] = {k: v for k, v in s['scenario_end'].items()
                             if k != 'recorded_after_s'}
        s['verdicts'] = [(v['criterion'].split(' (')[0], v['passed']) for v in s['verdicts']]
        return json.dumps(s, sort_keys=True).replace(ns, 'NS')

    one, two = (judged(s) for s in rep['sdbms'])
    assert one == two
    r = sdbm(env, 'bag', 'plot', str(bag), '-o', str(tmp_path / 'fig.png'))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / 'fig_sdbm1.png').stat().st_size > 20000 and (
        tmp_path / 'fig_sdbm2.png'
    ).exists()
    # two independent SDBMs (a body each) are not one vehicle: no whole-vehicle figure
    assert not (tmp_path / 'fig_vehicle.png').exists()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    for f in (
        'version',
        'storage_identifier',
        'duration',
        'starting_time',
        'message_count',
        'topics_with_message_count',
        'relative_file_paths',
        'files',
    ):
        assert f in info
    # simulated time: the bag's timeline is the simulated clock (what Foxglove/PlotJuggler show),
    # from 0
    # to the scenario's end, not the wall-clock span of the run
    assert info['starting_time']['nanoseconds_since_epoch'] < 1e9
    # fig6 ends at 22.0 s (the adhesion-seeking drive reaches a higher speed before braking)
    assert 20.0 < info['duration']['nanoseconds'] * 1e-9 < 24.0, info['duration']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    for ns in (
        '/sdbm1',
        '/sdbm2',
    ):  # the recorder was in before the clock started: the bag holds t = 0
        from sdbm_ros.bag.reader import read_bag

        run = read_bag(bag).runs[ns]
        assert all(
            s.t[0] <= 0.005
            for name, s in run.series.items()
            if name not in ('controller/mode', 'driver/status')
        )
    creep = topics['/sdbm1/wheel/creep']['topic_metadata']
    assert (
        creep['type'] == 'geometry_msgs/msg/Vector3Stamped'
        and creep['serialization_format'] == 'cdr'
    )
    assert creep['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert (
        creep['offered_qos_profiles'][0]['durability'] == 'transient_local'
    )  # periodic topics (docs/interface.md)
    assert creep['type_description_hash'].startswith('RIHS01_')
    # both readers
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as rd:
        n = sum(1 for c, _, d in rd.messages() if rd.deserialize(d, c.msgtype) is not None)
    assert n == info['message_count']
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    m = 0
    for rel in info['relative_file_paths']:
        with open(bag / rel, 'rb') as f:
            for *_, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages():
                m += 1
    assert m == info['message_count']


def test_clean_stop_on_sigint_loses_nothing_that_arrived(tmp_path, domain_id):
    bag = tmp_path / 'sigint'
    p = launch(['--scenario', 'fig6', '--composed', '--record', str(bag)], domain_id, tmp_path)
    # Ctrl-C 2 s after the launcher itself says the scenario runs, as a user presses it: an
    # observer of the test's own saw it running while the launcher, another participant, had
    # not yet heard the nodes (CI, loaded: its summary said "never started")
    launched = LaunchOutput(p)
    try:
        assert launched.said_running(60) and p.poll() is None, ''.join(launched.lines)
        time.sleep(2.0)
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    out = launched.text()
    assert p.returncode == 130, out
    log = (tmp_path / 'launch' / 'recorder.log').read_text()
    received = int(re.search(r'bag closed: (\d+) messages', log).group(1))
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == received > 1000
    # the summary says where it was interrupted, and its figures are the bag's (the nodes'
    # final reports, issue #20)
    summary = out[out.index('sdbm launch: summary'):]
    m = re.search(r'/sdbm1: interrupted at scenario t = (\d+\.\d\d) s', summary)
    assert m, summary
    ticks = int(re.search(r'plant ticks (\d+)', summary).group(1))
    r = sdbm(env_for(domain_id, tmp_path), 'bag', 'check', str(bag), '--json')
    rep = json.loads(r.stdout)['sdbms'][0]
    assert rep['scenario_status'] == f'interrupted at scenario t = {m.group(1)} s'
    assert rep['timing']['ticks'] == ticks


def test_sigkill_of_the_recorder_then_repair(tmp_path, domain_id):
    bag = tmp_path / 'killed'
    obs = Observer(['/sdbm1'], domain_id)
    try:
        p = launch(['--scenario', 'fig6', '--composed', '--record', str(bag)], domain_id, tmp_path)
        obs.wait_for(lambda: obs.status.get('/sdbm1') == 'running', 40, 'the scenario to run')
        time.sleep(3.0)
        rec = [pid for pid, cmd in _children(p.pid) if 'sdbm_ros.nodes recorder' in cmd]
        assert len(rec) == 1
        seen = len(obs.array('/sdbm1', 'wheel/creep'))
        os.kill(rec[0], signal.SIGKILL)
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 1 and 'recorder died' in out
    finally:
        obs.close()
    env = env_for(domain_id, tmp_path)
    r = sdbm(env, 'bag', 'info', str(bag))
    assert r.returncode == 2 and 'repair' in r.stderr
    r = sdbm(env, 'bag', 'repair', str(bag))
    assert r.returncode == 0, r.stderr
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    creep = [
        t
        for t in info['topics_with_message_count']
        if t['topic_metadata']['name'] == '/sdbm1/wheel/creep'
    ][0]
    # at most the last second (flush period 0.5 s, 200 Hz) is lost
    assert creep['message_count'] >= seen - 200
    r = sdbm(env, 'bag', 'info', str(bag))
    assert r.returncode == 0


FULL_RATE_PUB = r"""
import sys, time, rclpy
from rclpy.node import Node
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import String
from sdbm_ros.nodes.base import GRAPH_QOS, set_stamp
n_sdbm, seconds = int(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = Node("full_rate_publisher")
topics = [("vehicle/velocity", TwistStamped), ("wheel/velocity", TwistStamped), ("wheel/creep",
Vector3Stamped),
          ("driver/torque_demand", WrenchStamped), ("drive/torque_ref", WrenchStamped),
          ("brake/torque_ref", WrenchStamped),
          ("drive/torque", WrenchStamped), ("brake/torque", WrenchStamped), ("controller/mode",
          String),
          ("driver/status", String)]
pubs = [(node.create_publisher(cls, f"/sdbm{i}/{t}", GRAPH_QOS), cls) for i in range(1, n_sdbm + 1)
for t, cls in topics]
t0 = time.time()
# wait for the recorder on every topic
while any(p.get_subscription_count() == 0 for p, _ in pubs):
    rclpy.spin_once(node, timeout_sec=0.05)
    if time.time() - t0 > 30:
        sys.exit("recorder never subscribed")
msgs = [cls() for _, cls in pubs]
sent = [0]
def tick():
    ns = node.get_clock().now().nanoseconds
    for (p, cls), m in zip(pubs, msgs):
        if cls is String:
            m.data = "running"
        else:
            set_stamp(m, ns)
        p.publish(m)
    sent[0] += 1
node.create_timer(0.005, tick)
from rclpy.experimental import EventsExecutor
ex = EventsExecutor(); ex.add_node(node)
t1 = time.time()
while time.time() - t1 < seconds:
    ex.spin_once(timeout_sec=0.05)
time.sleep(1.0)  # let the recorder take the last samples
print(sent[0], len(pubs), flush=True)
"""


@pytest.mark.walltime
@pytest.mark.parametrize('n_sdbm', [3])
def test_recorder_keeps_up_with_the_full_rate_of_several_sdbms(tmp_path, domain_id, n_sdbm):
    env = env_for(domain_id, tmp_path)
    bag = tmp_path / 'full'
    rec = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'sdbm_ros.nodes',
            'recorder',
            '--ros-args',
            '-p',
            f'output:={bag}',
            '-p',
            'regex:=^/sdbm',
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        pub = subprocess.run(
            [sys.executable, '-c', FULL_RATE_PUB, str(n_sdbm), '5.0'],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert pub.returncode == 0, pub.stderr
        ticks, n_topics = map(int, pub.stdout.split())
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=60)
    assert rec.returncode == 0, out
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']
    }
    assert len(counts) == n_topics == 10 * n_sdbm
    assert ticks > 800  # ~200 Hz for 5 s
    assert all(c == ticks for c in counts.values()), {
        k: v for k, v in counts.items() if v != ticks
    }


@pytest.mark.walltime
def test_sigint_stops_a_loaded_multi_sdbm_launch_quickly_with_the_bag_complete(
    tmp_path, domain_id
):
    """Issue #8, goal 5: Ctrl-C under full load; every process gone, the bag complete."""
    bag = tmp_path / 'busy'
    p = launch(
        ['--sdbms', '3', '--scenario', 'low_adhesion_stop', '--wall-time', '--record', str(bag)],
        domain_id,
        tmp_path,
    )
    # until the run has recorded a few seconds (start-up of 16 processes on 2 cores takes 10-25 s,
    # issue #19: a fixed 12 s wait found an empty bag once)
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline and p.poll() is None:
        files = list(bag.glob('*.mcap'))
        if files and files[0].stat().st_size > 3_000_000:
            break
        time.sleep(0.5)
    kids = [int(d.name) for d in Path('/proc').iterdir() if d.name.isdigit() and _ppid(d) == p.pid]
    if len(kids) != 16:  # say why: the launcher's own output
        p.kill()
        assert len(kids) == 16, p.communicate(timeout=30)[0][-3000:]  # 15 nodes and the recorder
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    dt = time.monotonic() - t0
    assert p.returncode == 130, out
    assert dt < 5.0, dt
    assert not [
        k for k in kids if Path(f'/proc/{k}').exists() and _ppid(Path(f'/proc/{k}')) is not None
    ]
    r = sdbm(env_for(domain_id, tmp_path), 'bag', 'info', str(bag), '--json')
    assert r.returncode == 0 and 'warning' not in r.stderr
    assert (
        json.loads(r.stdout)['messages'] > 5000
    )  # several seconds of 30 topics at 200 Hz (how many: the load)


def _ppid(d: Path):
    try:
        st = (d / 'stat').read_text().split()
        return None if st[2] == 'Z' else int(st[3])
    except (OSError, IndexError):
        return None


# (from test_failsafe.py: these run in simulated time, so they need no quiet machine)
def _launched_and_checked(args, tmp_path, domain_id, sdbm_cmd, bag):
    """Launch a recorded run that must end well, then `sdbm bag check` its bag."""
    p = launch([*args, '--record', str(bag), '--composed'], domain_id, tmp_path,
               start_delay=0.0)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0, out
    return subprocess.run([sdbm_cmd, 'bag', 'check', str(bag)],
                          env=env_for(domain_id, tmp_path), capture_output=True, text=True,
                          timeout=120)


def test_a_run_cut_off_before_its_scenario_ended_fails_the_check(tmp_path, domain_id, sdbm_cmd):
    """Finding 10: a fig6 run cut off at 4.5 s, before its braking phase, used to pass."""
    r = _launched_and_checked(['--scenario', 'fig6', '--duration', '4.5'], tmp_path, domain_id,
                              sdbm_cmd, tmp_path / 'cut')
    assert r.returncode == 1 and "[FAIL] the run reached its scenario's end" in r.stdout, r.stdout


@pytest.mark.long
def test_the_shipped_low_adhesion_stop_passes_the_shipped_check(tmp_path, domain_id, sdbm_cmd):
    """Finding 11: 98 s of adhesion-limited braking is not a brake release."""
    r = _launched_and_checked(['--scenario', 'low_adhesion_stop', '--real-time-factor', '5'],
                              tmp_path, domain_id, sdbm_cmd, tmp_path / 'low')
    assert r.returncode == 0, r.stdout + r.stderr
    assert '[PASS] longest brake release' in r.stdout
