"""The linters a ROS 2 package carries: ament_flake8, ament_pep257 (ament's rules); mypy."""

from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PATHS = ['sdbm_ros', 'test', 'bench', 'launch', 'setup.py']


@pytest.mark.linter
def test_flake8():
    """Apply ament's flake8 configuration: 99 columns, single quotes, google import order."""
    from ament_flake8.main import main_with_errors

    rc, errors = main_with_errors(argv=[str(REPO / p) for p in PATHS])
    assert rc == 0, f'{len(errors)} flake8 errors:\n' + '\n'.join(errors[:30])


@pytest.mark.linter
def test_pep257():
    """Check the docstrings with ament's pep257 rules."""
    from ament_pep257.main import main

    rc = main(argv=[str(REPO / p) for p in PATHS if not p.endswith('.py')])
    assert rc == 0, 'pep257 errors: see the output above'


@pytest.mark.linter
def test_the_core_type_checks():
    """Type-check the pure core (no ROS import there, so mypy needs no stubs of rclpy)."""
    r = subprocess.run(
        [sys.executable, '-m', 'mypy', '--ignore-missing-imports', '--no-error-summary',
         str(REPO / 'sdbm_ros' / 'core')],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]


def test_the_public_core_api_has_docstrings():
    """Document every public class, function and method of sdbm_ros/core (pep257 does not ask)."""
    import ast

    missing = []
    for f in sorted((REPO / 'sdbm_ros' / 'core').glob('*.py')):
        tree = ast.parse(f.read_text())
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith('_'):
                if not ast.get_docstring(node):
                    missing.append(f'{f.name}: {node.name}')
                if isinstance(node, ast.ClassDef):
                    for m in node.body:
                        public = isinstance(m, ast.FunctionDef) and not m.name.startswith('_')
                        if public and not ast.get_docstring(m):
                            missing.append(f'{f.name}: {node.name}.{m.name}')
    assert not missing, missing
