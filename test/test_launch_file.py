"""launch/sdbm.launch.py for ROS users: checked where launch_ros imports."""

import importlib.util

from conftest import REPO
import pytest


def test_launch_file_builds_the_graph():
    pytest.importorskip(
        'launch_ros',
        reason='launch_ros is not installable from PyPI on this machine; '
        'the same graph is tested through `sdbm launch`',
    )
    from launch import LaunchContext

    spec = importlib.util.spec_from_file_location(
        'sdbm_launch', REPO / 'launch' / 'sdbm.launch.py'
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    ctx = LaunchContext()
    for a in ld.entities[:-1]:
        a.visit(ctx)
    ctx.launch_configurations.update({'sdbms': '2'})
    nodes = ld.entities[-1].execute(ctx)
    assert len(nodes) == 10


def test_launch_file_is_valid_python():
    compile((REPO / 'launch' / 'sdbm.launch.py').read_text(), 'sdbm.launch.py', 'exec')
