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

A segment may also give its ``gradient`` [per mille, > 0 uphill in the direction of travel;
constant over the segment] and ``conditioning``: wheels that slide over the patch clean it for
the wheels behind (:class:`RailState`)::

      - {from: 150.0, condition: leaves, gradient: -5.0,
         conditioning: {per_pass: 0.3, min_creepage: 0.02, cleans_to: wet}}

Rail conditioning, the model: the rail is cut into cells of ``CELL_M``; each cell of a
conditioning segment keeps the share ``c`` of its contaminant that is left (1 at the start).
Every wheel that crosses the cell with a creepage of at least ``min_creepage`` (sliding, not
rolling) removes the share ``per_pass`` of what is left, c <- c (1 - per_pass), and the cell's
creep-force parameters are c p_contaminated + (1 - c) p_cleans_to (the transitions' linear
blend).  The effect itself, adhesion improving axle after axle as the leading wheels
slide and clean the rail, is reported from low-adhesion braking tests (RSSB research report
T354, "Review of low adhesion research", 2004) and is why EN 15595 tests a WSP on a whole
vehicle; this geometric model and its numbers are ours, illustrative, not fitted to a
measurement.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import functools
import math
import os
from pathlib import Path
from typing import Mapping

import numpy as np

from .config import load_yaml, number_field, package_share, shipped_or_file
from .creep import Creep, NAMED_SETS, PolachParams
from .errors import ConfigError

_FIELDS = ('mu0', 'A', 'B', 'KA', 'KS')


def creep_rows(starts, transitions, creeps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return a track's (or one rail's: one row from -inf) arrays for :func:`creep_at_rows`."""
    return (
        np.array(starts, dtype=float), np.array(transitions, dtype=float),
        np.array([[getattr(c, f) for f in _FIELDS] for c in creeps], dtype=float),
    )


def creep_at_rows(x: float, starts, trans, rows) -> Creep:
    """Return the creep-force set at ``x`` [m] from a track's arrays (:attr:`Track.rows`)."""
    i = 0
    for j in range(len(starts)):
        if starts[j] <= x:
            i = j
        else:
            break
    if i == 0 or trans[i] <= 0.0 or x >= starts[i] + trans[i]:
        return Creep(float(rows[i, 0]), float(rows[i, 1]), float(rows[i, 2]), float(rows[i, 3]),
                     float(rows[i, 4]))
    w = (x - starts[i]) / trans[i]
    a, b = rows[i - 1], rows[i]
    return Creep(
        float((1.0 - w) * a[0] + w * b[0]), float((1.0 - w) * a[1] + w * b[1]),
        float((1.0 - w) * a[2] + w * b[2]), float((1.0 - w) * a[3] + w * b[3]),
        float((1.0 - w) * a[4] + w * b[4]),
    )


@dataclass(frozen=True)
class Segment:
    """One stretch of rail: from ``start_m`` to the next segment's start."""

    start_m: float
    creep: PolachParams
    condition: str  # the name, or 'explicit'
    transition_m: float = 0.0  # blended from the previous segment over this length
    gradient: float = 0.0  # per mille, > 0 uphill in the direction of travel
    conditioning: 'Conditioning | None' = None


@dataclass(frozen=True)
class Conditioning:
    """How sliding wheels clean a segment (see the module docstring)."""

    per_pass: float  # share of the contaminant left that one sliding wheel removes [-]
    min_creepage: float  # |s| from which a wheel counts as sliding [-]
    cleans_to: PolachParams  # the rail's creep-force set once clean


@dataclass(frozen=True)
class Track:
    """Rail conditions against position along the line [m]."""

    name: str
    segments: tuple[Segment, ...]
    source: str = ''

    @functools.cached_property
    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the segments as arrays: starts [m], transitions [m], creep sets (a row each)."""
        return creep_rows(
            [s.start_m for s in self.segments], [s.transition_m for s in self.segments],
            [s.creep for s in self.segments],
        )

    def creep_at(self, x: float) -> PolachParams:
        """Return the creep-force set at position ``x`` [m] (blended inside a transition)."""
        return PolachParams(*creep_at_rows(x, *self.rows))

    def segment_at(self, x: float) -> Segment:
        """Return the segment that holds position ``x`` (the first one before it starts)."""
        seg = self.segments[0]
        for s in self.segments:
            if s.start_m <= x:
                seg = s
            else:
                break
        return seg

    def grade_at(self, x: float) -> float:
        """Return the gradient at ``x`` as rise over run [-] (> 0 uphill)."""
        return self.segment_at(x).gradient * 1e-3

    @property
    def conditions(self) -> bool:
        """Return True if any segment cleans under sliding wheels."""
        return any(s.conditioning is not None for s in self.segments)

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


def _conditioning(value, where: str) -> Conditioning | None:
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ConfigError(f'{where}: expected {{per_pass: .., min_creepage: .., cleans_to: ..}}')
    bad = set(value) - {'per_pass', 'min_creepage', 'cleans_to'}
    if bad:
        raise ConfigError(f'{where}: unknown field(s) {sorted(bad)}')
    clean, _ = _condition(value.get('cleans_to', 'dry'), f'{where}.cleans_to')
    return Conditioning(
        per_pass=number_field(value, 'per_pass', where, default=0.3, lo=0.0, hi=1.0),
        min_creepage=number_field(value, 'min_creepage', where, default=0.02, lo=0.0, hi=1.0),
        cleans_to=clean,
    )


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
        bad = set(s) - {'from', 'condition', 'transition', 'gradient', 'conditioning'}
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
            gradient=number_field(s, 'gradient', w, default=0.0, lo=-60.0, hi=60.0),
            conditioning=_conditioning(s.get('conditioning'), f'{w}.conditioning'),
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


#: cell length of the rail conditioning [m]
CELL_M = 1.0


class RailState:
    """
    The rail as the wheels leave it: a track plus what sliding wheels have cleaned.

    One per simulated vehicle (every wheel runs on it); deterministic, so an offline run and a
    graph run agree.  Without conditioning segments it is the track itself.
    """

    def __init__(self, track: Track):
        self.track = track
        self.left: dict[int, float] = {}  # cell -> share of the contaminant left
        self.cleaning = track.conditions

    def creep_at(self, x: float) -> PolachParams:
        """Return the creep-force set at ``x`` as the wheels have left it."""
        cp = self.track.creep_at(x)
        if not self.cleaning:
            return cp
        seg = self.track.segment_at(x)
        if seg.conditioning is None:
            return cp
        c = self.left.get(math.floor(x / CELL_M), 1.0)
        if c >= 1.0:
            return cp
        clean = seg.conditioning.cleans_to
        return PolachParams(
            **{f: c * getattr(cp, f) + (1.0 - c) * getattr(clean, f) for f in _FIELDS}
        )

    def grade_at(self, x: float) -> float:
        """Return the gradient at ``x`` as rise over run [-]."""
        return self.track.grade_at(x)

    def wheel_passed(self, x0: float, x1: float, s: float) -> None:
        """Clean the cells a wheel left running from ``x0`` to ``x1`` [m] with creepage ``s``."""
        if not self.cleaning or x1 <= x0:
            return
        c0, c1 = math.floor(x0 / CELL_M), math.floor(x1 / CELL_M)
        for cell in range(c0, c1):  # the cells it has left behind in this step
            seg = self.track.segment_at((cell + 0.5) * CELL_M)
            cond = seg.conditioning
            if cond is None or abs(s) < cond.min_creepage:
                continue
            self.left[cell] = self.left.get(cell, 1.0) * (1.0 - cond.per_pass)


#: an ideal stop that has not ended after this long [s] is none: the rail cannot stop the
#: train (a gradient steeper than its adhesion; the train then gains speed)
IDEAL_LIMIT_S = 3600.0


def ideal_stop(
    creep_at,
    grade_at,
    v0: float,
    demand,
    vp,
    *,
    dt: float = 0.01,
    v_stop: float = 0.05,
    offsets=(0.0,),
) -> tuple[float, float]:
    """
    Return (time [s], distance [m]) of the ideal stop from ``v0`` [m/s] (inf, inf: none).

    The ideal a WSP is measured against: the wheel brakes at what the driver demands, but never
    beyond the creep-force peak of the rail under it, everywhere (the n-th part model, eq. 1:
    dv/dt = -g (min(f_peak(v, x), f_dem) + grade)).  A wheel that rolls turns the demand into
    the creep force f_dem = |T_dem| / (R k M g / n) / (1 + (lambda - 1) / k): part of the brake
    torque decelerates the wheel's own rotation (eq. 2 with R domega/dt = dv/dt, eq. 9; with
    the paper's lambda = 1.1 a tenth of it).  ``creep_at(x)`` and
    ``grade_at(x)`` give the rail at the wheel's distance ``x`` from the start of the stop;
    ``demand(t)`` the driver's demand [N m] (< 0 braking) from the start of the stop.  With
    ``offsets`` (each wheel's distance behind the first) the body carries the mean of the
    wheels' forces, each on the rail under it (the coupled vehicle).
    """
    from .creep import peaks

    # the peak on the speeds rounded to 0.1 m/s, at least 0.05, each rail's at once
    cache: dict = {}
    top = int(round(float(v0), 1) * 10) + 2
    speeds = np.maximum(np.round(np.arange(top) / 10.0, 1), 0.05)
    c = vp.rolling_torque_gain
    t = x = 0.0
    v = float(v0)
    m = len(offsets)
    last = [None] * m  # each wheel's last rail and its peaks (a rail is hashed once, not per step)
    last_pk: list = [None] * m
    while v > v_stop and t < IDEAL_LIMIT_S:
        f_dem = max(-float(demand(t)), 0.0) / c
        f = 0.0
        grade = 0.0
        j = int(round(round(v, 1) * 10))
        for i, o in enumerate(offsets):
            cp = creep_at(x - o)
            if cp is not last[i]:
                f_pk = cache.get(cp)
                if f_pk is None:
                    f_pk = cache[cp] = peaks(speeds, cp)[1].tolist()
                last[i], last_pk[i] = cp, f_pk
            f_pk = last_pk[i]
            if j < len(f_pk):
                pk = f_pk[j]
            else:  # faster than the start (a gradient the rail cannot hold): cached as well
                pk = cache.get((cp, j))
                if pk is None:
                    pk = cache[(cp, j)] = float(peaks([max(round(v, 1), 0.05)], cp)[1][0])
            f += min(pk, f_dem) / m
            grade += grade_at(x - o)
        a = vp.g * (f + grade / m)
        v_new = max(v - a * dt, 0.0)
        x += 0.5 * (v + v_new) * dt
        v = v_new
        t += dt
    if v > v_stop:
        return math.inf, math.inf  # the rail cannot stop the train (within IDEAL_LIMIT_S)
    return t, x


def stop_and_ideal(trs, sc, vp, *, v_stop: float = 0.05):
    """
    Return (stop [m], ideal stop [m]) of a run from its brake onset (one trace per SDBM).

    The ideal is None where the rail cannot stop the train (:data:`IDEAL_LIMIT_S`).

    The stop is the lead trace's distance from its first braking sample to the first with
    v < ``v_stop`` (None if it never stops); the ideal is :func:`ideal_stop` from the same onset,
    speed and demand on the scenario's track (or rail condition), the SDBMs at their wheel
    positions.  (None, None) without braking.
    """
    import numpy as np

    lead = trs[0]
    braking = lead.demand < 0
    if not braking.any():
        return None, None
    i0 = int(np.argmax(braking))
    stop = np.nonzero((lead.v < v_stop) & (np.arange(lead.t.size) >= i0))[0]
    dist = float(lead.x[stop[0]] - lead.x[i0]) if stop.size else None
    offsets = [sc.wheel_position(i) for i in range(1, len(trs) + 1)]
    x0, t0 = float(lead.x[i0]), float(lead.t[i0])
    track = sc.track

    def creep_at(d):
        return track.creep_at(x0 + d) if track is not None else sc.creep

    def grade_at(d):
        return track.grade_at(x0 + d) if track is not None else 0.0

    _, ideal = ideal_stop(creep_at, grade_at, float(lead.v[i0]),
                          lambda tt: sc.demand_at(t0 + tt), vp, v_stop=v_stop,
                          offsets=[o - offsets[0] for o in offsets])
    return dist, float(ideal) if math.isfinite(ideal) else None
