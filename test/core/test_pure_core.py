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


def test_the_core_modules_import_each_other_without_a_circle():
    """Issue #18: no circle among sdbm_ros.core's imports, the lazy ones in functions too."""
    import ast
    from pathlib import Path

    core = Path(__file__).resolve().parents[2] / 'sdbm_ros' / 'core'
    graph = {}
    for f in core.glob('*.py'):
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps.update([node.module.split('.')[0]] if node.module
                            else [a.name for a in node.names])
        graph[f.stem] = deps
    circles = []

    def visit(mod, path):
        for dep in sorted(graph.get(mod, ())):
            if dep in path:
                circles.append(' -> '.join(path[path.index(dep):] + [dep]))
            elif len(path) < len(graph):
                visit(dep, path + [dep])

    for mod in sorted(graph):
        visit(mod, [mod])
    assert not circles, sorted(set(circles))[:5]
