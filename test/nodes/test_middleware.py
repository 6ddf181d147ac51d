"""The Fast DDS profile the package's processes start with (sdbm_ros/nodes/middleware.py)."""

import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from sdbm_ros.nodes.middleware import PROFILE_VAR, use_package_dds_profile

NODE = (
    'import rclpy\n'
    'rclpy.init()\n'
    'n = rclpy.create_node("profile_probe")\n'
    'print("participant up", flush=True)\n'
    'n.destroy_node()\n'
    'rclpy.shutdown()\n'
)


def test_the_profile_is_set_only_where_the_user_chose_none_and_only_for_fast_dds(tmp_path):
    env = {}
    path = use_package_dds_profile(env)
    assert path and env[PROFILE_VAR] == path and os.path.isfile(path)
    props = {
        p.findtext('{*}name'): p.findtext('{*}value')
        for p in ET.parse(path).getroot().iter('{http://www.eprosima.com}property')
    }
    assert props == {'fastdds.type_propagation': 'disabled'}
    own = {PROFILE_VAR: str(tmp_path / 'mine.xml')}
    assert use_package_dds_profile(own) is None
    assert own == {PROFILE_VAR: str(tmp_path / 'mine.xml')}
    cyclone = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert use_package_dds_profile(cyclone) is None and PROFILE_VAR not in cyclone
    assert use_package_dds_profile({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'})


def _participant(profile, domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp_path / 'log'))
    env[PROFILE_VAR] = str(profile)
    return subprocess.run(
        [sys.executable, '-c', NODE], env=env, capture_output=True, text=True, timeout=60
    )


@pytest.mark.parametrize('value, starts', [('disabled', True), ('not_a_mode', False)])
def test_fast_dds_reads_the_profile_and_applies_its_property(tmp_path, domain_id, value, starts):
    """A participant starts with the shipped profile; with its value spoilt it does not start."""
    shipped = use_package_dds_profile({})
    text = open(shipped).read()
    assert '<value>disabled</value>' in text
    profile = tmp_path / 'profile.xml'
    profile.write_text(text.replace('<value>disabled</value>', f'<value>{value}</value>'))
    r = _participant(profile, domain_id, tmp_path)
    assert ('participant up' in r.stdout) is starts, r.stdout + r.stderr


def test_discovery_on_this_machine_gets_the_loopback_profile_static_peers_the_plain_one():
    from sdbm_ros.core.config import config_path

    base, local = (str(config_path(n)) for n in ('fastdds.xml', 'fastdds_localhost.xml'))
    assert use_package_dds_profile({}) == base  # a range of the user's (unset: rmw's default)
    assert use_package_dds_profile({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}) == base
    assert use_package_dds_profile({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}) == local
    peers = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '10.0.0.2'}
    assert use_package_dds_profile(dict(peers)) == base
    # a child inherits its parent's choice of the package's profiles and chooses again
    assert use_package_dds_profile({**peers, PROFILE_VAR: local}) == base
    local_env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', PROFILE_VAR: base}
    assert use_package_dds_profile(local_env) == local

    def parts(path):
        root = ET.parse(path).getroot()
        props = {
            p.findtext('{*}name'): p.findtext('{*}value')
            for p in root.iter('{http://www.eprosima.com}property')
        }
        locs = [a.text for a in root.iter('{http://www.eprosima.com}address')]
        writers = {
            w.get('profile_name'): w.findtext('{*}times/{*}heartbeat_period/{*}nanosec')
            for w in root.iter('{http://www.eprosima.com}data_writer')
        }
        return props, locs, writers

    # one fact in one place: the loopback profile is the plain one and the data locator
    assert parts(local) == (parts(base)[0], ['127.0.0.1'], parts(base)[2])
    assert parts(base)[1] == []
    # the final report's acknowledgement comes on a heartbeat: 50 ms, not Fast DDS's 3 s
    assert parts(base)[2] == {'/diagnostics': '50000000'}


def _shm_ports(domain_id):
    # Fast DDS names a participant's shared-memory port after its RTPS unicast port
    # (7400 + 250 domain + 10 + 2 participant, metatraffic; + 1, user data)
    lo = 7400 + 250 * domain_id
    out = set()
    for f in os.listdir('/dev/shm'):
        if f.startswith('fastdds_port') and f[12:].isdigit() and lo <= int(f[12:]) < lo + 250:
            out.add(int(f[12:]))
    return out


@pytest.mark.parametrize(
    'profile, opens_shm', [('fastdds_localhost.xml', False), ('fastdds.xml', True)]
)
def test_with_the_loopback_profile_a_participant_opens_no_shared_memory_port(
    tmp_path, domain_id, profile, opens_shm
):
    """
    Issue #21: a peer killed holding its port's mutex stalls every writer to it for 1 s.

    With the loopback profile there is no such port; with the plain one there is (so the look
    can fail).
    """
    from sdbm_ros.core.config import config_path

    env = dict(
        os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp_path / 'log'),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
    )
    env[PROFILE_VAR] = str(config_path(profile))
    env.pop('ROS_STATIC_PEERS', None)
    code = NODE.replace(
        'print("participant up", flush=True)\n',
        'print("participant up", flush=True)\nimport sys; sys.stdin.readline()\n',
    )
    before = _shm_ports(domain_id)
    p = subprocess.Popen(
        [sys.executable, '-c', code], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == 'participant up'
        opened = _shm_ports(domain_id) - before
        assert bool(opened) is opens_shm, opened
    finally:
        p.communicate('\n', timeout=30)


def test_a_report_on_diagnostics_is_acknowledged_within_a_fraction_of_a_second(
    tmp_path, domain_id
):
    """
    A node's final report waits for every reader's acknowledgement (nodes/base.final_acked).

    With Fast DDS's 3 s heartbeat it came after 0.4-0.7 s or not within 2 s, and every
    shutdown waited its whole second; the package's profile heartbeats /diagnostics every 50 ms.
    """
    import rclpy
    from rclpy.duration import Duration
    from diagnostic_msgs.msg import DiagnosticArray
    from sdbm_ros.nodes.base import DIAG_QOS

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp_path / 'log'))
    sub = (
        'import rclpy, sys\n'
        'from diagnostic_msgs.msg import DiagnosticArray\n'
        'from sdbm_ros.nodes.base import DIAG_QOS\n'
        'rclpy.init()\n'
        'n = rclpy.create_node("diag_reader")\n'
        'n.create_subscription(DiagnosticArray, "/diagnostics", lambda m: None, DIAG_QOS)\n'
        'print("up", flush=True)\n'
        'rclpy.spin(n)\n'
    )
    reader = subprocess.Popen(
        [sys.executable, '-c', sub], env=env, stdout=subprocess.PIPE, text=True
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        assert reader.stdout.readline().strip() == 'up'
        node = rclpy.create_node('diag_writer', context=ctx)
        pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAG_QOS)
        t0 = time.monotonic()
        while pub.get_subscription_count() < 1:
            assert time.monotonic() - t0 < 20, 'the reader was not discovered'
            time.sleep(0.05)
        waits = []
        for _ in range(4):
            pub.publish(DiagnosticArray())
            t1 = time.monotonic()
            assert pub.wait_for_all_acked(Duration(seconds=1.0))
            waits.append(time.monotonic() - t1)
            time.sleep(0.3)
        assert max(waits) < 0.3, waits
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        # the reader is a bare rclpy script, not a package node with its shutdown watchdog: on
        # SIGTERM its middleware clean-up hung past 10 s once in CI (2026-12-22, every assertion
        # above passed), as the package's nodes' clean-up can (test_failsafe's watchdog test);
        # its shutdown is not this test's claim, so it is killed
        reader.kill()
        reader.wait(timeout=10)
