"""
Monte Carlo over a box of rail conditions: the cases, one run of each, its figures.

A case is one stop (braking) or one start (driving) of one SDBM (the offline closed loop,
:func:`sdbm_ros.core.closed_loop.simulate`, with the plant's true speed: what the paper's
controller reads) or of a whole vehicle (:func:`~sdbm_ros.core.closed_loop.simulate_vehicle`
with the sensors and the estimator: the controllers see measured speeds).  Its parameters are
drawn from the box with a generator seeded by ``(seed, case index)``, so case k is the same
whatever the number of cases, workers or chunks, and a result table is reproducible from the
seed alone.  The scheduling over processes or machines is :mod:`sdbm_ros.tools.montecarlo`'s
(dask.distributed); this module has no knowledge of it.

The figures follow the definitions of ``sdbm bag check`` (:mod:`sdbm_ros.bag.check`; the caller
hands in its :class:`~sdbm_ros.bag.check.Criteria` for the thresholds): lock-up and runaway
skid events, the slide and skid tracking errors (p95 of |s - s_R| and |v_s - v_s,R| in the
protection modes, from ``settle`` s after the mode starts, above the cut-off speed), stop and
ideal stop (:func:`sdbm_ros.core.track.ideal_stop`) and their ratio, the adhesion utilisation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Mapping

import numpy as np

from .creep import peaks, PolachParams
from .errors import ConfigError

#: the box's ranges [lo, hi] and their units; ``driving_share`` is the share of driving cases
RANGES = {
    'mu0': '-',
    'A': '-',
    'B': 's/m',
    'v0': 'm/s',
    'brake_demand': 'N m',
    'drive_demand': 'N m',
    'brake_tau': 's',
    'drive_tau': 's',
    'encoder_noise': 'rad/s',
}

#: the box of issue #18's proof (mu0 0.03-0.3, A 0.1-0.7, B 0.15-1.2, 5-45 m/s, braking
#: 2-8 kN m, driving 2-6 kN m); actuator time constants and noise about the shipped ones
DEFAULT_BOX = {
    'mu0': [0.03, 0.3],
    'A': [0.1, 0.7],
    'B': [0.15, 1.2],
    'v0': [5.0, 45.0],
    'brake_demand': [2000.0, 8000.0],
    'drive_demand': [2000.0, 6000.0],
    'brake_tau': [0.07, 0.07],
    'drive_tau': [0.005, 0.005],
    'encoder_noise': [0.005, 0.005],
    'driving_share': 0.3,
    'vehicle': False,
    'drive_duration': 8.0,
}

#: columns of a case's parameters, then of its figures, in table order
PARAM_COLUMNS = ('case', 'kind', *RANGES)
FIGURE_COLUMNS = (
    'lockups', 'runaway_skids', 'release_lockouts', 'slide_p95_error', 'skid_p95_error',
    'stop_m', 'ideal_m', 'utilisation', 'force_utilisation', 'traction_share', 'duration_s',
    'finished',
)


@dataclass(frozen=True)
class Box:
    """Ranges of the case parameters; a degenerate range [x, x] fixes one."""

    ranges: Mapping[str, tuple[float, float]]
    driving_share: float = 0.3
    vehicle: bool = False
    drive_duration: float = 8.0  # s of a driving case

    @classmethod
    def from_mapping(cls, data, *, where: str) -> 'Box':
        """Build a box from a mapping (the defaults fill what it leaves out); errors name it."""
        if not isinstance(data, Mapping):
            raise ConfigError(f'{where}: expected a mapping of parameter ranges')
        known = set(DEFAULT_BOX)
        ignored = {'k', 's0', 'v'}  # the design box's entries (config/box_slippery.yaml)
        bad = set(data) - known - ignored
        if bad:
            raise ConfigError(f'{where}: unknown field(s) {sorted(bad)}; known: {sorted(known)}')
        merged = {**DEFAULT_BOX, **{k: v for k, v in data.items() if k in known}}
        ranges = {}
        for name in RANGES:
            r = merged[name]
            if (
                not isinstance(r, (list, tuple)) or len(r) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                           and math.isfinite(x) for x in r)
                or r[0] > r[1]
            ):
                raise ConfigError(f'{where}.{name}: expected [min, max], min <= max, got {r!r}')
            ranges[name] = (float(r[0]), float(r[1]))
        for name in ('mu0', 'A', 'B', 'v0', 'brake_demand', 'drive_demand'):
            if ranges[name][0] <= 0.0:
                raise ConfigError(f'{where}.{name}: the range must be > 0, got {ranges[name]}')
        if ranges['A'][1] > 1.0:
            raise ConfigError(f'{where}.A: mu_inf / mu0 must be <= 1, got {ranges["A"]}')
        for name in ('brake_tau', 'drive_tau', 'encoder_noise'):
            if ranges[name][0] < 0.0:
                raise ConfigError(f'{where}.{name}: the range must be >= 0, got {ranges[name]}')
        share = merged['driving_share']
        if not isinstance(share, (int, float)) or isinstance(share, bool) or not 0 <= share <= 1:
            raise ConfigError(f'{where}.driving_share: expected a share in [0, 1], got {share!r}')
        if not isinstance(merged['vehicle'], bool):
            raise ConfigError(f'{where}.vehicle: expected true or false')
        dd = merged['drive_duration']
        if not isinstance(dd, (int, float)) or isinstance(dd, bool) or not 0 < dd <= 600:
            raise ConfigError(f'{where}.drive_duration: expected (0, 600] s, got {dd!r}')
        return cls(ranges=ranges, driving_share=float(share), vehicle=merged['vehicle'],
                   drive_duration=float(dd))

    def as_dict(self) -> dict:
        """Return the box as its YAML form."""
        return {**{k: list(v) for k, v in self.ranges.items()},
                'driving_share': self.driving_share, 'vehicle': self.vehicle,
                'drive_duration': self.drive_duration}


def case(box: Box, seed: int, k: int) -> dict:
    """Return case ``k``'s parameters: drawn with a generator seeded by (seed, k)."""
    rng = np.random.default_rng([int(seed), int(k)])
    u = rng.random(len(RANGES) + 1)
    c: dict = {'case': int(k), 'kind': 'driving' if u[0] < box.driving_share else 'braking'}
    for j, name in enumerate(RANGES, start=1):
        lo, hi = box.ranges[name]
        c[name] = float(lo + (hi - lo) * u[j])
    return c


def case_scenario(c: Mapping, box: Box):
    """Return the :class:`~sdbm_ros.core.scenario.Scenario` of a case."""
    from .scenario import scenario_from_mapping

    return scenario_from_mapping(scenario_mapping(c, box), where=f'case {c["case"]}')


def scenario_mapping(c: Mapping, box: Box) -> dict:
    """Return a case's scenario as YAML data (what ``sdbm sweep replay`` hands the launcher)."""
    driving = c['kind'] == 'driving'
    torque = c['drive_demand'] if driving else -c['brake_demand']
    data: dict = {
        'name': f'case_{c["case"]}',
        'creep': {'mu0': c['mu0'], 'A': c['A'], 'B': c['B']},
        'initial': {'v': c['v0']},
        'demand': [{'t': 0.0, 'torque': float(torque), 'ramp': 0.2}],
        # a braking case ends at standstill; the longest stop the box allows (mu0 = 0.03 from
        # 45 m/s at the creep-force peak) takes about 200 s
        'end': ({'max_duration': box.drive_duration} if driving
                else {'standstill_hold': 0.5, 'max_duration': 400.0}),
    }
    if box.vehicle:
        data['wheel_positions'] = [0.0, 2.5, 15.0, 17.5]
    return data


def case_setup(c: Mapping, setup, sensors=None):
    """Return (setup, sensors) with the case's actuator time constants and encoder noise."""
    from .sensors import Sensors

    st = replace(setup, brake=replace(setup.brake, tau=c['brake_tau']),
                 drive=replace(setup.drive, tau=c['drive_tau']))
    sens = sensors if sensors is not None else Sensors()
    sens = replace(sens, encoder=replace(sens.encoder, noise=c['encoder_noise']),
                   seed=int(c['case']) + 1)
    return st, sens


def run_case(c: Mapping, box: Box, setup, criteria, sensors=None, estimator=None) -> dict:
    """
    Run one case; return its parameters and figures (one row of the result table).

    ``criteria``: the thresholds (a :class:`sdbm_ros.bag.check.Criteria`: lock_omega, lock_s,
    skid_v_s, settle, v_stop), so that a case is judged as ``sdbm bag check`` judges its bag.
    """
    from .closed_loop import simulate_scenario, simulate_vehicle

    sc = case_scenario(c, box)
    st, sens = case_setup(c, setup, sensors)
    if box.vehicle:
        trs = simulate_vehicle(st, sc, st.vehicle.n, sensors=sens, estimator=estimator)
    else:
        trs = [simulate_scenario(st, sc)]
    return {**dict(c), **figures(trs, sc, st, criteria)}


def run_cases(cases, box: Box, setup, criteria, sensors=None, estimator=None, *,
              engine: str = 'auto') -> list[dict]:
    """
    Run a chunk of cases; return their rows (as :func:`run_case`, case for case).

    One-SDBM cases run on the batch engine (:mod:`sdbm_ros.core.batch`, all the chunk's cases
    as lanes; ``engine='auto'`` compiled when numba is there, ``'python'`` its Python
    functions, ``'scalar'`` :func:`run_case` one by one); whole-vehicle cases on the scalar loop.
    Every row is the same whichever runs it (``test_batch``).
    """
    if engine not in ('auto', 'python', 'scalar'):
        raise ValueError(f"engine must be 'auto', 'python' or 'scalar', got {engine!r}")
    if box.vehicle or engine == 'scalar' or not cases:
        return [run_case(c, box, setup, criteria, sensors, estimator) for c in cases]
    from .batch import simulate_lanes

    scs = [case_scenario(c, box) for c in cases]
    setups = [case_setup(c, setup, sensors)[0] for c in cases]
    trs = simulate_lanes(setups, scs, compiled=None if engine == 'auto' else False)
    return [{**dict(c), **figures([tr], sc, st, criteria)}
            for c, sc, st, tr in zip(cases, scs, setups, trs)]


def figures(trs, sc, setup, crit) -> dict:
    """Return the figures of a run (one trace per SDBM; the worst SDBM's where they differ)."""
    from .track import stop_and_ideal

    p = setup.controller
    lead = trs[0]
    dt = p.Ts
    out: dict = dict.fromkeys(('lockups', 'runaway_skids', 'release_lockouts'), 0)
    slide_err, skid_err, force_u, traction = [], [], [], []
    for tr in trs:
        braking, driving = tr.demand < 0, tr.demand > 0
        above = tr.v > p.v_cutoff
        locked = braking & above & ((tr.omega < crit.lock_omega) | (tr.s > crit.lock_s))
        out['lockups'] += _events(locked)
        out['runaway_skids'] += _events(driving & (tr.v_s < crit.skid_v_s))
        out['release_lockouts'] += _events(tr.mode == 'release_lockout')
        settle = int(round(crit.settle / dt))
        # as bag check: settled, above the cut-off, the loop limiting (not its exit hold)
        sl = _settled(tr.mode == 'slide_protection', settle) & above & (
            tr.T_B_ref < -tr.demand - 0.5)
        if sl.any():
            slide_err.append(float(np.percentile(np.abs(tr.s - tr.s_ref)[sl], 95)))
            fp = _peaks(tr.v[sl], sc.creep, 1.0)
            force_u.append(float(np.mean(tr.f_x[sl] / fp)))
        sk = _settled(tr.mode == 'skid_protection', settle)
        if sk.any():
            skid_err.append(float(np.percentile(np.abs(tr.v_s - tr.v_s_ref)[sk], 95)))
            # the traction the rail gave while skid protection held the wheel
            traction.append(float(np.mean(tr.f_x[sk] / _peaks(tr.v[sk], sc.creep, -1.0))))
    out['slide_p95_error'] = max(slide_err) if slide_err else None
    out['skid_p95_error'] = max(skid_err) if skid_err else None
    out['force_utilisation'] = min(force_u) if force_u else None
    out['traction_share'] = min(traction) if traction else None
    out['duration_s'] = float(lead.t[-1])
    stop, ideal = stop_and_ideal(trs, sc, setup.vehicle, v_stop=crit.v_stop)
    out['stop_m'], out['ideal_m'] = stop, ideal
    out['utilisation'] = ideal / stop if stop and ideal else None
    # a braking case that never reached standstill within its longest duration
    out['finished'] = stop is not None or ideal is None
    return out


def _events(mask: np.ndarray) -> int:
    """Return the number of contiguous intervals of ``mask``."""
    m = np.r_[False, mask, False].astype(np.int8)
    return int(np.sum(np.diff(m) == 1))


def _settled(active: np.ndarray, settle: int) -> np.ndarray:
    """Return ``active`` without the first ``settle`` samples of each of its intervals."""
    keep = active.copy()
    m = np.r_[False, active, False].astype(np.int8)
    for a in np.nonzero(np.diff(m) == 1)[0]:
        keep[a:a + settle] = False
    return keep


def _outside_checks(mode: np.ndarray, Ts: float) -> np.ndarray:
    """Return the samples outside the reference-speed checks and the second after each."""
    win = max(int(round(1.0 / Ts)), 1)
    chk = np.convolve((np.asarray(mode) == 'speed_check').astype(float), np.ones(win))
    return chk[: len(mode)] == 0


def mode_changes(mode: np.ndarray, Ts: float) -> int:
    """Return how often the controller's mode changed, the reference-speed checks left out."""
    m = np.asarray(mode)[_outside_checks(mode, Ts)]
    return int(np.sum(m[1:] != m[:-1]))


def brake_command_activity(T_B_ref: np.ndarray, mode: np.ndarray, Ts: float) -> dict | None:
    """
    Return the brake reference's activity in slide protection (issue #17: a valve's wear).

    Over pairs of consecutive samples both in slide protection, outside the reference-speed
    checks and the second after each (planned releases and the wheel's return): the step from
    one sample to the next, its 99th percentile and maximum [N m], the total variation per
    second of slide protection [N m/s], and the share of those samples with the reference at 0
    (the valve vented).  None without such a pair.  ``sdbm bag check``, ``sdbm analyze vehicle``
    and ``sdbm acceptance`` all read it from here.
    """
    mode = np.asarray(mode)
    T_B_ref = np.asarray(T_B_ref, dtype=float)
    slide = (mode == 'slide_protection') & _outside_checks(mode, Ts)
    both = slide[1:] & slide[:-1]
    step = np.abs(np.diff(T_B_ref))
    both &= np.isfinite(step)  # a sample a recording lost is no step
    if not both.any():
        return None
    st = step[both]
    return {
        'step_p99_Nm': float(np.percentile(st, 99)),
        'step_max_Nm': float(st.max()),
        'total_variation_Nm_per_s': float(st.sum() / (both.sum() * Ts)),
        'at_zero_share': float(np.mean(T_B_ref[1:][both] <= 0.5)),
        'samples': int(both.sum()),
    }


def _peaks(v: np.ndarray, cp: PolachParams, sign: float) -> np.ndarray:
    """Return the creep-force peak (braking, sign +1) or trough (driving) at each speed."""
    grid = np.round(np.maximum(v, 0.05), 1)
    speeds, where = np.unique(grid, return_inverse=True)
    return peaks(speeds, cp, sign=sign)[1][where.reshape(-1)]


def summarise(rows: list[dict], targets: Mapping[str, float] | None = None) -> dict:
    """Return the summary of a result table: counts, percentiles, worst cases, verdicts."""
    t = {**TARGETS, **(targets or {})}

    def col(name, kind=None):
        return np.array([r[name] for r in rows if r[name] is not None
                         and (kind is None or r['kind'] == kind)], dtype=float)

    def worst(name, *, highest=True):
        cand = [r for r in rows if r[name] is not None]
        if not cand:
            return None
        r = (max if highest else min)(cand, key=lambda r: r[name])
        return {'value': r[name], 'case': r['case'],
                'parameters': {k: r[k] for k in PARAM_COLUMNS}}

    util = col('utilisation')
    out: dict[str, Any] = {
        'cases': len(rows),
        'braking': sum(r['kind'] == 'braking' for r in rows),
        'driving': sum(r['kind'] == 'driving' for r in rows),
        'lockups': int(sum(r['lockups'] for r in rows)),
        'runaway_skids': int(sum(r['runaway_skids'] for r in rows)),
        'release_lockouts': int(sum(r['release_lockouts'] for r in rows)),
        'unfinished_stops': int(sum(not r['finished'] for r in rows)),
        'utilisation_p5': float(np.percentile(util, 5)) if util.size else None,
        'utilisation_median': float(np.median(util)) if util.size else None,
        'worst': {
            'slide_p95_error': worst('slide_p95_error'),
            'skid_p95_error': worst('skid_p95_error'),
            'utilisation': worst('utilisation', highest=False),
            'traction_share': worst('traction_share', highest=False),
            'lockups': worst('lockups'),
        },
        'targets': dict(t),
    }
    w: dict[str, Any] = out['worst']
    verdicts = [
        ('no lock-up', out['lockups'], out['lockups'] <= t['max_lockups']),
        ('no runaway skid', out['runaway_skids'], out['runaway_skids'] <= t['max_runaway_skids']),
        ('worst p95 |s - s_R| in slide protection',
         w['slide_p95_error'] and w['slide_p95_error']['value'],
         w['slide_p95_error'] is None or w['slide_p95_error']['value'] <= t['max_slide_p95']),
        ('worst p95 |v_s - v_s,R| in skid protection',
         w['skid_p95_error'] and w['skid_p95_error']['value'],
         w['skid_p95_error'] is None or w['skid_p95_error']['value'] <= t['max_skid_p95']),
        ('adhesion utilisation p5', out['utilisation_p5'],
         out['utilisation_p5'] is None or out['utilisation_p5'] >= t['min_utilisation_p5']),
        ('every stop reached standstill', out['unfinished_stops'], out['unfinished_stops'] == 0),
    ]
    out['verdicts'] = [{'criterion': a, 'value': b, 'passed': bool(c)} for a, b, c in verdicts]
    out['passed'] = all(v['passed'] for v in out['verdicts'])
    return out


#: the pass limits of a Monte Carlo (issue #18's; this package's numbers)
TARGETS = {
    'max_lockups': 0,
    'max_runaway_skids': 0,
    'max_slide_p95': 0.03,
    'max_skid_p95': 0.3,
    'min_utilisation_p5': 0.85,
}
