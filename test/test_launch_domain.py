"""The launcher's empty-domain probe (no discovery wait when no participant runs here)."""

import socket

from sdbm_ros.tools.launch import domain_is_empty_here


def test_a_participant_port_in_use_makes_the_domain_not_empty(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = 231  # ports 65160-65399: the tests' graphs use domains 100-229
    assert domain_is_empty_here(domain)
    # a participant of index 5: the metatraffic unicast port 7400 + 250 d + 10 + 2 * 5
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
        sk.bind(('127.0.0.1', 7400 + 250 * domain + 10 + 2 * 5))
        assert not domain_is_empty_here(domain)
    assert domain_is_empty_here(domain)


def test_beyond_this_machine_the_launcher_always_waits(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    assert not domain_is_empty_here(231)


def test_a_domain_without_well_known_ports_waits(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    assert not domain_is_empty_here(240)  # 7410 + 250 * 240 is past the last port
