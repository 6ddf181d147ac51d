"""
Driver scenarios: rail condition, initial speed and the torque demand over time.

A scenario file (YAML)::

    name: fig6
    creep: {mu0: 0.1, A: 0.4, B: 0.6, KA: 250.0, KS: 100.0}
    initial: {v: 0.0}
    demand:            # T_des = T_D,des - T_B,des [N m], from time t [s]
      - {t: 0.0, torque: 4000.0}
      - {t: 10.0, torque: -4000.0}
      - {t: 20.0, torque: -2000.0, ramp: 1.0}   # optional: reach it linearly within 1 s
    end: {standstill_hold: 2.0, max_duration: 60.0}

``creep`` may also be the name of a shipped set (``creep: fig6``); ``track: NAME|FILE``
names rail conditions along the line instead (:mod:`sdbm_ros.core.track`), and
``wheel_positions: [0.0, 2.5, ...]`` places the SDBMs along the vehicle [m behind its
front; SDBM i gets entry i, cycled], so the leading wheel meets a patch first.  The run
ends ``standstill_hold`` seconds after the vehicle stopped under a braking
demand, or at ``max_duration``.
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
from .creep import NAMED_SETS, PolachParams
from .errors import ConfigError


@dataclass(frozen=True)
class DemandStep:
    """One step of the demand: from time t [s], torque [N m], optionally ramped."""

    t: float  # s, start of the step
    torque: float  # N m, T_D,des - T_B,des
    ramp: float = 0.0  # s, linear ramp from the previous value (0 = step)


@dataclass(frozen=True)
class Scenario:
    """A driver scenario: rail condition (or track), initial speed, demand, end conditions."""

    name: str
    creep: PolachParams
    v0: float  # m/s, initial vehicle speed (wheel rolling)
    demand: tuple[DemandStep, ...]
    standstill_hold: float = 2.0  # s
    max_duration: float = 60.0  # s
    v_stop: float = 0.01  # m/s, counts as standstill
    source: str = ''  # the file it came from
    track: object = None  # a sdbm_ros.core.track.Track: rail conditions along the line, or None
    wheel_positions: tuple[float, ...] = ()  # m behind the vehicle's front, per SDBM (cycled)

    def wheel_position(self, index: int) -> float:
        """Return the position [m behind the front] of SDBM ``index`` (1-based)."""
        if not self.wheel_positions:
            return 0.0
        return self.wheel_positions[(index - 1) % len(self.wheel_positions)]

    @functools.cached_property
    def demand_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the demand's steps as arrays: start times [s], torques [N m], ramps [s]."""
        return _table(self.demand)

    def demand_at(self, t: float) -> float:
        """T_des(t) [N m]: piecewise constant, with optional linear ramps."""
        ts, tq, rp = self.demand_table
        return demand_from_table(t, ts, tq, rp)

    def is_finished(self, t: float, v: float, stopped_since: float | None) -> bool:
        """Return True when the scenario has ended (standstill hold or max duration)."""
        return scenario_finished(
            t, math.nan if stopped_since is None else stopped_since, self.max_duration,
            self.standstill_hold, self.demand_at(t),
        )


def _table(steps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (start times, torques, ramps) of demand steps as float arrays."""
    return (
        np.array([float(st.t) for st in steps]),
        np.array([float(st.torque) for st in steps]),
        np.array([float(st.ramp) for st in steps]),
    )


def demand_from_table(t: float, ts, tq, rp) -> float:
    """T_des(t) [N m] from the steps' arrays (:attr:`Scenario.demand_table`)."""
    prev = 0.0
    val = 0.0
    for j in range(len(ts)):
        if t < ts[j]:
            break
        if rp[j] > 0.0 and t < ts[j] + rp[j]:
            return float(prev + (tq[j] - prev) * (t - ts[j]) / rp[j])
        val = prev = float(tq[j])
    return val


def scenario_finished(
    t: float, stopped_since: float, max_duration: float, hold: float, demand: float
) -> bool:
    """Return True at a scenario's end: its longest duration, or a standstill held ``hold`` s."""
    if t >= max_duration:
        return True
    return not math.isnan(stopped_since) and demand < 0.0 and t - stopped_since >= hold


def scenario_from_mapping(data, *, where: str) -> Scenario:
    """Build a Scenario from a YAML mapping; every error names the file and field."""
    if not isinstance(data, Mapping):
        raise ConfigError(
            f'{where}: a scenario must be a mapping with name, creep, initial, demand, end'
        )
    unknown = set(data) - {
        'name',
        'creep',
        'track',
        'wheel_positions',
        'initial',
        'demand',
        'end',
        'description',
    }
    if unknown:
        raise ConfigError(f'{where}: unknown field(s) {sorted(unknown)}')
    name = str(data.get('name', Path(where).stem))
    track = None
    if 'track' in data:
        from .track import load_track

        if 'creep' in data:
            raise ConfigError(
                f"{where}: give either 'creep' (one rail condition) or 'track', not both"
            )
        spec = data['track']
        if not isinstance(spec, str):
            raise ConfigError(f'{where}.track: expected a track name or file, got {spec!r}')
        if spec.endswith(('.yaml', '.yml')) and not Path(spec).is_absolute():
            spec = str(Path(where).parent / spec)
        try:
            track = load_track(spec)
        except ConfigError as exc:
            raise ConfigError(f'{where}.track: {exc}') from None
        data = {**data, 'creep': track.segments[0].creep.as_dict()}
    pos = data.get('wheel_positions', [])
    if not isinstance(pos, list) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
        for x in pos
    ):
        raise ConfigError(f'{where}.wheel_positions: expected a list of distances >= 0 [m]')
    if 'creep' not in data:
        raise ConfigError(f"{where}: missing field 'creep' (or 'track')")
    creep = data['creep']
    if isinstance(creep, str):
        if creep not in NAMED_SETS:
            raise ConfigError(f'{where}.creep: unknown set {creep!r}; known: {sorted(NAMED_SETS)}')
        cp = NAMED_SETS[creep]
    else:
        cp = PolachParams.from_mapping(creep, where=f'{where}.creep')
    init = data.get('initial', {})
    if not isinstance(init, Mapping):
        raise ConfigError(f'{where}.initial: expected a mapping like {{v: 0.0}}')
    v0 = number_field(init, 'v', f'{where}.initial', default=0.0, lo=0.0)
    dem = data.get('demand')
    if not isinstance(dem, list) or not dem:
        raise ConfigError(
            f'{where}.demand: expected a non-empty list of {{t: .., torque: ..}} steps'
        )
    steps = []
    for i, st in enumerate(dem):
        w = f'{where}.demand[{i}]'
        if not isinstance(st, Mapping):
            raise ConfigError(f'{w}: expected a mapping {{t: .., torque: ..[, ramp: ..]}}')
        bad = set(st) - {'t', 'torque', 'ramp'}
        if bad:
            raise ConfigError(f'{w}: unknown field(s) {sorted(bad)}')
        steps.append(
            DemandStep(
                t=number_field(st, 't', w, lo=0.0),
                torque=number_field(st, 'torque', w),
                ramp=number_field(st, 'ramp', w, default=0.0, lo=0.0),
            )
        )
        if i and steps[-1].t <= steps[-2].t:
            raise ConfigError(f'{w}.t: step times must increase, {steps[-1].t} <= {steps[-2].t}')
    end = data.get('end', {})
    if not isinstance(end, Mapping):
        raise ConfigError(
            f'{where}.end: expected a mapping like {{standstill_hold: 2.0, max_duration: 60.0}}'
        )
    bad = set(end) - {'standstill_hold', 'max_duration', 'v_stop'}
    if bad:
        raise ConfigError(f'{where}.end: unknown field(s) {sorted(bad)}')
    return Scenario(
        name=name,
        creep=cp,
        v0=v0,
        demand=tuple(steps),
        standstill_hold=number_field(end, 'standstill_hold', f'{where}.end', default=2.0, lo=0.0),
        max_duration=number_field(
            end, 'max_duration', f'{where}.end', default=60.0, positive=True
        ),
        v_stop=number_field(end, 'v_stop', f'{where}.end', default=0.01, positive=True),
        track=track,
        wheel_positions=tuple(float(x) for x in pos),
    )


def scenario_dir() -> Path:
    """Return the folder of the shipped scenarios (config/scenarios)."""
    return package_share() / 'config' / 'scenarios'


def shipped_scenarios() -> list[str]:
    """Return the names of the shipped scenarios."""
    return sorted(p.stem for p in scenario_dir().glob('*.yaml'))


def load_scenario(spec: str | os.PathLike) -> Scenario:
    """Load a shipped scenario by name (``fig6``) or any scenario file."""
    p = shipped_or_file(spec, 'scenarios', 'scenario')
    sc = scenario_from_mapping(load_yaml(p), where=str(p))
    return dataclasses.replace(sc, source=str(p.resolve()))


def node_overrides(
    sc: Scenario,
    scenario_ref: str,
    *,
    sim_time: bool,
    real_time_factor: float = 1.0,
    record: bool = False,
    vehicle: dict | None = None,
) -> dict[str, dict]:
    """
    Return the node parameters a scenario run needs, as ``{node: {name: value}}`` (flat names).

    The one place where a scenario reaches the nodes: the plant gets the
    scenario's rail condition and initial speed, the driver the scenario
    itself, and every node its timing mode (``publish_clock`` for the plant,
    ``lockstep`` for the others in simulated time).  ``sdbm launch`` and
    launch/sdbm.launch.py both use it.

    ``vehicle``: a whole vehicle (``sdbm launch --vehicle``), as ``{'sdbms': n, 'plant': the
    plant section's resolved values, 'estimate': bool, 'radar': bool}``: the vehicle simulator
    takes the plant's part (with the plant section's vehicle, creep and limits: one file
    describes one vehicle) and the scenario's wheel positions; the estimator gets the vehicle;
    the controllers read the estimate when ``estimate``.
    """
    creep = {f'creep.{k}': float(v) for k, v in sc.creep.as_dict().items()}
    track = getattr(sc.track, 'source', '') if sc.track is not None else ''
    sim = {
        **creep,
        'track': track,
        'initial_v': float(sc.v0),
        'publish_clock': bool(sim_time),
        'real_time_factor': float(real_time_factor),
        'wait_for_recorder': bool(record and sim_time),
    }
    out: dict[str, dict] = {
        'plant': sim,
        'driver': {'scenario': str(scenario_ref), 'lockstep': bool(sim_time)},
    }
    for n in ('brake', 'drive', 'controller'):
        out[n] = {'lockstep': bool(sim_time)}
    if vehicle is not None:
        from .param_specs import VEHICLE_SHARED

        nv = int(vehicle['sdbms'])
        shared = {k: vehicle['plant'][k] for k in VEHICLE_SHARED}
        del out['plant']
        out['vehicle'] = {
            **shared,
            **sim,
            'sdbms': nv,
            'wheel_positions': [float(sc.wheel_position(i)) for i in range(1, nv + 1)],
            'sensors.radar.enabled': bool(vehicle.get('radar', False)),
        }
        out['estimator'] = {
            **{
                k: v
                for k, v in shared.items()
                if k
                in ('rate_hz', 'vehicle.M', 'vehicle.n', 'vehicle.R', 'vehicle.lam', 'vehicle.k')
            },
            'sdbms': nv,
            'lockstep': bool(sim_time),
            'radar': bool(vehicle.get('radar', False)),
        }
        out['driver']['plant'] = '/vehicle/vehicle'
        out['controller']['speed_source'] = 'estimate' if vehicle.get('estimate') else 'plant'
        if vehicle.get('estimate'):
            # measured speeds: the reference-speed check (the offline vehicle loop does the same)
            from .controller import ESTIMATE_CHECK_PERIOD_S

            out['controller']['check_period'] = ESTIMATE_CHECK_PERIOD_S
    return out


def ros_params_sections(over: dict[str, dict]) -> dict:
    """``node_overrides`` as a ROS 2 parameter file body (``/**/node: ros__parameters:``)."""
    return {f'/**/{n}': {'ros__parameters': dict(v)} for n, v in over.items()}
