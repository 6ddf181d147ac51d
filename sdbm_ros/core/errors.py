"""Exceptions of sdbm_ros.  Every message says what was expected and where."""


class SdbmError(Exception):
    """Base class of the package's errors."""


class ConfigError(SdbmError, ValueError):
    """A parameter set, scenario or criteria file is invalid (names the field)."""
