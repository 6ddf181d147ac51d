"""
``sdbm bag check``: acceptance checks of a wheelslide/wheelskid protection run.

Judged per SDBM from the interface topics alone (mode, demand, speeds,
creep, torques), so any implementation of the interface is checked the same
way.  Definitions (all on the plant's sample times, other topics held):

* braking: demand < 0; driving: demand > 0; above cut-off: v > v_cutoff (at that time).
* lock-up event: a contiguous interval, while braking above the cut-off
  speed, with the wheel stopped (omega < ``lock_omega``) or s > ``lock_s``.
* runaway skid event: a contiguous interval, while driving, with
  v_s < ``skid_v_s`` (far beyond the reference v_s,R).
* slide protection statistics: creepage over the samples in mode
  ``slide_protection`` (from ``settle`` s after it starts or after a
  reference changed, above the cut-off speed, and with the brake reference below the demand:
  the loop's exit hold, when it already gives the wheel the whole demand, tracks nothing):
  mean, p5, p95, mean |s - s_R| and RMS error.
* UIC 541-05 share: of the braking time above the cut-off speed during
  which slide protection was active (the adhesion-limited braking; good
  adhesion needs no s > 0.1), the share with s > 0.1.  The share over all
  braking time above the cut-off is reported too.
* skid protection: v_s over the samples in mode ``skid_protection`` (after
  ``settle``): mean, mean |v_s - v_s,R|, RMS error.
* stopping: from brake onset (first braking sample) to the first sample
  with v < ``v_stop``: time and distance (trapezoidal integral of v).
* adhesion utilisation: mean over the slide-protection samples of
  f_x / f_x,peak(v), where f_x,peak(v) is the peak of the Polach curve of the
  rail condition at that speed: the criteria's ``creep`` when given, else the
  plant's recorded parameters; without either it is "not measurable" (with
  the reason), never NaN.  ``sdbm sweep`` reports the same figure.
* traction share: the same for driving, over the settled skid-protection samples: f_x over
  the rail's traction peak (the curve's minimum) at that speed.
* references: s_R, v_s,R and the cut-off speed are what the run used: the
  references the controller published at every sample (``controller/reference``:
  fixed or adhesion-seeking, after the rate limit), else its recorded
  parameters (``<ns>/controller/parameters``, at start and after every change,
  each from its stamp); the criteria may override them; without either, the
  paper's 0.3, -3 m/s and 3 km/h.
* brake release: the longest continuous interval, braking above the
  cut-off, with the brake reference below ``release_fraction`` of the
  demanded brake torque ("vented"; the controller's ``vent_fraction``); the
  limit is the controller's ``max_vent_time`` (7 s) plus half a second.  It
  protects against a brake kept released for long while the driver brakes;
  adhesion-limited braking, however long, is not a release.  The longest
  interval with the actual torque below the demand at all is reported too.
* scenario end: when the driver's ``driver/status`` is recorded, the run
  must have reached ``finished`` (a run cut off before its scenario's end,
  e.g. before the braking phase, fails).
* track (the plant's recorded ``track``): per sudden drop the wheel met while
  braking, the time until |s - s_R| <= ``recovery_band`` held for
  ``recovery_hold`` s (``max_recovery_s`` makes it a criterion).
* timing: the plant's ticks on time and the loop latency, from its
  recorded ``/diagnostics``; fault episodes of every node from the same.
* completeness: per periodic interface topic (state topics such as
  ``controller/mode`` may be published on change only), samples missing against the nominal
  rate (``rate_hz``, by default the plant's: the median interval of its
  stamps) over the scenario's span of sample times, from the first non-zero
  demand to the plant's last sample (missing = span rate + 1 - count),
  and the longest gap; sample times are the stamps (the mode's are mapped),
  so a sim-time run is judged on its simulated clock.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import math
from typing import Mapping

import numpy as np

from .errors import BagError
from .reader import BagData, missing_topics, resample, SdbmRun
from ..core.config import load_yaml
from ..core.creep import named_set, peak, peaks, PolachParams
from ..core.errors import ConfigError
from ..core.interface import OPTIONAL_PERIODIC, PERIODIC
from ..core.montecarlo import brake_command_activity, mode_changes


@dataclass(frozen=True)
class Criteria:
    """Thresholds (documented defaults). Units: m/s, rad/s, s, N m, fractions."""

    # references: None = what the run used (its controller's recorded parameters, at every change),
    # else DEFAULT_REFERENCES; a value here overrides the recording
    s_ref: float | None = None  # creepage reference of slide protection
    v_s_ref: float | None = None  # creep velocity reference of skid protection [m/s]
    v_cutoff: float | None = None  # [m/s]
    lock_omega: float = 0.5  # wheel counts as stopped below this [rad/s]
    lock_s: float = 0.9
    skid_v_s: float = -8.0  # runaway skid beyond this creep velocity [m/s]
    settle: float = 1.0  # s after a protection mode starts before statistics count
    v_stop: float = 0.05  # m/s
    release_fraction: float = 0.2
    rate_hz: float | None = (
        None  # nominal sample rate; None: the plant's (median stamp interval of wheel/creep)
    )
    creep: str | dict | None = (
        None  # rail condition for the adhesion peak (set name or parameters)
    )
    # pass/fail limits
    max_lockups: int = 0
    max_runaway_skids: int = 0
    max_slide_tracking_error: float = 0.05  # |mean s - s_R|
    #: of adhesion-limited braking above cut-off with s > 0.1; reported, judged only when set:
    #: it rewards a creepage far past the creep-force peak, which the Polach rails punish (the
    #: adhesion-seeking reference holds s = 0.01-0.08 on them, and uses 0.9-0.98 of the adhesion)
    min_uic_share: float | None = None
    max_skid_tracking_error: float = 0.5  # |mean v_s - v_s,R| [m/s]
    #: the tracking errors are judged over at least this much settled protection [s]
    min_tracking_time: float = 1.0
    max_brake_release_s: float = 7.5
    max_missing_fraction: float = 0.02
    min_on_time: float = 0.999  # share of the plant's ticks within half a period of schedule
    max_stopping_distance_m: float | None = None
    max_stopping_time_s: float | None = None
    #: mean f_x / f_x,peak in slide protection: 0.85 is the figure commonly quoted for the UIC
    #: 541-05 low-adhesion test (this package's default; the leaflet is not quoted here)
    min_adhesion_utilisation: float | None = 0.85
    #: command activity (issue #17): the brake reference's p99 step from one sample to the next
    #: in slide protection [N m]; reported, judged only when set (``sdbm acceptance`` judges
    #: 200 N m, this package's target). The shipped tracks meet it with the shipped encoder
    #: (0.15.3, whole vehicle with measured speeds: 121-182 N m), but a healthy stop on another
    #: rail need not: the trailing wheels of the tests' early-drop track with conditioning, on
    #: rail the wheels ahead half cleaned, 236 and 485 N m with no lock-up; 0.02 rad/s of
    #: encoder noise 350-410 N m on the shipped tracks
    max_brake_ref_step_p99: float | None = None
    #: traction force over the rail's traction peak in settled skid protection (issue #17's
    #: target on fig7's rails: 0.9); reported, judged only when set (a rail the skid
    #: protection never met is no failure)
    min_traction_share: float | None = None
    # a track's sudden drops: back in band |s - s_R| <= recovery_band for recovery_hold s
    recovery_band: float = 0.05
    recovery_hold: float = 0.5  # s
    max_recovery_s: float | None = None  # s, optional limit on the time back to the band
    #: the criteria a file set (not a criterion): a default limit on a figure that cannot be
    #: measured is reported, a limit the user set fails
    given: frozenset = frozenset()

    @classmethod
    def from_file(cls, path) -> 'Criteria':
        data = load_yaml(path) or {}
        if not isinstance(data, Mapping):
            raise ConfigError(f'{path}: expected a mapping of criteria')
        known = {f.name: f for f in fields(cls) if f.name != 'given'}
        unknown = set(data) - set(known)
        if unknown:
            raise ConfigError(
                f'{path}: unknown criteria {sorted(unknown)}; known: {sorted(known)}'
            )
        kw = {}
        for k, v in data.items():
            if k == 'creep':
                kw[k] = v
                continue
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ConfigError(f'{path}: {k} must be a number, got {v!r}')
            kw[k] = v
        c = cls(**kw, given=frozenset(kw))
        c.creep_params()  # validate
        return c

    def creep_params(self) -> PolachParams | None:
        if self.creep is None:
            return None
        if isinstance(self.creep, str):
            return named_set(self.creep)
        return PolachParams.from_mapping(self.creep, where='criteria: creep')


# : the references when neither the criteria nor the bag give them (the paper's section 5, UIC
# 541-05)
DEFAULT_REFERENCES = {'s_ref': 0.3, 'v_s_ref': -3.0, 'v_cutoff': 3.0 / 3.6}


def references(run: SdbmRun, crit: Criteria, t: np.ndarray) -> tuple[dict[str, np.ndarray], dict]:
    """
    S_R, v_s,R and the cut-off speed at every sample time, and where each came from.

    A value in the criteria wins; else the controller's recorded parameters
    (``<ns>/controller/parameters``: the set at start and after every change,
    each applying from its stamp); else :data:`DEFAULT_REFERENCES`.
    """
    vals, info = {}, {}
    for name, default in DEFAULT_REFERENCES.items():
        given = getattr(crit, name)
        steps = [
            (ts, float(v))
            for ts, v in run.param_steps('controller', name)
            if isinstance(v, (int, float))
        ]
        used = _used_reference(run, name, t)
        if given is not None:
            vals[name] = np.full(t.shape, float(given))
            info[name] = {'values': [float(given)], 'source': 'criteria'}
        elif used is not None:
            vals[name] = used
            info[name] = {
                'values': [float(np.min(used)), float(np.max(used))],
                'source': f'{run.ns.rstrip("/")}/controller/reference (the reference the loop '
                'used at each sample; values: its range)',
            }
        elif steps:
            times = np.array([ts for ts, _ in steps])
            x = np.array([v for _, v in steps])
            vals[name] = x[np.clip(np.searchsorted(times, t, side='right') - 1, 0, x.size - 1)]
            info[name] = {
                'values': [v for _, v in steps],
                'from_s': [ts for ts, _ in steps],
                'source': f'recorded parameters of {run.ns.rstrip("/")}/controller',
            }
        else:
            vals[name] = np.full(t.shape, default)
            info[name] = {
                'values': [default],
                'source': 'default (no controller parameters in the bag)',
            }
    return vals, info


def _used_reference(run: SdbmRun, name: str, t: np.ndarray) -> np.ndarray | None:
    """Return the published reference at the sample times ``t`` (None if not recorded)."""
    col = {'s_ref': 's_R', 'v_s_ref': 'v_s_R'}.get(name)
    if col is None or not run.has('controller/reference'):
        return None
    ser = run.series['controller/reference']
    idx = np.clip(np.searchsorted(ser.t, t, side='right') - 1, 0, ser.t.size - 1)
    return ser.cols[col][idx]


def rail_conditions(run: SdbmRun, crit: Criteria, t: np.ndarray) -> tuple[list, str | None]:
    """
    [(mask of samples, PolachParams)] of the rail condition the run had.

    And where it came from.
    """
    cp = crit.creep_params()
    if cp is not None:
        return [(np.ones(t.shape, bool), cp)], 'criteria'
    snaps = simulator_params(run)
    keys = ('mu0', 'A', 'B', 'KA', 'KS')
    out = []
    for i, (ts, vals) in enumerate(snaps):
        if not all(isinstance(vals.get(f'creep.{k}'), float) for k in keys):
            continue
        t_next = snaps[i + 1][0] if i + 1 < len(snaps) else np.inf
        mask = (t < t_next) & ((t >= ts) | (i == 0))
        try:
            out.append((mask, PolachParams(**{k: vals[f'creep.{k}'] for k in keys})))
        except (TypeError, ValueError, ConfigError):
            continue
    return out, (f'recorded parameters of {run.ns.rstrip("/")}/plant' if out else None)


def simulator_params(run: SdbmRun) -> list:
    """Return the parameter snapshots of what simulated the wheel: its plant or the vehicle."""
    return run.params.get('plant') or run.params.get('vehicle') or []


def wheel_offset(run: SdbmRun, vals: dict) -> float:
    """Return the run's wheel position behind the vehicle's front [m] from recorded parameters."""
    if 'position_offset' in vals:
        return float(vals.get('position_offset') or 0.0)
    pos = list(vals.get('wheel_positions') or [0.0])
    import re

    m = re.fullmatch(r'/sdbm(\d+)', run.ns.rstrip('/'))
    i = int(m.group(1)) - 1 if m else 0
    return float(pos[i % len(pos)]) if pos else 0.0


def run_track(run: SdbmRun, t: np.ndarray, v: np.ndarray):
    """
    Return (Track, wheel position [m] per sample, note) of a run on a track.

    Without a track: (None, None, note).

    The track is the plant's recorded ``track`` parameter; the wheel's position is the distance
    run (trapezoid of v from the first sample, as the plant integrates it) minus its recorded
    ``position_offset``.
    """
    snaps = simulator_params(run)
    vals = snaps[-1][1] if snaps else {}
    spec = vals.get('track') or ''
    if not spec:
        return None, None, None
    from ..core.track import load_track

    try:
        track = load_track(spec)
    except ConfigError as exc:
        return None, None, f"the run's track cannot be read here: {exc}"
    offset = wheel_offset(run, vals)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))]) - offset
    return track, x, None


def _adhesion_utilisation(run, crit, t, v, f_x, slide_all, sign=1.0,
                          what='slide protection', f_dem=None) -> dict:
    """
    Mean of f_x / f_x,peak(v) over the slide-protection samples ``slide_all``.

    f_x,peak from the run's rail condition (Polach peak at the sample's speed).  With
    ``sign=-1`` the same for driving: f_x over the rail's traction peak (the curve's minimum)
    over the skid-protection samples (``what`` names them in the result).  ``f_dem`` (braking):
    the f_x the driver's demand asks at each sample; where it is below the peak it is the
    yardstick (the ideal stop's: the wheel at the peak only where the demand exceeds it).
    0.15.4: with 0.02 rad/s of encoder noise, half the slide-protection samples of
    track_low_adhesion_recovery's leading wheel had the brake at 0.9 of the demand or more on
    rail that carried the demand: against the peak they read 0.73 and the wheel 0.85 (the stop
    +2.7 %), the samples the loop truly limited 0.96 (without noise 0.96 too).

    One definition everywhere (``sdbm sweep`` reports the same).
    """

    def yard(f_pk):  # the yardstick: the peak, or what the demand asks where that is less
        if f_dem is None or sign < 0:
            return f_pk
        return np.where(np.isfinite(f_dem) & (f_dem > 0), np.minimum(f_pk, f_dem), f_pk)

    if not slide_all.any():
        return {
            'mean': None,
            'not_measurable': f'{what} was never active'
            + (' above the cut-off speed' if sign > 0 else ''),
        }
    track, x, _ = run_track(run, t, v) if crit.creep is None else (None, None, None)
    if track is not None:  # the rail condition at the wheel's position, sample by sample
        cache: dict = {}
        f_pk = np.full(t.shape, np.nan)
        for i in np.nonzero(slide_all)[0]:
            cp = track.creep_at(float(x[i]))
            key = (
                tuple(round(getattr(cp, k), 5) for k in ('mu0', 'A', 'B', 'KA', 'KS')),
                round(float(v[i]), 1),
            )
            if key not in cache:
                cache[key] = peak(key[1], cp, sign=sign)[1]
            f_pk[i] = cache[key]
        ok = slide_all & np.isfinite(f_pk) & (sign * f_pk > 0) & np.isfinite(f_x)
        # where sliding wheels condition the rail, the rail under this wheel is not the track
        # file's (the bag does not hold what the wheels ahead cleaned): those samples are left out
        cond = np.array(
            [track.segment_at(float(p)).conditioning is not None for p in x], dtype=bool
        )
        if (ok & cond).any():
            ok &= ~cond
            if not ok.any():
                return {
                    'mean': None,
                    'not_measurable': f'{what} acted only where the wheels ahead '
                    'condition the rail (the bag holds the track as written, not the cleaned '
                    'rail)',
                }
        if ok.any():
            f_pk = yard(f_pk)
            return {
                'mean': float(np.mean(f_x[ok] / f_pk[ok])),
                'samples': int(ok.sum()),
                'definition': _definition(sign, what),
                'rail_condition_from': f"track {track.name} at the wheel's position",
            }
    rails, source = rail_conditions(run, crit, t)
    if not rails:
        return {
            'mean': None,
            'not_measurable': 'the rail condition is unknown (no plant parameters in the bag, '
            'no `creep` in the criteria)',
        }
    f_pk = np.full(t.shape, np.nan)
    for mask, cp in rails:
        sel = mask & slide_all
        if not sel.any():
            continue
        vs = v[sel]
        grid = np.linspace(vs.min(), vs.max(), 40) if vs.max() > vs.min() else np.array([vs.min()])
        f_pk[sel] = np.interp(vs, grid, peaks(grid, cp, sign=sign)[1])
    ok = slide_all & np.isfinite(f_pk) & (sign * f_pk > 0) & np.isfinite(f_x)
    if not ok.any():
        return {
            'mean': None,
            'not_measurable': f'no {what} sample with a creep-force peak of its sign',
        }
    f_pk = yard(f_pk)
    return {
        'mean': float(np.mean(f_x[ok] / f_pk[ok])),
        'samples': int(ok.sum()),
        'definition': _definition(sign, what),
        'rail_condition_from': source,
    }


def _definition(sign: float, what: str) -> str:
    if sign > 0:
        return (f'mean f_x / min(f_x,peak(v), f_x,demand) over {what} above the cut-off; '
                "f_x,peak: the Polach peak of the rail condition at the sample's speed; "
                'f_x,demand: what the demand asks of a wheel rolling with the vehicle (the ideal '
                "stop's: demand / (R k M g / n) / (1 + (lambda - 1) / k), eqs. 1, 2, 9), where "
                'the plant parameters are recorded')
    return (f'mean f_x / f_x,peak(v) over settled {what}; f_x,peak: the Polach traction peak '
            "(the curve's minimum) of the rail condition at the sample's speed")


def _vehicle_params(run):
    """Return the simulator's recorded VehicleParams (the latest), or None."""
    from ..core.param_specs import vehicle_from

    snaps = simulator_params(run)
    try:
        return vehicle_from(dict(snaps[-1][1])) if snaps else None
    except ConfigError:
        return None


def _demand_f_x(run, dem):
    """Return the f_x the braking demand asks at each sample (the ideal stop's), or None."""
    vp = _vehicle_params(run)
    return None if vp is None else np.where(dem < 0, -dem / vp.rolling_torque_gain, np.nan)


def _ideal(run, crit, t, v, dem, x, track, st) -> dict:
    """Compute the ideal stop on the same rail from the same brake onset, and the extension."""
    from ..core.track import ideal_stop

    snaps = simulator_params(run)
    vp = _vehicle_params(run)
    if vp is None:
        return {'ideal_note': 'not measurable: no simulator parameters in the bag'}
    i0 = int(np.searchsorted(t, st['brake_onset_s']))
    t0 = float(t[i0])
    if track is not None:
        x0 = float(x[i0])
        creep_at, grade_at = (lambda d: track.creep_at(x0 + d)), (lambda d: track.grade_at(x0 + d))
    else:
        conds, _ = rail_conditions(run, crit, t)
        if not conds:
            return {'ideal_note': 'not measurable: the rail condition is unknown'}
        cp = conds[-1][1]
        creep_at, grade_at = (lambda d: cp), (lambda d: 0.0)

    def demand(tt):
        return float(np.interp(t0 + tt, t, dem))

    # a whole vehicle: its wheels brake one body, each on the rail under it
    vals = snaps[-1][1] if snaps else {}
    offsets = [0.0]
    if 'wheel_positions' in vals and track is not None:
        n = int(vals.get('sdbms') or vp.n)
        pos = list(vals.get('wheel_positions') or [0.0])
        me = wheel_offset(run, vals)
        offsets = [float(pos[j % len(pos)]) - me for j in range(n)]
    ti, xi = ideal_stop(
        creep_at, grade_at, float(v[i0]), demand, vp, v_stop=crit.v_stop, offsets=offsets
    )
    if not math.isfinite(xi):
        return {'ideal_time_s': None, 'ideal_distance_m': None, 'distance_extension': None,
                'ideal_note': 'none: at the creep-force peak the rail cannot stop the train '
                '(a gradient steeper than its adhesion)'}
    return {
        'ideal_time_s': ti,
        'ideal_distance_m': xi,
        'distance_extension': st['distance_m'] / xi - 1.0 if xi > 0 else None,
        'ideal_note': "the same brake onset, speed and demand with the wheel at the rail's "
        'creep-force peak wherever the demand exceeds it (n-th part model; a whole vehicle: '
        'every wheel so, on the rail under it)',
    }


def _drop_recovery(track, x, t, s, v, braking, s_ref, crit) -> list[dict]:
    """
    Return, per sudden drop of adhesion the wheel met while braking, the time to the band.

    Back in band: |s - s_R| <= ``recovery_band`` held for ``recovery_hold`` s.
    """
    out = []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.005
    hold = max(1, int(round(crit.recovery_hold / dt)))
    for pos, mu_a, mu_b in track.drops():
        idx = np.nonzero(x >= pos)[0]
        if not idx.size or not braking[idx[0]]:
            continue
        i0 = int(idx[0])
        inband = np.abs(s - s_ref) <= crit.recovery_band
        rec = None
        after = s[i0:i0 + int(round(2.0 / dt))]
        # the rail carried the demand: the wheel never came near s_R (e.g. a trailing wheel on
        # rail the leading ones cleaned), so there was nothing to recover
        not_needed = bool(after.size) and float(after.max()) < float(
            np.max(s_ref[i0:i0 + after.size]) - crit.recovery_band
        )
        for j in range(i0, t.size - hold):
            if not_needed:
                break
            if inband[j:j + hold].all():
                rec = float(t[j] - t[i0])
                break
        out.append(
            {
                'position_m': float(pos),
                'mu0_before': mu_a,
                'mu0_after': mu_b,
                't_s': float(t[i0] - t[0]),  # from the first sample (sim time: the clock)
                'v_mps': float(v[i0]),
                'recovery_s': rec,
                'not_needed': not_needed,
                'max_s_after': float(after.max()) if after.size else None,
            }
        )
    return out


def _intervals(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    if not mask.any():
        return []
    m = np.r_[False, mask, False].astype(int)
    starts = np.nonzero(np.diff(m) == 1)[0]
    ends = np.nonzero(np.diff(m) == -1)[0] - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


def _longest(mask, t, dt) -> float:
    iv = _intervals(mask, t)
    return max((b - a + dt for a, b in iv), default=0.0)


def check_run(run: SdbmRun, crit: Criteria, topics_stats: dict) -> dict:
    miss = missing_topics(run)
    if miss:
        raise BagError(
            f'{run.ns}: missing topic(s) {", ".join(run.ns.rstrip("/") + "/" + m for m in miss)}'
        )
    d = resample(run)
    t = d['t']
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / (crit.rate_hz or 200.0)
    rate_hz = crit.rate_hz or (1.0 / dt if dt > 0 else 200.0)
    v, omega, s, v_s, f_x = d['v'], d['omega'], d['s'], d['v_s'], d['f_x']
    dem, T_B = d['demand'], d['T_B']
    mode = d['mode']
    ref, ref_info = references(run, crit, t)
    braking, driving = dem < 0, dem > 0
    above = v > ref['v_cutoff']
    res: dict = {
        'namespace': run.ns,
        'samples': int(t.size),
        'duration_s': float(t[-1] - t[0]) if t.size else 0.0,
        'references': ref_info,
    }
    # lock-ups and runaway skids
    locked = braking & above & ((omega < crit.lock_omega) | (s > crit.lock_s))
    res['lockups'] = [{'start_s': a, 'end_s': b} for a, b in _intervals(locked, t)]
    runaway = driving & (v_s < crit.skid_v_s)
    res['runaway_skids'] = [{'start_s': a, 'end_s': b} for a, b in _intervals(runaway, t)]

    # a reference changed while the run ran (retuned): the loop settles again from that time
    changes = [tc for info in ref_info.values() for tc in info.get('from_s', [])[1:]]

    def settled(active):
        iv = _intervals(active, t)
        keep = np.zeros_like(active)
        for a, _ in iv:
            keep |= active & (t >= a + crit.settle)
        for tc in changes:
            keep &= ~((t >= tc) & (t < tc + crit.settle))
        return keep

    # the loop limits: its brake reference stands below the demand (in its exit hold, EXIT_HOLD_S
    # of the controller, it already hands the wheel the whole demand and tracks nothing)
    limiting = d['T_B_ref'] < -dem - 0.5 if 'T_B_ref' in d else np.ones_like(braking)
    slide = settled((mode == 'slide_protection') & above) & limiting
    if slide.any():
        e = s[slide] - ref['s_ref'][slide]
        res['slide_protection'] = {
            'samples': int(slide.sum()),
            'time_s': float(slide.sum() * dt),
            'mean_s': float(s[slide].mean()),
            'p5_s': float(np.percentile(s[slide], 5)),
            'p95_s': float(np.percentile(s[slide], 95)),
            'mean_error': float(e.mean()),
            'mean_abs_error': float(np.abs(e).mean()),
            'rms_error': float(np.sqrt((e**2).mean())),
        }
    else:
        res['slide_protection'] = None
    limited = braking & above & np.isin(mode, ['slide_protection'])
    all_brake = braking & above
    res['uic_share_s_above_0p1'] = {
        'adhesion_limited': float((s[limited] > 0.1).mean()) if limited.any() else None,
        'all_braking': float((s[all_brake] > 0.1).mean()) if all_brake.any() else None,
        'adhesion_limited_time_s': float(limited.sum() * dt),
    }
    skid = settled(mode == 'skid_protection')
    if skid.any():
        e = v_s[skid] - ref['v_s_ref'][skid]
        res['skid_protection'] = {
            'samples': int(skid.sum()),
            'time_s': float(skid.sum() * dt),
            'mean_v_s': float(v_s[skid].mean()),
            'mean_error': float(e.mean()),
            'mean_abs_error': float(np.abs(e).mean()),
            'rms_error': float(np.sqrt((e**2).mean())),
        }
    else:
        res['skid_protection'] = None
    # the traction the rail gave while skid protection held the wheel (issue #17: >= 0.9 of
    # the rail's peak on fig7's rails), as the adhesion utilisation in braking
    res['traction_share'] = _adhesion_utilisation(
        run, crit, t, v, f_x, skid, sign=-1.0, what='skid protection'
    )
    # stopping from brake onset
    if braking.any():
        i0 = int(np.argmax(braking))
        stop = np.nonzero((v < crit.v_stop) & (np.arange(t.size) >= i0))[0]
        if stop.size:
            i1 = int(stop[0])
            res['stopping'] = {
                'brake_onset_s': float(t[i0]),
                'v_onset_mps': float(v[i0]),
                'time_s': float(t[i1] - t[i0]),
                'distance_m': float(np.trapezoid(v[i0:i1 + 1], t[i0:i1 + 1])),
            }
        else:
            res['stopping'] = {
                'brake_onset_s': float(t[i0]),
                'v_onset_mps': float(v[i0]),
                'time_s': None,
                'distance_m': None,
                'note': 'did not stop in the recording',
            }
    else:
        res['stopping'] = None
    # a track: where the wheel met a sudden drop of adhesion, and how soon the creepage was back
    track, x, note = run_track(run, t, v)
    st = res['stopping']
    if st and st.get('distance_m'):
        st.update(_ideal(run, crit, t, v, dem, x, track, st))
    # a whole vehicle's estimator: how far the speed the loop saw was from the true one
    if 'v_est' in d:
        sel = braking & above & np.isfinite(d['v_est'])
        err = d['v_est'][sel] - v[sel]
        res['estimator'] = (
            {
                'samples': int(sel.sum()),
                'mean_error_mps': float(err.mean()),
                'max_abs_error_mps': float(np.abs(err).max()),
                'rms_error_mps': float(np.sqrt((err**2).mean())),
                'note': 'estimate/velocity - vehicle/velocity while braking above the cut-off',
            }
            if sel.any()
            else None
        )
    res['track'] = (
        None
        if track is None
        else {
            'name': track.name,
            'drops': _drop_recovery(track, x, t, s, v, braking, ref['s_ref'], crit),
        }
    )
    if note:
        res['track'] = {'note': note}
    # adhesion utilisation
    res['adhesion_utilisation'] = _adhesion_utilisation(
        run, crit, t, v, f_x, (mode == 'slide_protection') & above, f_dem=_demand_f_x(run, dem)
    )
    # command activity: what the brake valve is asked to do in slide protection (one definition:
    # core.montecarlo.brake_command_activity), and how often the mode changed (the reference-speed
    # checks left out, as the offline figures count them)
    act = brake_command_activity(d['T_B_ref'], mode, dt) if 'T_B_ref' in d else None
    res['command_activity'] = dict(act or {}, mode_changes=mode_changes(mode, dt))
    # brake release: the controller's brake reference below release_fraction of the demand
    # (vented), as
    # the controller's own release supervision (max_vent_time, vent_fraction) defines it
    want = -dem
    rel = braking & above & (d['T_B_ref'] < crit.release_fraction * want)
    below = (
        braking
        & above
        & (T_B < want - max(1.0, 0.01 * float(np.abs(want).max() if want.size else 0)))
    )
    res['brake_release'] = {
        'longest_released_s': _longest(rel, t, dt),
        'longest_below_demand_s': _longest(below, t, dt),
    }
    # completeness, on the sample times (the nodes' clock: wall or simulated)
    comp = {}
    # over the scenario: from the first non-zero demand (before it, the graph is starting up) to
    # the end
    active = np.nonzero(dem != 0)[0]
    t_a = float(t[active[0]]) if active.size else float(t[0])
    t_b = float(t[-1])
    # state topics (controller/mode) are published on change: judged as state; a vehicle's
    # sensor and estimator topics when the run has them
    for rel_topic in PERIODIC + tuple(x for x in OPTIONAL_PERIODIC if x in run.series):
        ser = run.series.get(rel_topic)
        ts = np.sort(ser.t) if ser is not None else np.zeros(0)
        ts = ts[(ts >= t_a - 0.5 / rate_hz) & (ts <= t_b + 0.5 / rate_hz)]
        if ts.size < 2:
            comp[rel_topic] = {
                'count': int(ts.size),
                'missing': None,
                'missing_fraction': 1.0,
                'longest_gap_s': None,
            }
            continue
        expected = int(round((t_b - t_a) * rate_hz)) + 1  # whole samples: no floating-point noise
        comp[rel_topic] = {
            'count': int(ts.size),
            'missing': max(0, expected - int(ts.size)),
            'missing_fraction': max(0, expected - int(ts.size)) / expected,
            'longest_gap_s': float(np.diff(ts).max()),
        }
    res['completeness'] = comp
    res['timing'] = _timing(run)
    st_ser = run.series.get('driver/status')
    res['scenario_status'] = (
        str(st_ser.cols['status'][-1]) if st_ser is not None and st_ser.t.size else None
    )
    # where the scenario ended (the driver's report of the sample it finished at; bags before
    # 0.10: the status' receive time mapped to sample time), and what was recorded after it (a
    # wall-time plant ticks on until the launch stops; in simulated time each SDBM's clock stops
    # there)
    end = None
    drv = run.health.get('driver')
    fin_ns = [r[3].get('finished_stamp_ns') for r in drv.reports] if drv is not None else []
    fin_ns = [x for x in fin_ns if isinstance(x, float) and x > 0]
    if res['scenario_status'] == 'finished' and fin_ns:
        end = fin_ns[0] / 1e9  # the stamp of the sample the driver finished at (since 0.10)
    elif res['scenario_status'] == 'finished':
        fin = st_ser.log_t[np.asarray(st_ser.cols['status']) == 'finished']
        ref = run.series.get('wheel/creep')
        if fin.size and ref is not None and ref.log_t.size > 1:
            order = np.argsort(ref.log_t)
            end = float(np.interp(fin[0], ref.log_t[order], ref.t[order]))
    res['scenario_end'] = (
        None
        if end is None
        else {
            't_s': end - float(t[0]),  # from the first sample (sim time: the clock)
            'recorded_after_s': max(0.0, float(t[-1]) - end) if t.size else 0.0,
            'note': "samples after the scenario's end are judged too "
            '(the train at standstill, brake applied)',
        }
    )
    if res['scenario_status'] == 'interrupted' and t.size:
        # the driver stopped before its scenario's end (Ctrl-C, SIGTERM, --duration): where,
        # on the scenario's clock (its final report; else the recording's span)
        drv = run.health.get('driver')
        t_sc = drv.last.get('scenario_t') if drv is not None else None
        if not isinstance(t_sc, float) or not np.isfinite(t_sc):
            t_sc = float(t[-1]) - float(t[0])
        res['scenario_status'] = f'interrupted at scenario t = {t_sc:.2f} s'
    res['faults'] = {name: h.episodes() for name, h in sorted(run.health.items()) if h.episodes()}
    res['verdicts'] = _verdicts(res, crit)
    return res


def _timing(run: SdbmRun) -> dict | None:
    """Return the plant's timing from the recorded /diagnostics: ticks on time, loop latency."""
    h = run.health.get('plant') or run.health.get('vehicle')
    if h is None or not h.reports:
        return None
    last = h.last
    lat50 = [r[3].get('latency_p50_us') for r in h.reports]
    lat99 = [r[3].get('latency_p99_us') for r in h.reports]
    lat50 = [x for x in lat50 if isinstance(x, float) and np.isfinite(x)]
    lat99 = [x for x in lat99 if isinstance(x, float) and np.isfinite(x)]
    return {
        'ticks': int(last.get('ticks', 0)),
        'late_ticks': int(last.get('late_ticks', 0)),
        'missed_ticks': int(last.get('missed_ticks', 0)),
        'on_time': float(last.get('on_time', 1.0)),
        'loop_latency_p50_us': float(np.median(lat50)) if lat50 else None,
        'loop_latency_p99_us': float(max(lat99)) if lat99 else None,
        # the plant process's scheduler (nodes/realtime.py); None in a bag older than 0.14.0
        'scheduling': last.get('scheduling') if isinstance(last.get('scheduling'), str) else None,
        'note': 'plant ticks of the closed loop (late: > half a period past schedule); '
        'latency: plant sample '
        'to both torques answering it, back at the plant (wall time only; windows of 1 s)',
    }


def _verdicts(r: dict, c: Criteria) -> list[dict]:
    out = []

    def add(name, value, limit, ok, unit=''):
        out.append(
            {'criterion': name, 'value': value, 'limit': limit, 'passed': bool(ok), 'unit': unit}
        )

    add(
        'lock-up events',
        len(r['lockups']),
        f'<= {c.max_lockups}',
        len(r['lockups']) <= c.max_lockups,
    )
    add(
        'runaway skid events',
        len(r['runaway_skids']),
        f'<= {c.max_runaway_skids}',
        len(r['runaway_skids']) <= c.max_runaway_skids,
    )
    # the tracking errors are judged over at least min_tracking_time s of settled protection: a
    # trailing wheel on cleaned rail, or the end of a stop, may have a few tenths of a second,
    # all of them the loop letting go (seen: 0.26 s at 3 m/s, mean error -0.08)
    if r['slide_protection'] and r['slide_protection']['time_s'] >= c.min_tracking_time:
        e = r['slide_protection']['mean_error']
        add(
            'slide protection |mean s - s_R|',
            abs(e),
            f'<= {c.max_slide_tracking_error}',
            abs(e) <= c.max_slide_tracking_error,
        )
    share = r['uic_share_s_above_0p1']['adhesion_limited']
    # judged when the wheel was adhesion-limited long enough to settle: a wheel that the rail
    # carried (a trailing wheel on cleaned rail) has a few labelled samples at most
    if (
        c.min_uic_share is not None
        and share is not None
        and r['uic_share_s_above_0p1']['adhesion_limited_time_s'] >= c.settle
    ):
        add(
            'UIC 541-05 share of adhesion-limited braking with s > 0.1',
            share,
            f'>= {c.min_uic_share}',
            share >= c.min_uic_share,
        )
    if r['skid_protection'] and r['skid_protection']['time_s'] >= c.min_tracking_time:
        e = r['skid_protection']['mean_error']
        add(
            'skid protection |mean v_s - v_s,R|',
            abs(e),
            f'<= {c.max_skid_tracking_error}',
            abs(e) <= c.max_skid_tracking_error,
            'm/s',
        )
    add(
        'longest brake release',
        r['brake_release']['longest_released_s'],
        f'<= {c.max_brake_release_s}',
        r['brake_release']['longest_released_s'] <= c.max_brake_release_s,
        's',
    )
    worst = max(r['completeness'].items(), key=lambda kv: kv[1]['missing_fraction'])
    add(
        f'samples missing ({worst[0]})',
        worst[1]['missing_fraction'],
        f'<= {c.max_missing_fraction}',
        worst[1]['missing_fraction'] <= c.max_missing_fraction,
    )
    if r.get('scenario_status') is not None:
        add(
            "the run reached its scenario's end",
            r['scenario_status'],
            'finished',
            r['scenario_status'] == 'finished',
        )
    tm = r.get('timing')
    if tm and tm['ticks']:
        add(
            'plant ticks on time',
            tm['on_time'],
            f'>= {c.min_on_time}',
            tm['on_time'] >= c.min_on_time,
        )
    st = r['stopping']
    if c.max_stopping_distance_m is not None and st:
        d = st['distance_m']
        add(
            'stopping distance',
            d,
            f'<= {c.max_stopping_distance_m}',
            d is not None and d <= c.max_stopping_distance_m,
            'm',
        )
    if c.max_stopping_time_s is not None and st:
        d = st['time_s']
        add(
            'stopping time',
            d,
            f'<= {c.max_stopping_time_s}',
            d is not None and d <= c.max_stopping_time_s,
            's',
        )
    for dr in (r.get('track') or {}).get('drops', []):
        if c.max_recovery_s is not None and not dr.get('not_needed'):
            rec = dr['recovery_s']
            add(
                f'creepage back in band after the drop at {dr["position_m"]:g} m',
                rec if rec is not None else 'never',
                f'<= {c.max_recovery_s}',
                rec is not None and rec <= c.max_recovery_s,
                's',
            )
    step = r['command_activity'].get('step_p99_Nm')
    if c.max_brake_ref_step_p99 is not None and (
        step is not None or 'max_brake_ref_step_p99' in c.given
    ):
        add(
            'brake reference p99 step in slide protection',
            step if step is not None else 'not measurable: no slide protection',
            f'<= {c.max_brake_ref_step_p99}',
            step is not None and step <= c.max_brake_ref_step_p99,
            'N m',
        )
    u = r['adhesion_utilisation']['mean']
    if c.min_adhesion_utilisation is not None and (
        u is not None or 'min_adhesion_utilisation' in c.given
    ):
        add(
            'adhesion utilisation',
            u
            if u is not None
            else 'not measurable: ' + r['adhesion_utilisation']['not_measurable'],
            f'>= {c.min_adhesion_utilisation}',
            u is not None and u >= c.min_adhesion_utilisation,
        )
    ts = r['traction_share']['mean']
    if c.min_traction_share is not None:
        add(
            'traction share in skid protection',
            ts if ts is not None else 'not measurable: ' + r['traction_share']['not_measurable'],
            f'>= {c.min_traction_share}',
            ts is not None and ts >= c.min_traction_share,
        )
    return out


def check_bag(bag: BagData, crit: Criteria) -> dict:
    if not bag.runs:
        raise BagError(
            f'{bag.path}: no SDBM topics (…/wheel/creep, …/controller/mode, ...) in this bag'
        )
    runs = [check_run(r, crit, bag.topics) for _, r in sorted(bag.runs.items())]
    for r in runs:  # what a damaged file lost cannot be judged: the run fails, and says why
        if bag.skipped:
            r['verdicts'].append(
                {
                    'criterion': 'bag read without damage',
                    'value': '; '.join(bag.skipped),
                    'limit': 'no damaged or cut-off data',
                    'passed': False,
                    'unit': '',
                }
            )
    return {
        'bag': str(bag.path),
        'criteria': asdict(crit),
        'sdbms': runs,
        'vehicle': vehicle_summary(bag, runs),
        'passed': all(v['passed'] for r in runs for v in r['verdicts']),
    }


def is_vehicle(bag: BagData) -> bool:
    """Return True for a whole vehicle: several SDBMs on one body (the vehicle simulator)."""
    return len(bag.runs) > 1 and all(
        r.params.get('vehicle') and not r.params.get('plant') for r in bag.runs.values()
    )


def vehicle_summary(bag: BagData, runs: list[dict]) -> dict | None:
    """
    Return one summary of a whole vehicle's SDBMs (None for independent SDBMs).

    One body: one stop (every SDBM's report has the same), so it is said once; the wheels'
    figures as their worst, and where.
    """
    if not is_vehicle(bag):
        return None

    def worst(key, pick):
        vals = [(pick(r), r['namespace']) for r in runs]
        vals = [(v, ns) for v, ns in vals if v is not None]
        return (min if key == 'min' else max)(vals) if vals else (None, None)

    u, u_ns = worst('min', lambda r: r['adhesion_utilisation']['mean'])
    ts, ts_ns = worst('min', lambda r: r['traction_share']['mean'])
    e, e_ns = worst('max', lambda r: (r.get('estimator') or {}).get('max_abs_error_mps'))
    return {
        'sdbms': len(runs),
        'stopping': runs[0]['stopping'],
        'lockups': sum(len(r['lockups']) for r in runs),
        'wheels_locked': [r['namespace'] for r in runs if r['lockups']],
        'adhesion_utilisation_worst': u,
        'adhesion_utilisation_worst_at': u_ns,
        'traction_share_worst': ts,
        'traction_share_worst_at': ts_ns,
        'estimator_max_abs_error_mps': e,
        'estimator_max_abs_error_at': e_ns,
        'sdbms_passed': sum(all(v['passed'] for v in r['verdicts']) for r in runs),
    }
