"""
Open-loop runs with constant torque: the phase portrait of section 4, Fig. 5.

The second-order system (1) and (10) (equivalently (1)-(2)) is integrated
with :func:`sdbm_ros.core.vehicle.integrate` from v = 20 m/s, v_s = 0, with
one torque held constant.  Each run is classified:

* ``stable``          the operating point never left the rising branch of
                      the creep-force curve (standstill reached when
                      braking, horizon or v_max reached when driving);
* ``unstable``        it crossed onto the falling branch during the initial
                      transient, before the creep velocity had settled;
* ``unstable_later``  it first settled on the rising branch and crossed
                      later, because mu falls with the creep velocity (eq. 13)
                      as the speed changes.

"On the falling branch" is decided by the sign of the full curve's slope
d f_x / d s at the current speed (:func:`creep_force_curve_slope`): a
negative slope is a positive sigma(v) in eq. (33), an unstable pole (36).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .creep import creep_force_curve_slope, PolachParams
from .vehicle import integrate, kinematics, VehicleParams, VehicleState

#: The paper's Fig. 5 case.
FIG5_VEHICLE = VehicleParams(M=30000.0, n=4, R=0.46, k=1.0, lam=1.1)
FIG5_BRAKE_TORQUES = (1000.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0)  # N m
FIG5_DRIVE_TORQUES = (1000.0, 2000.0, 2500.0, 3000.0, 3500.0)  # N m


@dataclass
class PhaseRun:
    """One constant-torque run. Arrays are sampled every ``dt`` s."""

    T_D: float
    T_B: float
    t: np.ndarray
    v: np.ndarray
    v_s: np.ndarray
    s: np.ndarray
    f_x: np.ndarray
    outcome: str = 'stable'
    onset_time: float | None = None  # s, first crossing onto the falling branch
    onset_v: float | None = None  # m/s, vehicle speed at the crossing
    settle_time: float | None = None  # s, when |dv_s/dt| first fell below the threshold
    end: str = ''  # standstill | horizon | v_max | wheel_locked | skid

    @property
    def mode(self) -> str:
        """Return 'braking' or 'driving'."""
        return 'braking' if self.T_B > 0.0 else 'driving'

    @property
    def torque(self) -> float:
        """Return the constant torque of the run [N m]."""
        return self.T_B if self.T_B > 0.0 else self.T_D

    def summary(self) -> dict:
        """Return the run as one row of the stability table."""
        return {
            'mode': self.mode,
            'torque_Nm': self.torque,
            'outcome': self.outcome,
            'onset_time_s': self.onset_time,
            'onset_v_mps': self.onset_v,
            'end': self.end,
            'end_time_s': float(self.t[-1]),
            'end_v_mps': float(self.v[-1]),
            'end_v_s_mps': float(self.v_s[-1]),
        }


def run_constant_torque(
    T_D: float,
    T_B: float,
    vp: VehicleParams,
    cp: PolachParams,
    *,
    v0: float = 20.0,
    v_s0: float = 0.0,
    dt: float = 0.01,
    horizon: float = 200.0,
    v_max: float = 100.0,
    v_s_skid: float = 15.0,
    settle_rate: float = 0.1,
    v_stop: float = 1e-3,
) -> PhaseRun:
    """
    Integrate with T_D, T_B [N m] held constant and classify the run.

    Inputs (the others as named):
    v0, v_s0 : initial vehicle and creep velocity [m/s] (paper: 20, 0)
    dt : sampling interval of the returned arrays [s] (the integrator substeps)
    horizon : longest run [s]; v_max: stop driving runs at this speed [m/s]
    v_s_skid : |v_s| [m/s] at which a driving run counts as skidding and stops
    settle_rate : |dv_s/dt| [m/s^2] below which the creep velocity counts as settled
    v_stop : speed [m/s] that counts as standstill

    """
    x = VehicleState.from_creep_velocity(v0, v_s0, vp)
    rows = [(0.0, x.v, *_kin(x, vp, cp))]
    h = None
    n_max = int(round(horizon / dt))
    end = 'horizon'
    for i in range(1, n_max + 1):
        x, info = integrate(x, T_D, T_B, dt, vp, cp, h0=h)
        h = info.h_next
        k = _kin(x, vp, cp)
        rows.append((i * dt, x.v, *k))
        if x.v <= v_stop:
            end = 'standstill'
            break
        if T_D > 0.0 and abs(k[0]) >= v_s_skid:
            end = 'skid'
            break
        if x.v >= v_max:
            end = 'v_max'
            break
    arr = np.asarray(rows)
    run = PhaseRun(
        T_D=T_D,
        T_B=T_B,
        t=arr[:, 0],
        v=arr[:, 1],
        v_s=arr[:, 2],
        s=arr[:, 3],
        f_x=arr[:, 4],
        end=end,
    )
    _classify(run, cp, settle_rate)
    if end == 'standstill' and run.outcome != 'stable':
        run.end = 'wheel_locked'
    return run


def _kin(x: VehicleState, vp: VehicleParams, cp: PolachParams) -> tuple[float, float, float]:
    k = kinematics(x, vp, cp)
    return k.v_s, k.s, k.f_x


def _classify(run: PhaseRun, cp: PolachParams, settle_rate: float) -> None:
    slope = creep_force_curve_slope(run.s, run.v, cp)
    # only judge where eq. (4) is meaningful: well above the regularisation speed
    falling = (slope < 0.0) & (run.v > 0.5)
    dvs = np.gradient(run.v_s, run.t) if run.t.size > 2 else np.zeros_like(run.t)
    settled = np.nonzero(np.abs(dvs) < settle_rate)[0]
    run.settle_time = float(run.t[settled[0]]) if settled.size else None
    idx = np.nonzero(falling)[0]
    if idx.size == 0:
        run.outcome = 'stable'
        return
    i = int(idx[0])
    run.onset_time = float(run.t[i])
    run.onset_v = float(run.v[i])
    # "first stable": settled on the rising branch for at least a second before the crossing
    if run.settle_time is not None and run.onset_time > run.settle_time + 1.0:
        run.outcome = 'unstable_later'
    else:
        run.outcome = 'unstable'


def fig5_runs(
    cp: PolachParams,
    vp: VehicleParams = FIG5_VEHICLE,
    *,
    brake=FIG5_BRAKE_TORQUES,
    drive=FIG5_DRIVE_TORQUES,
    **kw,
) -> list[PhaseRun]:
    """All runs of Fig. 5: each brake torque with T_D = 0, each drive torque with T_B = 0."""
    runs = [run_constant_torque(0.0, float(tb), vp, cp, **kw) for tb in brake]
    runs += [run_constant_torque(float(td), 0.0, vp, cp, **kw) for td in drive]
    return runs


def quasi_static_limit(v: float, vp: VehicleParams, cp: PolachParams) -> float:
    """
    Return the largest constant brake (or drive) torque [N m] the rail carries at ``v``.

    With v_s constant the wheel decelerates with the vehicle, R domega/dt =
    dv/dt; eqs. (1)-(2) with I_C from eq. (9) then give
    T = (k + lambda - 1) Q R f_x, Q = M g / n: the torque that holds the
    operating point at the creep-force peak f_x,peak(v) (eqs. 12-13) is the
    limit of stable braking (driving) at that speed.  It rises as the vehicle
    slows (the peak of eq. 13 grows as v falls), so a torque just under the
    limit at the start stays stable to standstill.
    """
    from .creep import peak

    Q = vp.M * vp.g / vp.n
    return (vp.k + vp.lam - 1.0) * Q * vp.R * abs(peak(float(v), cp)[1])
