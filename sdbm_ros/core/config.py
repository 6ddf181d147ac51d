"""YAML loading of creep-force sets and other core configuration.

Pure Python + PyYAML; every error names the file and the field.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Mapping

import yaml

from .creep import NAMED_SETS, PolachParams
from .errors import ConfigError


def package_share() -> Path:
    """Directory holding ``config/`` (and ``launch/``) of the installed or source package.

    Order: the ament index (a colcon install), ``<prefix>/share/sdbm_ros`` of
    this interpreter (a pip install), then the source tree (editable install).
    """
    try:  # a ROS install; the import is not rclpy and raises in a plain venv
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("sdbm_ros"))
        if (p / "config").is_dir():
            return p
    except Exception:  # noqa: BLE001 - any failure means "not an ament install"
        pass
    p = Path(sys.prefix) / "share" / "sdbm_ros"
    if (p / "config").is_dir():
        return p
    return Path(__file__).resolve().parents[2]


def config_path(name: str) -> Path:
    """Path of a shipped file under ``config/`` (e.g. ``'creep_sets.yaml'``)."""
    p = package_share() / "config" / name
    if not p.exists():
        raise ConfigError(f"shipped config file {name!r} not found (looked in {p.parent})")
    return p


def load_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file; a missing file or a syntax error becomes a ConfigError naming the file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None


def creep_sets_from_yaml(path: str | os.PathLike) -> dict[str, PolachParams]:
    """Creep-force sets from a YAML file.

    Accepted forms: a single set (``{mu0: .., A: .., B: ..}``, named after the
    file), a scenario-like file with a ``creep:`` section, or a mapping of
    names to sets.
    """
    p = Path(path)
    data = load_yaml(p)
    if not isinstance(data, Mapping) or not data:
        raise ConfigError(f"{p}: expected a mapping of creep parameters or of named sets")
    if "mu0" in data:
        return {p.stem: PolachParams.from_mapping(data, where=str(p))}
    if "creep" in data:
        return {str(data.get("name", p.stem)): PolachParams.from_mapping(data["creep"], where=f"{p}: creep")}
    return {str(k): PolachParams.from_mapping(v, where=f"{p}: {k}") for k, v in data.items()}


def resolve_creep(spec: str) -> dict[str, PolachParams]:
    """A set name (``fig6``) or a YAML file path -> {name: params}."""
    if spec in NAMED_SETS:
        return {spec: NAMED_SETS[spec]}
    if os.path.exists(spec) or spec.endswith((".yaml", ".yml")):
        return creep_sets_from_yaml(spec)
    raise ConfigError(f"{spec!r} is neither a creep set ({', '.join(sorted(NAMED_SETS))}) nor a YAML file")
