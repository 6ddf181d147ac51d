"""Errors of the bag tools; each message says what is wrong with which file."""

from ..core.errors import SdbmError


class BagError(SdbmError):
    """A bag cannot be written, read or repaired (the message says why)."""
