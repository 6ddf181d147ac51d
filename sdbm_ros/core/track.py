"""
Rail conditions along the line: a track of segments, each with its Polach creep-force set.

The paper studies one wheel on one creep-force curve and ends with the question of
"the parameter value changes of the creep force curve during driving or braking with
respect to altering rail conditions over the track length".  A track file (YAML, the
scenarios' conventions) gives them against position::

    name: sudden_drop
    segments:                      # each from its position [m] to the next one's
      - {from: 0.0, condition: dry}
      - {from: 150.0, condition: leaves}                  # sudden change
      - {from: 400.0, condition: wet, transition: 50.0}   # gradual: blended over 50 m

A condition is a named set (``dry``, ``wet``, ``leaves``, ``oil``, the paper's ``fig5``
to ``fig7``: :data:`sdbm_ros.core.creep.NAMED_SETS`) or explicit parameters
``{mu0: .., A: .., B: .., KA: .., KS: ..}``.  In a ``transition`` the parameters move
linearly from the previous segment's to the new one's.  Positions before the first
segment have its condition.

Not modelled here yet (issue #10): the gradient, and rail conditioning (wheels that
slide over a contaminated patch clean it for the wheels behind).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Mapping

from .config import load_yaml, number_field, package_share, shipped_or_file
from .creep import NAMED_SETS, PolachParams
from .errors import ConfigError

_FIELDS = ('mu0', 'A', 'B', 'KA', 'KS')


@dataclass(frozen=True)
class Segment:
    """One stretch of rail: from ``start_m`` to the next segment's start."""

    start_m: float
    creep: PolachParams
    condition: str  # the name, or 'explicit'
    transition_m: float = 0.0  # blended from the previous segment over this length


@dataclass(frozen=True)
class Track:
    """Rail conditions against position along the line [m]."""

    name: str
    segments: tuple[Segment, ...]
    source: str = ''

    def creep_at(self, x: float) -> PolachParams:
        """Return the creep-force set at position ``x`` [m] (blended inside a transition)."""
        segs = self.segments
        i = 0
        for j, s in enumerate(segs):
            if s.start_m <= x:
                i = j
            else:
                break
        seg = segs[i]
        if i == 0 or seg.transition_m <= 0.0 or x >= seg.start_m + seg.transition_m:
            return seg.creep
        w = (x - seg.start_m) / seg.transition_m
        a, b = segs[i - 1].creep, seg.creep
        return PolachParams(**{f: (1.0 - w) * getattr(a, f) + w * getattr(b, f) for f in _FIELDS})

    def condition_at(self, x: float) -> str:
        """Return the name of the condition at ``x`` (the segment's, transitions included)."""
        name = self.segments[0].condition
        for s in self.segments:
            if s.start_m <= x:
                name = s.condition
        return name

    def drops(self, rel: float = 0.2) -> list[tuple[float, float, float]]:
        """
        Return the sudden drops of adhesion: (position [m], mu0 before, mu0 after).

        A drop is a segment start without transition where mu0 falls by more than ``rel``.
        """
        out = []
        for a, b in zip(self.segments[:-1], self.segments[1:]):
            if b.transition_m <= 0.0 and b.creep.mu0 < (1.0 - rel) * a.creep.mu0:
                out.append((b.start_m, a.creep.mu0, b.creep.mu0))
        return out


def _condition(value, where: str) -> tuple[PolachParams, str]:
    if isinstance(value, str):
        if value not in NAMED_SETS:
            raise ConfigError(f'{where}: unknown condition {value!r}; known: {sorted(NAMED_SETS)}')
        return NAMED_SETS[value], value
    if isinstance(value, Mapping):
        return PolachParams.from_mapping(value, where=where), 'explicit'
    raise ConfigError(f'{where}: expected a condition name or {{mu0: .., A: .., B: ..}}')


def track_from_mapping(data, *, where: str) -> Track:
    """Build a :class:`Track` from a YAML mapping; every error names the file and field."""
    if not isinstance(data, Mapping):
        raise ConfigError(f'{where}: expected a track mapping (name, segments)')
    unknown = set(data) - {'name', 'segments'}
    if unknown:
        raise ConfigError(f'{where}: unknown field(s) {sorted(unknown)}')
    segs_in = data.get('segments')
    if not isinstance(segs_in, list) or not segs_in:
        raise ConfigError(
            f'{where}.segments: expected a non-empty list of {{from: .., condition: ..}}'
        )
    segs: list[Segment] = []
    for i, s in enumerate(segs_in):
        w = f'{where}.segments[{i}]'
        if not isinstance(s, Mapping):
            raise ConfigError(f'{w}: expected a mapping {{from: .., condition: ..}}')
        bad = set(s) - {'from', 'condition', 'transition'}
        if bad:
            raise ConfigError(f'{w}: unknown field(s) {sorted(bad)}')
        if 'condition' not in s:
            raise ConfigError(f"{w}: missing field 'condition'")
        cp, name = _condition(s['condition'], f'{w}.condition')
        seg = Segment(
            start_m=number_field(s, 'from', w),
            creep=cp,
            condition=name,
            transition_m=number_field(s, 'transition', w, default=0.0, lo=0.0),
        )
        if segs and seg.start_m <= segs[-1].start_m:
            raise ConfigError(
                f'{w}.from: positions must increase, {seg.start_m} <= {segs[-1].start_m}'
            )
        segs.append(seg)
    return Track(name=str(data.get('name', Path(where).stem)), segments=tuple(segs))


def track_dir() -> Path:
    """Return the folder of the shipped tracks (``config/tracks``)."""
    return package_share() / 'config' / 'tracks'


def shipped_tracks() -> list[str]:
    """Return the names of the shipped tracks."""
    return sorted(p.stem for p in track_dir().glob('*.yaml'))


def load_track(spec: str | os.PathLike) -> Track:
    """Load a shipped track by name (``sudden_drop``) or any track file."""
    p = shipped_or_file(spec, 'tracks', 'track')
    t = track_from_mapping(load_yaml(p), where=str(p))
    return dataclasses.replace(t, source=str(p.resolve()))
