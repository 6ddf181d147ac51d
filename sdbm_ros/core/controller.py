"""
Wheelslide (WSP) and wheelskid (WKP) protection controllers, section 5.

Each loop is the lead compensator of eq. (54),
``G_C(s) = K_R (T_V s + 1) / (T s + 1)`` with T_V > T > 0, discretised with
Tustin's rule at the controller rate, optionally followed by integral action
``(1 + Ts/T_I z/(z - 1))`` that removes the steady-state error a lead
compensator leaves on the unstable plant (see ``sdbm analyze design``).

* WSP (braking): creepage control, e = s_R - s, output T_B,ref (eq. 53 plant).
* WKP (driving): creep-velocity control, e = v_s - v_s,R, output T_D,ref
  (eq. 52 plant; v_s,R < 0 when driving).

Select-low and mode switching
-----------------------------
The driver's demand T_des = T_D,des - T_B,des [N m] goes to the drive when
positive and to the brake when negative.  A loop is *armed* while its
demand is non-zero.  While it does not limit, its integrator tracks the
demand (I = T_dem - y), so the controller output equals the demand and the
wheel gets exactly the demanded torque.  (Without integral action, T_I = 0,
the loop is the paper's structure as it stands: u = min(T_dem, K_R l(e)),
continuous in time, which leaves a steady-state error e = u / K_R.)  It starts limiting when the
lead's
output ``l(e)`` (a filtered e + (T_V - T) de/dt) turns negative, i.e. when
the creepage (creep velocity) is about to pass its reference; at that moment
u = T_dem + K l ~ T_dem, so the torque does not jump.  It stops limiting
when its output climbs back to the demand.  The output is always clipped to
[0, T_dem] (select-low: never more than the driver asked for) and the
integrator is held there (anti-windup by tracking).

Below the cut-off speed (default 3 km/h, UIC 541-05) braking gets the full
demand.

Fail-safe (a WSP must never make braking worse when something fails)
---------------------------------------------------------------------
* Invalid measurements (non-finite, implausible, or flagged stale by the
  node) select ``fault``: the brake gets the full demand unprotected, the
  drive none.
* An invalid demand (non-finite, implausible, or flagged stale: the driver
  is gone) is a fault too: the controller brakes with the last braking
  demand it had, at least ``failsafe_brake`` [N m], and never releases; the
  protection loops keep working on that demand while the measurements are
  valid.  Leaving the fault is bumpless (the integrators track the demand).
* Brake release supervision: the brake counts as *vented* while the
  reference is below ``vent_fraction`` of the braking demand (above the
  cut-off).  After ``max_vent_time`` of continuous venting (Open Rails: 7 s)
  the brake gets the full demand (mode ``release_lockout``) until the driver
  stops demanding braking.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Mapping

import numpy as np

from .errors import check_keys, ConfigError

MODES = (
    'idle',
    'traction',
    'skid_protection',
    'braking',
    'slide_protection',
    'low_speed',
    'release_lockout',
    'fault',
)


@dataclass(frozen=True)
class LoopParams:
    """
    One protection loop.

    Attributes
    ----------
    K_R : gain [N m per unit creepage (WSP) or per m/s of creep velocity (WKP)]
        With ``schedule='speed'`` this is the gain at ``v_ref``.
    T_V : lead time constant [s], T_V > T
    T : lag time constant [s], T > 0
    T_I : integral time [s]; 0 disables integral action
    schedule : 'none' or 'speed' (K_R v / v_ref, clamped to [v_sched_min, inf)),
        which makes the creepage loop's gain independent of v (G_WR2 = G_WR1/v, eq. 39)
    v_ref : speed at which K_R applies when scheduled [m/s]
    v_sched_min : lowest speed used by the schedule [m/s]

    """

    K_R: float
    T_V: float
    T: float
    T_I: float = 0.0
    schedule: str = 'none'
    v_ref: float = 10.0
    v_sched_min: float = 0.5

    def __post_init__(self) -> None:
        for name in ('K_R', 'T_V', 'T', 'T_I', 'v_ref', 'v_sched_min'):
            val = getattr(self, name)
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not math.isfinite(val)
            ):
                raise ConfigError(
                    f'controller parameter {name!r} must be a finite number, got {val!r}'
                )
        if self.K_R <= 0:
            raise ConfigError(f'K_R must be > 0 (N m per unit error), got {self.K_R}')
        if not self.T > 0:
            raise ConfigError(f'lead compensator (54) needs T > 0 s, got T = {self.T}')
        if not self.T_V > self.T:
            raise ConfigError(
                f'lead compensator (54) needs T_V > T (a lead, not a lag), '
                f'got T_V = {self.T_V}, T = {self.T}'
            )
        if self.T_I < 0:
            raise ConfigError(f'T_I must be >= 0 s (0 = no integral action), got {self.T_I}')
        if self.schedule not in ('none', 'speed'):
            raise ConfigError(f"schedule must be 'none' or 'speed', got {self.schedule!r}")
        if self.v_ref <= 0 or self.v_sched_min <= 0:
            raise ConfigError('v_ref and v_sched_min must be > 0 m/s')

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str) -> 'LoopParams':
        """Build one loop from a mapping (K_R, T_V, T, T_I, schedule, v_ref, v_sched_min)."""
        check_keys(
            data,
            known=('K_R', 'T_V', 'T', 'T_I', 'schedule', 'v_ref', 'v_sched_min'),
            required=('K_R', 'T_V', 'T'),
            where=where,
            what='controller parameter',
        )
        kw: dict[str, Any] = {
            k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
            for k, v in data.items()
        }
        try:
            return cls(**kw)
        except ConfigError as exc:
            raise ConfigError(f'{where}: {exc}') from None

    def gain(self, v: float) -> float:
        """K_R at vehicle speed v [m/s] (after the schedule)."""
        if self.schedule == 'speed':
            return self.K_R * max(abs(v), self.v_sched_min) / self.v_ref
        return self.K_R

    def as_dict(self) -> dict:
        """Return the loop parameters as a plain mapping (the YAML form)."""
        return {
            k: getattr(self, k)
            for k in ('K_R', 'T_V', 'T', 'T_I', 'schedule', 'v_ref', 'v_sched_min')
        }


def lead_tustin(T_V: float, T: float, Ts: float) -> tuple[float, float, float]:
    """
    Unit-gain lead (T_V s + 1)/(T s + 1) by Tustin's rule s = 2/Ts (z-1)/(z+1).

    Returns (b0, b1, a1) of l[k] = b0 e[k] + b1 e[k-1] - a1 l[k-1].
    """
    cv, c = 2.0 * T_V / Ts, 2.0 * T / Ts
    return (cv + 1.0) / (c + 1.0), (1.0 - cv) / (c + 1.0), (1.0 - c) / (c + 1.0)


def controller_tf_z(loop: LoopParams, v: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the discrete controller C(z) as implemented by :class:`LoopState` (num, den in z)."""
    b0, b1, a1 = lead_tustin(loop.T_V, loop.T, Ts)
    num: np.ndarray = np.array([b0, b1]) * loop.gain(v)
    den: np.ndarray = np.array([1.0, a1])
    if loop.T_I > 0:
        r = Ts / loop.T_I
        num, den = np.polymul(num, [1.0 + r, -1.0]), np.polymul(den, [1.0, -1.0])
    return num, den


@dataclass(frozen=True)
class LoopState:
    """State of one loop: previous error and lead output, integrator [N m], limiting flag."""

    e_prev: float = 0.0
    l_prev: float = 0.0
    integ: float = 0.0
    limiting: bool = False
    started: bool = False
    above_s: float = 0.0  # how long the limited output has stood at the demand [s]


#: a limiting loop hands the wheel back the whole demand only after its output has stood at the
#: demand this long [s]: one noisy sample of a measured speed must not throw away what the
#: integrator holds (found with the sensor models: without it, encoder noise of 0.02 rad/s made
#: the loop let go every few samples and hold s at 0.45 for s_R = 0.3)
EXIT_HOLD_S = 0.05


def loop_step(
    st: LoopState,
    e: float,
    demand: float,
    v: float,
    loop: LoopParams,
    Ts: float,
    *,
    allow_limit: bool = True,
) -> tuple[float, LoopState]:
    """
    One controller sample.  Returns (torque reference in [0, demand] [N m], new state).

    ``demand`` >= 0 is this actuator's share of the driver's demand.
    ``allow_limit=False`` forces tracking (low speed, fault, idle).
    """
    b0, b1, a1 = lead_tustin(loop.T_V, loop.T, Ts)
    e_prev, l_prev = (
        (st.e_prev, st.l_prev) if st.started else (e, e)
    )  # start at the lead's steady state
    lead = b0 * e + b1 * e_prev - a1 * l_prev
    K = loop.gain(v)
    y = K * lead
    if loop.T_I <= 0.0:
        # the paper's structure: select-low of the demand and the lead compensator (54);
        # continuous in time, so it needs no tracking
        u = min(max(y, 0.0), demand) if (allow_limit and demand > 0.0) else demand
        return u, LoopState(
            e_prev=e,
            l_prev=lead,
            limiting=allow_limit and 0.0 < demand and u < demand,
            started=True,
        )
    limiting = st.limiting
    if not allow_limit or demand <= 0.0:
        limiting = False
    elif not limiting and lead < 0.0:
        limiting = True  # about to pass the reference: take over at u ~ demand (no jump)
    integ = st.integ
    u = demand
    above = 0.0
    if limiting:
        integ = st.integ + (Ts / loop.T_I) * y
        u = y + integ
        if u >= demand:  # the wheel takes the whole demand again: stop limiting, once it lasts
            above = st.above_s + Ts
            if above >= EXIT_HOLD_S - 1e-12:
                limiting = False
            else:
                # clipped at the demand; the integrator goes on, so a lasting return of the
                # adhesion (creepage below the reference) keeps the output above the demand and
                # ends the limiting after EXIT_HOLD_S, while a noisy sample does not
                u = demand
    if not limiting:
        integ = demand - y  # tracking: output equals the demand, ready to take over
        u = demand
    if u < 0.0:
        u, integ = 0.0, -y  # anti-windup: hold the integrator at the clip
    return u, LoopState(
        e_prev=e, l_prev=lead, integ=integ, limiting=limiting, started=True, above_s=above
    )


@dataclass(frozen=True)
class ControllerParams:
    """Both loops, their references and the supervisor's settings."""

    wsp: LoopParams
    wkp: LoopParams
    s_ref: float = 0.3  # creepage reference s_R [-] (braking)
    v_s_ref: float = -3.0  # creep velocity reference v_s,R [m/s] (driving)
    v_cutoff: float = 3.0 / 3.6  # m/s: below this braking gets the full demand (UIC 541-05)
    v_cutoff_hyst: float = 0.5 / 3.6  # m/s: hysteresis of the cut-off
    rate_hz: float = 200.0  # controller sample rate [Hz]
    failsafe_brake: float = (
        4000.0  # N m: brake torque when the demand is lost and none was braking
    )
    v_max: float = 150.0  # m/s: faster measured speeds are implausible
    demand_max: float = 50000.0  # N m: larger |demand| is implausible
    max_vent_time: float = 7.0  # s: longest continuous brake release while braking is demanded
    vent_fraction: float = (
        0.2  # the brake is vented while T_B,ref < vent_fraction * braking demand
    )

    def __post_init__(self) -> None:
        if not 0.0 < self.s_ref < 1.0:
            raise ConfigError(f's_ref (creepage reference) must be in (0, 1), got {self.s_ref}')
        if not self.v_s_ref < 0.0:
            raise ConfigError(
                'v_s_ref (creep velocity reference when driving) must be < 0 m/s, got '
                f'{self.v_s_ref}'
            )
        if self.v_cutoff < 0.0 or self.v_cutoff_hyst < 0.0:
            raise ConfigError('v_cutoff and v_cutoff_hyst must be >= 0 m/s')
        if not self.rate_hz > 0:
            raise ConfigError(f'rate_hz must be > 0, got {self.rate_hz}')
        if self.failsafe_brake < 0.0 or self.v_max <= 0.0 or self.demand_max <= 0.0:
            raise ConfigError(
                'failsafe_brake must be >= 0 N m, v_max > 0 m/s and demand_max > 0 N m'
            )
        if self.max_vent_time <= 0.0 or not 0.0 < self.vent_fraction < 1.0:
            raise ConfigError(
                'max_vent_time must be > 0 s and vent_fraction in (0, 1), got '
                f'{self.max_vent_time}, '
                f'{self.vent_fraction}'
            )

    @property
    def Ts(self) -> float:
        """Return the sample interval 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class ControllerState:
    """The controller between samples: both loops, the mode, the cut-off and vent supervision."""

    wsp: LoopState = field(default_factory=LoopState)
    wkp: LoopState = field(default_factory=LoopState)
    low_speed: bool = False
    mode: str = 'idle'
    last_brake_demand: float = 0.0  # N m, the newest valid braking demand (fail-safe)
    vent_time: float = 0.0  # s of continuous brake venting while braking is demanded
    lockout: bool = False  # release supervision tripped: full demand until the driver releases


@dataclass(frozen=True)
class ControllerOutput:
    """One sample of the controller: drive and brake torque references [N m] and the mode."""

    T_D_ref: float  # N m, >= 0
    T_B_ref: float  # N m, >= 0
    mode: str


def measurements_plausible(v: float, s: float, v_s: float, p: ControllerParams) -> bool:
    """
    Finite and physically possible.

    -0.5 <= v <= v_max, |v_s| <= 2 v_max (s = v_s/v says nothing more).
    """
    return (
        math.isfinite(v)
        and math.isfinite(s)
        and math.isfinite(v_s)
        and -0.5 <= v <= p.v_max
        and abs(v_s) <= 2.0 * p.v_max
    )


def demand_plausible(demand: float, p: ControllerParams) -> bool:
    """Return True if the demand is finite and within +-demand_max [N m]."""
    return math.isfinite(demand) and abs(demand) <= p.demand_max


def controller_step(
    st: ControllerState,
    demand: float,
    v: float,
    s: float,
    v_s: float,
    p: ControllerParams,
    *,
    valid: bool = True,
    demand_valid: bool = True,
) -> tuple[ControllerOutput, ControllerState]:
    """
    One sample of the WSP/WKP controller.

    Inputs (the others as named):
    demand : T_D,des - T_B,des [N m]; > 0 drive, < 0 brake
    v : vehicle velocity [m/s]; s : creepage [-]; v_s : creep velocity [m/s]
    valid : False when the node's measurements are stale
    demand_valid : False when the node's demand is stale (driver lost)

    """
    Ts = p.Ts
    ok = valid and measurements_plausible(v, s, v_s, p)
    dem_ok = demand_valid and demand_plausible(demand, p)
    last_brake = st.last_brake_demand
    if dem_ok:
        d = demand
        if d < 0.0:
            last_brake = -d
    else:
        d = -max(st.last_brake_demand, p.failsafe_brake)  # driver lost: brake, never release
    drive_dem, brake_dem = max(d, 0.0), max(-d, 0.0)
    low = st.low_speed
    if ok:
        low = v < p.v_cutoff if not low else v < p.v_cutoff + p.v_cutoff_hyst
    lockout = st.lockout and brake_dem > 0.0  # ends when the driver releases the brake
    e_b = (p.s_ref - s) if ok else 0.0
    e_d = (v_s - p.v_s_ref) if ok else 0.0
    v_use = v if ok else 0.0
    T_B, wsp = loop_step(
        st.wsp, e_b, brake_dem, v_use, p.wsp, Ts, allow_limit=ok and not low and not lockout
    )
    T_D, wkp = loop_step(st.wkp, e_d, drive_dem if ok else 0.0, v_use, p.wkp, Ts, allow_limit=ok)
    vent = st.vent_time + Ts if (brake_dem > 0.0 and T_B < p.vent_fraction * brake_dem) else 0.0
    if vent > p.max_vent_time and not lockout:
        lockout = True  # the brake was vented too long: full demand from the next sample
    if not ok or not dem_ok:
        mode = 'fault'
        if not ok:
            T_D = 0.0
    elif brake_dem > 0.0:
        if lockout:
            mode = 'release_lockout'
        else:
            mode = 'low_speed' if low else ('slide_protection' if wsp.limiting else 'braking')
    elif drive_dem > 0.0:
        mode = 'skid_protection' if wkp.limiting else 'traction'
    else:
        mode = 'idle'
    return (
        ControllerOutput(T_D_ref=T_D, T_B_ref=T_B, mode=mode),
        ControllerState(
            wsp=wsp,
            wkp=wkp,
            low_speed=low,
            mode=mode,
            last_brake_demand=last_brake,
            vent_time=vent,
            lockout=lockout,
        ),
    )
