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

import numpy as np

from .actuators import ActuatorParams, lag_step
from .controller import (
    check_offset,
    controller_step,
    ControllerParams,
    ControllerState,
    ESTIMATE_CHECK_PERIOD_S,
)
from .creep import PolachParams
from .estimator import estimator_step, EstimatorParams
from .scenario import Scenario
from .schedule import LOOP_DELAY_SAMPLES
from .sensors import Encoder, encoder_seed, Radar, Sensors
from .track import RailState, Track
from .vehicle import integrate, kinematics, VehicleParams, VehicleSim, VehicleState


@dataclass(frozen=True)
class SdbmSetup:
    """Everything that defines one SDBM apart from the scenario."""

    vehicle: VehicleParams
    drive: ActuatorParams
    brake: ActuatorParams
    controller: ControllerParams
    loop_delay: int = LOOP_DELAY_SAMPLES  # samples between controller output and actuator input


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
    Run the closed loop for ``duration`` s with ``demand(t)`` [N m].

    With a ``scenario`` the run also stops as the scenario says (standstill hold).  With a
    ``track`` (:class:`sdbm_ros.core.track.Track`) the rail condition is the track's at the
    wheel's position: the distance run (trapezoidal in v, as the plant node integrates it)
    minus ``position_offset`` [m behind the vehicle's front].
    """
    p = setup.controller
    dt = p.Ts
    vp = setup.vehicle
    x = VehicleState.rolling(v0, vp)
    cst = ControllerState()
    fifo = deque([(0.0, 0.0)] * setup.loop_delay)
    T_D = T_B = 0.0
    h = None
    rows, modes, refs = [], [], []
    n = int(round(duration / dt))
    stopped_since = None
    pos = 0.0
    positions = []
    for i in range(n + 1):
        t = i * dt
        if track is not None:
            creep = track.creep_at(pos - position_offset)
        k = kinematics(x, vp, creep)
        positions.append(pos)
        dem = demand(t)
        # the wheel's speed and the torques applied over the last interval (the force estimate)
        out, cst = controller_step(cst, dem, x.v, k.s, k.v_s, p, wheel=(x.omega, T_D, T_B))
        fifo.append((out.T_D_ref, out.T_B_ref))
        ref_d, ref_b = fifo.popleft()
        T_D = lag_step(T_D, ref_d, dt, setup.drive)  # eq. (19)
        T_B = lag_step(T_B, ref_b, dt, setup.brake)  # eq. (20)
        rows.append((t, x.v, x.omega, k.v_s, k.s, k.f_x, dem, out.T_D_ref, out.T_B_ref, T_D, T_B))
        modes.append(out.mode)
        refs.append((out.s_ref, out.v_s_ref))
        if scenario is not None:
            if x.v <= scenario.v_stop:
                stopped_since = t if stopped_since is None else stopped_since
            else:
                stopped_since = None
            if scenario.is_finished(t, x.v, stopped_since):
                break
        v_before = x.v
        x, info = integrate(x, T_D, T_B, dt, vp, creep, h0=h)
        h = info.h_next
        pos += 0.5 * (v_before + x.v) * dt
    a = np.asarray(rows)
    cols = {f.name: a[:, j] for j, f in enumerate(fields(Trace)) if f.name in _SAMPLED}
    r = np.asarray(refs)
    return Trace(
        **cols,
        mode=np.asarray(modes),
        x=np.asarray(positions) - position_offset,
        s_ref=r[:, 0],
        v_s_ref=r[:, 1],
    )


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
    csts = [ControllerState(check_clock=check_offset(i + 1, p)) for i in range(n)]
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
