"""
YAML loading of creep-force sets and other core configuration.

Pure Python + PyYAML; every error names the file and the field.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import sys
from typing import Any, Mapping

import yaml

from .creep import NAMED_SETS, PolachParams
from .errors import ConfigError


def package_share() -> Path:
    """
    Directory holding ``config/`` (and ``launch/``) of the installed or source package.

    Order: the ament index (a colcon install), ``<prefix>/share/sdbm_ros`` of
    this interpreter (a pip install), then the source tree (editable install).
    """
    try:  # a ROS install; the import is not rclpy and raises in a plain venv
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory('sdbm_ros'))
        if (p / 'config').is_dir():
            return p
    except Exception:  # noqa: BLE001 - any failure means "not an ament install"
        pass
    p = Path(sys.prefix) / 'share' / 'sdbm_ros'
    if (p / 'config').is_dir():
        return p
    return Path(__file__).resolve().parents[2]


def config_path(name: str) -> Path:
    """Path of a shipped file under ``config/`` (e.g. ``'creep_sets.yaml'``)."""
    p = package_share() / 'config' / name
    if not p.exists():
        raise ConfigError(f'shipped config file {name!r} not found (looked in {p.parent})')
    return p


#: configuration files larger than this are refused before parsing [bytes]
MAX_YAML_BYTES = 1 << 20


class _Loader(yaml.SafeLoader):
    """
    PyYAML's safe loader, reading numbers as rcl's (YAML 1.2) parser does, without aliases.

    * ``5.0e6`` and ``1e3`` are floats (YAML 1.1 wants ``5.0e+6``), so a file
      means the same to the nodes and to the offline tools.
    * Anchors and aliases are refused: no configuration needs them, and
      nested aliases expand exponentially (a "YAML bomb").
    """

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            ev = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, 'aliases (*name) are not allowed in sdbm_ros files', ev.start_mark
            )
        return super().compose_node(parent, index)


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    __import__('re').compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'),
)


def load_yaml(path: str | os.PathLike) -> Any:
    """
    Read a YAML file; every failure is a ConfigError naming the file.

    (missing, too big, not UTF-8, syntax).
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise ConfigError(f'{p}: is a directory, not a YAML file')
        size = p.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(
                f'{p}: {size} bytes is larger than the {MAX_YAML_BYTES} bytes a config file may '
                'have'
            )
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f'{p}: cannot read: {exc.strerror}') from None
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ConfigError(f'{p}: not UTF-8 text (byte {exc.start})') from None
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{p}: not valid YAML: {" ".join(str(exc).split())}') from None


def creep_sets_from_yaml(path: str | os.PathLike) -> dict[str, PolachParams]:
    """
    Creep-force sets from a YAML file.

    Accepted forms: a single set (``{mu0: .., A: .., B: ..}``, named after the
    file), a scenario-like file with a ``creep:`` section, or a mapping of
    names to sets.
    """
    p = Path(path)
    data = load_yaml(p)
    if not isinstance(data, Mapping) or not data:
        raise ConfigError(f'{p}: expected a mapping of creep parameters or of named sets')
    if 'mu0' in data:
        return {p.stem: PolachParams.from_mapping(data, where=str(p))}
    if 'creep' in data:
        return {
            str(data.get('name', p.stem)): PolachParams.from_mapping(
                data['creep'], where=f'{p}: creep'
            )
        }
    return {str(k): PolachParams.from_mapping(v, where=f'{p}: {k}') for k, v in data.items()}


def resolve_creep(spec: str) -> dict[str, PolachParams]:
    """Return a set name (``fig6``) or a YAML file path -> {name: params}."""
    if spec in NAMED_SETS:
        return {spec: NAMED_SETS[spec]}
    if os.path.exists(spec) or spec.endswith(('.yaml', '.yml')):
        return creep_sets_from_yaml(spec)
    raise ConfigError(
        f'{spec!r} is neither a creep set ({", ".join(sorted(NAMED_SETS))}) nor a YAML file'
    )


def number_field(
    d: Mapping, key: str, where: str, *, default=None, lo=None, hi=None, positive=False
) -> float:
    """Return field ``key`` of a YAML mapping as a finite float; errors name ``where.key``."""
    if key not in d:
        if default is None:
            raise ConfigError(f'{where}: missing field {key!r}')
        return default
    val = d[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise ConfigError(f'{where}.{key}: expected a number, got {val!r}')
    if positive and not val > 0:
        raise ConfigError(f'{where}.{key}: must be > 0, got {val}')
    if lo is not None and val < lo:
        raise ConfigError(f'{where}.{key}: must be >= {lo}, got {val}')
    if hi is not None and val > hi:
        raise ConfigError(f'{where}.{key}: must be <= {hi}, got {val}')
    return float(val)


def shipped_or_file(spec: str | os.PathLike, folder: str, kind: str) -> Path:
    """
    Return the file of a shipped ``kind`` by name (``config/<folder>/<name>.yaml``) or a file.

    A name is a shipped one unless it looks like a path or is a file, so a folder named like
    it in the working directory does not shadow it.
    """
    p = Path(spec)
    if p.suffix in ('.yaml', '.yml') or os.sep in str(spec) or p.is_file():
        return p
    d = package_share() / 'config' / folder
    p = d / f'{spec}.yaml'
    if not p.exists():
        import difflib

        names = sorted(x.stem for x in d.glob('*.yaml'))
        near = difflib.get_close_matches(str(spec), names, n=1)
        hint = f' (did you mean {near[0]!r}?)' if near else ''
        raise ConfigError(
            f'unknown {kind} {str(spec)!r}{hint}; shipped: {", ".join(names)}, or give a file '
            '(`sdbm scenarios` lists them)'
        )
    return p


def shipped(folder: str) -> list[Path]:
    """Return the shipped files of ``config/<folder>`` (scenarios, tracks), sorted by name."""
    return sorted((package_share() / 'config' / folder).glob('*.yaml'))
