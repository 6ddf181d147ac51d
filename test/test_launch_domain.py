"""The launcher's empty-domain probe (no discovery wait when no participant runs here)."""

import socket

from sdbm_ros.tools.launch import domain_is_empty_here


#: domains of this module's own, each test one: the tests' graphs use domains 100-229, and
#: these lie outside the kernel's ephemeral ports (32768-60999), which any program's socket
#: may hold by chance
PORTS_IN_USE_DOMAIN, COUNT_DOMAIN, LIVE_CHECK_DOMAIN = 230, 231, 99


def _bind(domain, index, user=True):
    """Hold the ports of participant ``index``: metatraffic and (if ``user``) user unicast."""
    socks = []
    for port in (0, 1) if user else (0,):
        sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sk.bind(('127.0.0.1', 7400 + 250 * domain + 10 + 2 * index + port))
        socks.append(sk)
    return socks


def test_a_participant_port_in_use_makes_the_domain_not_empty(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = PORTS_IN_USE_DOMAIN
    assert domain_is_empty_here(domain)
    # a participant of index 5: the unicast ports 7400 + 250 d + 10 + 2 * 5 and one above
    socks = _bind(domain, 5)
    try:
        assert not domain_is_empty_here(domain)
    finally:
        for sk in socks:
            sk.close()
    assert domain_is_empty_here(domain)
    # one port alone is another program's socket (an ephemeral port), not a participant
    socks = _bind(domain, 5, user=False)
    try:
        assert domain_is_empty_here(domain)
    finally:
        for sk in socks:
            sk.close()


def test_beyond_this_machine_the_launcher_always_waits(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    assert not domain_is_empty_here(COUNT_DOMAIN)


def test_a_domain_without_well_known_ports_waits(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    assert not domain_is_empty_here(240)  # 7410 + 250 * 240 is past the last port


def test_participants_here_counts_every_bound_participant_port(monkeypatch):
    from sdbm_ros.tools.launch import participants_here

    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = COUNT_DOMAIN
    assert participants_here(domain) == 0
    socks = []
    try:
        for i in (0, 7, 33):  # participant indices 0, 7 and 33
            socks += _bind(domain, i)
        socks += _bind(domain, 50, user=False)  # a lone port: not a participant
        assert participants_here(domain) == 3
    finally:
        for sk in socks:
            sk.close()
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    assert participants_here(domain) is None


def test_the_live_check_stops_waiting_once_it_has_seen_every_participant_here(monkeypatch):
    """A node of another namespace on the domain: no 3.5 s wait, and no refusal."""
    import types

    from graph_helpers import Observer
    from sdbm_ros.tools.launch import _Graph, participants_here

    domain = LIVE_CHECK_DOMAIN
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    obs = Observer(['/other'], domain)
    try:
        n = participants_here(domain)
        assert n == 1  # premise: the observer's participant, and nothing else here
        g = _Graph(types.SimpleNamespace())
        try:
            assert g.live_namespaces(['/sdbm1', '/', '/vehicle'], participants=n) == {}
            assert g.why == 'every participant here discovered'
            assert g.participants_seen() == 1
        finally:
            g.close()
    finally:
        obs.close()


def test_topic_echo_ends_at_its_timeout_when_no_message_comes(tmp_path, domain_id):
    """A publisher that sends nothing: one line naming the topic and what matched, exit 2."""
    import subprocess
    import threading
    import time

    from graph_helpers import BIN, env_for
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import String

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['--ros-args', '--disable-rosout-logs'])
    node = Node('silent', context=ctx, enable_rosout=False, start_parameter_services=False)
    node.create_publisher(String, '/silent/state', 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        t0 = time.monotonic()
        r = subprocess.run([str(BIN / 'sdbm'), 'topic', 'echo', '/silent/state', '--once',
                            '--timeout', '4'], capture_output=True, text=True, timeout=60,
                           env=env_for(domain_id, tmp_path))
        took = time.monotonic() - t0
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert r.returncode == 2 and r.stdout == '', (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        'sdbm topic: error: no message on /silent/state within 4 s (1 publisher(s) on the graph'
    ), r.stderr
    assert 4.0 <= took < 4.0 + 8.0, took  # its own timeout, not the caller's (start-up aside)
