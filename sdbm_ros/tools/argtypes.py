"""
Numbers from the command line: finite, in range, with the unit in the refusal.

Every numeric option of the ``sdbm`` command takes its ``type=`` from here, so a ``nan``,
an ``inf`` or a value out of range is refused by argparse in one line, naming the option
(exit 2), before anything runs.
"""

from __future__ import annotations

import argparse
import math

from ..core.vehicle import TORQUE_LIMIT


def _bounds(lo, hi, lo_open: bool, unit: str) -> str:
    u = f' {unit}' if unit else ''
    parts = []
    if lo is not None:
        parts.append(f'{">" if lo_open else ">="} {lo:g}{u}')
    if hi is not None:
        parts.append(f'<= {hi:g}{u}')
    return ' and '.join(parts)


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           unit: str = ''):
    """Return the parser of a float option: finite, >= lo (> lo if lo_open) and <= hi."""

    def parse(text: str) -> float:
        want = _bounds(lo, hi, lo_open, unit)
        what = f'a finite number {want}' if want else 'a finite number'
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be {what}, got {text!r}') from None
        ok = math.isfinite(x)
        ok = ok and (lo is None or (x > lo if lo_open else x >= lo))
        ok = ok and (hi is None or x <= hi)
        if not ok:
            raise argparse.ArgumentTypeError(f'must be {what}, got {text!r}')
        return x

    parse.__name__ = 'number'  # argparse names the type in its own messages
    return parse


def count(lo: int = 1, hi: int | None = None):
    """Return the parser of an int option in [lo, hi]."""

    def parse(text: str) -> int:
        want = f'an integer >= {lo}' + (f' and <= {hi}' if hi is not None else '')
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be {want}, got {text!r}') from None
        if n < lo or (hi is not None and n > hi):
            raise argparse.ArgumentTypeError(f'must be {want}, got {text!r}')
        return n

    parse.__name__ = 'count'
    return parse


# what the options mean physically, one place
SPEED = number(0.0, 200.0, unit='m/s')  # a vehicle speed; 200 m/s = 720 km/h
TORQUE = number(0.0, TORQUE_LIMIT, lo_open=True, unit='N m')  # the integrator refuses more
SECONDS = number(0.0, None, lo_open=True, unit='s')
