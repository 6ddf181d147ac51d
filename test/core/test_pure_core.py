"""The core imports no ROS module (checked in a fresh interpreter)."""

import pkgutil
import subprocess
import sys

import sdbm_ros.core


def test_core_imports_no_ros():
    mods = [f'sdbm_ros.core.{m.name}' for m in pkgutil.iter_modules(sdbm_ros.core.__path__)]
    assert len(mods) >= 5
    code = (
        'import sys\n'
        + ''.join(f'import {m}\n' for m in mods)
        + "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'std_msgs', 'geometry_msgs', 'rosgraph_msgs', 'rcl_interfaces', "
        "'builtin_interfaces')]\n"
        'print(bad); sys.exit(1 if bad else 0)\n'
    )
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_docs_parameters_md_is_generated_from_the_table():
    from pathlib import Path

    from sdbm_ros.core.param_specs import markdown

    doc = Path(__file__).resolve().parents[2] / 'docs' / 'parameters.md'
    assert doc.read_text() == markdown(), (
        'regenerate: python -c "from sdbm_ros.core.param_specs import '
        "markdown; open('docs/parameters.md','w').write(markdown())\""
    )
