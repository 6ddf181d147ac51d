"""
The whole SDBM in one loop, offline: plant, actuators, controller, driver.

This is the same core code the nodes run, in the same order and with the
same sample rate; the topic pipeline is represented by ``loop_delay``
samples of delay between the controller's torque reference and the
actuators.  The node graph has exactly one
(:data:`sdbm_ros.core.schedule.LOOP_DELAY_SAMPLES`: the plant latches the
torques that answer its previous sample), and in simulated time a graph run
equals this loop bit for bit.
Used by the design tool (steady-state error of the nonlinear loop), by
sweeps, and by tests as the reference for what the nodes must show.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields, replace
import math
import numbers

import numpy as np

from .actuators import ActuatorParams, lag_step
from .controller import (
    check_offset,
    controller_step,
    ControllerParams,
    ControllerState,
    ESTIMATE_CHECK_PERIOD_S,
    MODES,
)
from .creep import PolachParams
from .estimator import estimator_step, EstimatorParams
from .scenario import _table, demand_from_table, DemandStep, Scenario, scenario_finished
from .schedule import LOOP_DELAY_SAMPLES
from .sensors import Encoder, encoder_seed, Radar, Sensors
from .track import creep_at_rows, creep_rows, RailState, Track
from .vehicle import (
    advance_wheel, Tolerances, VehicleParams, VehicleSim, wheel_kinematics,
)


@dataclass(frozen=True)
class SdbmSetup:
    """Everything that defines one SDBM apart from the scenario."""

    vehicle: VehicleParams
    drive: ActuatorParams
    brake: ActuatorParams
    controller: ControllerParams
    loop_delay: int = LOOP_DELAY_SAMPLES  # samples between controller output and actuator input
    tolerances: Tolerances = Tolerances()  # the plant integrator's


@dataclass
class Trace:
    """Sampled signals of a closed-loop run (one row per controller sample)."""

    t: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    v_s: np.ndarray
    s: np.ndarray
    f_x: np.ndarray
    demand: np.ndarray
    T_D_ref: np.ndarray
    T_B_ref: np.ndarray
    T_D: np.ndarray
    T_B: np.ndarray
    mode: np.ndarray  # str
    x: np.ndarray | None = None  # the wheel's position along the track [m]
    v_est: np.ndarray | None = None  # the estimator's reference speed, if it ran [m/s]
    R_omega_meas: np.ndarray | None = None  # the wheel-speed sensor's reading, if any [m/s]
    s_ref: np.ndarray | None = None  # the creepage reference the controller used [-]
    v_s_ref: np.ndarray | None = None  # the creep-velocity reference it used [m/s]


#: the Trace fields every loop samples, in row order
_SAMPLED = tuple(f.name for f in fields(Trace))[:11]


#: the columns :func:`run_lane` records, one row per controller sample (``mode``: the index in
#: :data:`sdbm_ros.core.controller.MODES`; ``x``: the wheel's position)
LANE_COLUMNS = (*_SAMPLED, 'mode', 'x', 's_ref', 'v_s_ref')


def run_lane(setup, cst, rail, demand, v0, n, end, position_offset, rec):
    """
    One SDBM's closed loop for up to ``n`` + 1 samples: the sequence of one sample, once.

    Each sample: the rail under the wheel, its kinematics (eqs. 3-4), the driver's demand, the
    controller (:func:`~sdbm_ros.core.controller.controller_step`), ``setup.loop_delay``
    samples of delay, the actuators (eqs. 19-20), then the plant over the interval (eqs. 1-2,
    :func:`~sdbm_ros.core.vehicle.advance_wheel`) and the distance run.  ``rail``: (starts,
    transitions, creep rows) of :func:`~sdbm_ros.core.track.creep_rows`; ``demand``: (start
    times, torques, ramps) of :attr:`~sdbm_ros.core.scenario.Scenario.demand_table`; ``end``:
    (v_stop, max_duration, standstill_hold) of the scenario.  Writes :data:`LANE_COLUMNS`
    into ``rec`` (at least n + 1 rows) and returns (rows written, controller state).

    :func:`simulate` runs it as it stands, one lane; the batch engine
    (:mod:`sdbm_ros.core.batch`) compiles this very function and runs it for many lanes.
    """
    p = setup.controller
    dt = p.Ts
    vp = setup.vehicle
    starts, trans, rows = rail
    dem_t, dem_q, dem_r = demand
    v_stop, max_t, hold = end
    v = float(v0)
    w = v / vp.R  # rolling
    delay = setup.loop_delay
    fifo = np.zeros((max(delay, 1), 2))
    head = 0
    T_D = T_B = 0.0
    h = 0.0
    stopped = math.nan
    pos = 0.0
    tol = setup.tolerances
    k = 0
    for i in range(n + 1):
        t = i * dt
        cp = creep_at_rows(pos - position_offset, starts, trans, rows)
        v_s, s, f_x = wheel_kinematics(v, w, vp, cp)
        dem = demand_from_table(t, dem_t, dem_q, dem_r)
        # the wheel's speed and the torques applied over the last interval (the force estimate)
        out, cst = controller_step(cst, dem, v, s, v_s, p, True, True, (w, T_D, T_B))
        if delay > 0:
            ref_d, ref_b = float(fifo[head, 0]), float(fifo[head, 1])
            fifo[head, 0], fifo[head, 1] = out.T_D_ref, out.T_B_ref
            head = (head + 1) % delay
        else:
            ref_d, ref_b = out.T_D_ref, out.T_B_ref
        T_D = lag_step(T_D, ref_d, dt, setup.drive)  # eq. (19)
        T_B = lag_step(T_B, ref_b, dt, setup.brake)  # eq. (20)
        r = rec[i]
        r[0], r[1], r[2], r[3], r[4], r[5] = t, v, w, v_s, s, f_x
        r[6], r[7], r[8], r[9], r[10] = dem, out.T_D_ref, out.T_B_ref, T_D, T_B
        r[11], r[12], r[13], r[14] = out.mode_id, pos - position_offset, out.s_ref, out.v_s_ref
        k = i + 1
        if v <= v_stop:
            stopped = t if math.isnan(stopped) else stopped
        else:
            stopped = math.nan
        if scenario_finished(t, stopped, max_t, hold, dem):
            break
        v_before = v
        v, w, _, _, h, _ = advance_wheel(v, w, max(T_D, 0.0), max(T_B, 0.0), dt, vp, cp, h, tol,
                                         0.0)
        pos += 0.5 * (v_before + v) * dt
    return k, cst


def lane_inputs(creep: PolachParams, demand, *, duration: float, dt: float,
                scenario: Scenario | None = None, track=None):
    """Return (rail, demand table, end, n) of :func:`run_lane` for a run as :func:`simulate`."""
    if track is not None:
        rail = track.rows
    else:
        rail = creep_rows([-math.inf], [0.0], [creep])
    if isinstance(demand, numbers.Real):
        table = _table([DemandStep(t=0.0, torque=float(demand))])
    elif isinstance(getattr(demand, '__self__', None), Scenario):
        table = demand.__self__.demand_table  # a scenario's demand_at
    elif isinstance(demand, Scenario):
        table = demand.demand_table
    else:
        raise TypeError('simulate: demand is a number [N m] or a scenario (or its demand_at)')
    if scenario is not None:
        end = (scenario.v_stop, scenario.max_duration, scenario.standstill_hold)
    else:
        end = (0.01, math.inf, math.inf)
    return rail, table, end, int(round(duration / dt))


def trace_of(rec: np.ndarray, k: int) -> Trace:
    """Return the :class:`Trace` of the first ``k`` rows :func:`run_lane` wrote."""
    a = rec[:k]
    col = {c: a[:, j] for j, c in enumerate(LANE_COLUMNS)}
    return Trace(
        **{c: col[c].copy() for c in _SAMPLED},
        mode=np.asarray(MODES)[col['mode'].astype(int)],
        x=col['x'].copy(),
        s_ref=col['s_ref'].copy(),
        v_s_ref=col['v_s_ref'].copy(),
    )


def simulate(
    setup: SdbmSetup,
    creep: PolachParams,
    demand,
    *,
    v0: float,
    duration: float,
    scenario: Scenario | None = None,
    track=None,
    position_offset: float = 0.0,
) -> Trace:
    """
    Run the closed loop for ``duration`` s with ``demand`` [N m] (a number, or a scenario's).

    With a ``scenario`` the run also stops as the scenario says (standstill hold).  With a
    ``track`` (:class:`sdbm_ros.core.track.Track`) the rail condition is the track's at the
    wheel's position: the distance run (trapezoidal in v, as the plant node integrates it)
    minus ``position_offset`` [m behind the vehicle's front].  One lane of :func:`run_lane`.
    """
    dt = setup.controller.Ts
    rail, table, end, n = lane_inputs(creep, demand, duration=duration, dt=dt,
                                      scenario=scenario, track=track)
    rec = np.empty((n + 1, len(LANE_COLUMNS)))
    k, _ = run_lane(setup, ControllerState(), rail, table, v0, n, end, position_offset, rec)
    return trace_of(rec, k)


def simulate_scenario(setup: SdbmSetup, sc: Scenario, index: int = 1) -> Trace:
    """Run a scenario offline; ``index``: which SDBM of the vehicle (its wheel position)."""
    return simulate(
        setup,
        sc.creep,
        sc.demand_at,
        v0=sc.v0,
        duration=sc.max_duration,
        scenario=sc,
        track=sc.track,
        position_offset=sc.wheel_position(index),
    )


def simulate_vehicle(
    setup: SdbmSetup,
    sc: Scenario,
    n: int,
    *,
    sensors: Sensors | None = None,
    estimator: EstimatorParams | None = None,
) -> list[Trace]:
    """
    Run a whole vehicle offline: one body, ``n`` SDBMs, each with its own wheel and loop.

    The body carries the mean creep force of the wheels (:func:`integrate_wheels`); each SDBM
    sits at the scenario's wheel position on its track, and sliding wheels condition the rail
    for the ones behind (:class:`sdbm_ros.core.track.RailState`).  With ``sensors`` every tick
    also samples the encoders and the radar; with ``estimator`` the controllers see the
    estimator's reference speed and the creepage from the measured wheel speeds instead of the
    true ones (the true ones stay in the traces).  Returns one trace per SDBM.
    """
    p = setup.controller
    dt = p.Ts
    vp = setup.vehicle
    if estimator is not None and sensors is None:
        sensors = Sensors()
    rail = RailState(sc.track) if isinstance(sc.track, Track) else None
    offsets = [sc.wheel_position(i) for i in range(1, n + 1)]
    sim = VehicleSim(vp, n, sc.v0, sc.creep, rail, offsets)
    if estimator is not None and p.check_period <= 0:
        # the controllers see measured speeds: the reference-speed check is on (as the graph's
        # controllers get it with speed_source = estimate, core.scenario.node_overrides)
        p = replace(p, check_period=ESTIMATE_CHECK_PERIOD_S)
    csts = [ControllerState(check_clock=check_offset(k, p), sdbm_index=k) for k in range(1, n + 1)]
    fifos = [deque([(0.0, 0.0)] * setup.loop_delay) for _ in range(n)]
    T_D = [0.0] * n
    T_B = [0.0] * n
    encs = (
        [
            Encoder(sensors.encoder, dt, encoder_seed(sensors.seed, i + 1), sim.ws[i])
            for i in range(n)
        ]
        if sensors is not None
        else None
    )
    radar = Radar(sensors.radar, dt, sensors.seed * 1000) if sensors is not None else None
    v_est = None
    est_prev = None
    meas_prev = None
    rows: list[list] = [[] for _ in range(n)]
    modes: list[list] = [[] for _ in range(n)]
    extra: list[list] = [[] for _ in range(n)]
    steps = int(round(sc.max_duration / dt))
    stopped_since = None
    for k in range(steps + 1):
        t = k * dt
        v, ws, pos = sim.v, sim.ws, sim.pos
        kins = sim.kinematics()
        dem = sc.demand_at(t)
        meas_w = [encs[i].sample(t, sim.angles[i], ws[i]) for i in range(n)] if encs else None
        meas = [w * vp.R for w in meas_w] if meas_w is not None else None
        if radar is not None:
            r = radar.sample(v)
        if estimator is not None:
            # the torques of the last interval: the actuators' outputs of the previous sample
            est = estimator_step(
                v_est,
                meas,
                dem,
                r,
                estimator,
                dt,
                torques=list(zip(T_D, T_B)),
                wheel_prev=meas_prev,
                vehicle=vp,
                prev=est_prev,
            )
            est_prev = est
            v_est = est.v_ref
            meas_prev = meas
        for i in range(n):
            if estimator is not None:
                v_c, s_c, vs_c = est.v_ref, est.s[i], est.v_s[i]
            else:
                v_c, s_c, vs_c = v, kins[i].s, kins[i].v_s
            # the wheel speed the controller measures: the sensor's with the estimator (a real
            # WSP), else the true one (the paper's controller reads the simulator)
            w_c = meas_w[i] if (estimator is not None and meas_w is not None) else ws[i]
            out, csts[i] = controller_step(
                csts[i], dem, v_c, s_c, vs_c, p, wheel=(w_c, T_D[i], T_B[i])
            )
            fifos[i].append((out.T_D_ref, out.T_B_ref))
            ref_d, ref_b = fifos[i].popleft()
            T_D[i] = lag_step(T_D[i], ref_d, dt, setup.drive)  # eq. (19)
            T_B[i] = lag_step(T_B[i], ref_b, dt, setup.brake)  # eq. (20)
            kn = kins[i]
            rows[i].append(
                (t, v, ws[i], kn.v_s, kn.s, kn.f_x, dem, out.T_D_ref, out.T_B_ref, T_D[i], T_B[i])
            )
            modes[i].append(out.mode)
            extra[i].append(
                (
                    pos - offsets[i],
                    v_est if estimator is not None else np.nan,
                    meas[i] if meas is not None else np.nan,
                    out.s_ref,
                    out.v_s_ref,
                )
            )
        if v <= sc.v_stop:
            stopped_since = t if stopped_since is None else stopped_since
        else:
            stopped_since = None
        if sc.is_finished(t, v, stopped_since):
            break
        sim.advance(T_D, T_B, dt, kins)
    out_traces = []
    for i in range(n):
        a = np.asarray(rows[i])
        e = np.asarray(extra[i])
        cols = {f.name: a[:, j] for j, f in enumerate(fields(Trace)) if f.name in _SAMPLED}
        out_traces.append(
            Trace(
                **cols,
                mode=np.asarray(modes[i]),
                x=e[:, 0],
                v_est=e[:, 1] if estimator is not None else None,
                R_omega_meas=e[:, 2] if sensors is not None else None,
                s_ref=e[:, 3],
                v_s_ref=e[:, 4],
            )
        )
    return out_traces
