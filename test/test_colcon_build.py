"""A ROS user's build: colcon build of this ament_python package into a temporary workspace."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from conftest import REPO
import pytest

colcon = Path(sys.executable).parent / 'colcon'


@pytest.mark.skipif(not colcon.exists(), reason='colcon is not installed in this environment')
def test_colcon_build_installs_executables_into_lib_sdbm_ros(tmp_path):
    pytest.importorskip('colcon_ros', reason='colcon-ros (ament_python support) is not installed')
    ws = tmp_path / 'ws'
    src = ws / 'src' / 'sdbm_ros'
    shutil.copytree(
        REPO,
        src,
        ignore=shutil.ignore_patterns(
            '.venv',
            '.git',
            'out',
            'build',
            'install',
            'log',
            '*.egg-info',
            '__pycache__',
            '.pytest_cache',
        ),
    )
    env = dict(os.environ, COLCON_HOME=str(tmp_path / 'colcon_home'))
    res = subprocess.run(
        [str(colcon), 'build'], cwd=ws, env=env, capture_output=True, text=True, timeout=600
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    lib = ws / 'install' / 'sdbm_ros' / 'lib' / 'sdbm_ros'
    assert (lib / 'sdbm').exists(), (
        sorted(p.name for p in lib.iterdir()) if lib.exists() else 'no lib/sdbm_ros'
    )
    share = ws / 'install' / 'sdbm_ros' / 'share' / 'sdbm_ros'
    assert (share / 'package.xml').exists()
    assert (share / 'config' / 'creep_sets.yaml').exists()
    # every shipped config the package loads by name: scenarios and the tracks they name
    for sub in ('scenarios', 'tracks'):
        shipped = {p.name for p in (REPO / 'config' / sub).glob('*.yaml')}
        assert shipped and shipped <= {p.name for p in (share / 'config' / sub).glob('*.yaml')}
    assert (
        ws
        / 'install'
        / 'sdbm_ros'
        / 'share'
        / 'ament_index'
        / 'resource_index'
        / 'packages'
        / 'sdbm_ros'
    ).exists()
    from sdbm_ros.nodes import EXECUTABLES

    for name in EXECUTABLES:
        assert (lib / name).exists(), f'executable {name} missing from lib/sdbm_ros'


def test_the_package_metadata_agrees_everywhere():
    """Say one version, maintainer and licence in package.xml, setup.py, CHANGELOG.rst, LICENSE."""
    import re
    import xml.etree.ElementTree as ET

    pkg = ET.parse(REPO / 'package.xml').getroot()
    setup = (REPO / 'setup.py').read_text()
    version = pkg.findtext('version')
    assert f"version='{version}'" in setup
    log = (REPO / 'CHANGELOG.rst').read_text()
    first = re.search(r'^(\d+\.\d+\.\d+) \(\d{4}-\d\d-\d\d\)$', log, re.M)
    assert first and first.group(1) == version, 'CHANGELOG.rst: the newest entry is not it'
    m = pkg.find('maintainer')
    assert f"maintainer='{m.text}'" in setup and f"maintainer_email='{m.get('email')}'" in setup
    assert 'example.org' not in m.get('email')
    assert pkg.findtext('license') == 'Apache-2.0'
    assert 'Apache License' in (REPO / 'LICENSE').read_text() and "license='Apache-2.0'" in setup
    r = subprocess.run([str(Path(sys.executable).parent / 'sdbm'), '--version'],
                       capture_output=True, text=True, timeout=30)
    assert r.stdout.split()[:2] == ['sdbm_ros', version]
