"""The Fast DDS profile the package's processes start with (sdbm_ros/nodes/middleware.py)."""

import os
import subprocess
import sys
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
