"""Exceptions of sdbm_ros.  Every message says what was expected and where."""


class SdbmError(Exception):
    """Base class of the package's errors."""


class ConfigError(SdbmError, ValueError):
    """A parameter set, scenario or criteria file is invalid (names the field)."""


def check_keys(data, *, known, required=(), where: str, what: str = 'field') -> None:
    """Refuse a mapping with unknown or missing keys, naming them and where (ConfigError)."""
    from collections.abc import Mapping

    if not isinstance(data, Mapping):
        raise ConfigError(
            f'{where}: expected a mapping of {what}s {sorted(known)}, got {type(data).__name__}'
        )
    unknown = set(data) - set(known)
    if unknown:
        raise ConfigError(f'{where}: unknown {what}(s) {sorted(unknown)}; known: {sorted(known)}')
    missing = set(required) - set(data)
    if missing:
        raise ConfigError(f'{where}: missing {what}(s) {sorted(missing)}')
