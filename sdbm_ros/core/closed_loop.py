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
from dataclasses import dataclass, fields

import numpy as np

from .actuators import ActuatorParams, lag_step
from .controller import controller_step, ControllerParams, ControllerState
from .creep import PolachParams
from .scenario import Scenario
from .schedule import LOOP_DELAY_SAMPLES
from .vehicle import integrate, kinematics, VehicleParams, VehicleState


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
    rows, modes = [], []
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
        out, cst = controller_step(cst, dem, x.v, k.s, k.v_s, p)
        fifo.append((out.T_D_ref, out.T_B_ref))
        ref_d, ref_b = fifo.popleft()
        T_D = lag_step(T_D, ref_d, dt, setup.drive)  # eq. (19)
        T_B = lag_step(T_B, ref_b, dt, setup.brake)  # eq. (20)
        rows.append((t, x.v, x.omega, k.v_s, k.s, k.f_x, dem, out.T_D_ref, out.T_B_ref, T_D, T_B))
        modes.append(out.mode)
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
    cols = {f.name: a[:, j] for j, f in enumerate(fields(Trace)) if f.name not in ('mode', 'x')}
    return Trace(**cols, mode=np.asarray(modes), x=np.asarray(positions) - position_offset)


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
