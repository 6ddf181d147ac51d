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
integrator is held there (anti-windup by tracking).  With ``brake_apply_rate``
> 0 (off by default) the brake loop's output rises by at most that rate while it
limits and falls at once; the integrator takes what the limit held back.

Below the cut-off speed (default 3 km/h, UIC 541-05) braking gets the full
demand, on a ramp from what slide protection held (LOW_SPEED_RAMP_S); a wheel
in slide protection is handed over only while the train slows (HANDOVER_DECEL,
else below HANDOVER_FLOOR of the cut-off), after a last reference-speed check
on the way down (FINAL_CHECK_SHARE) when the speed is estimated.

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
* Brake release supervision (the "safety timer" of EN 15595, which catches
  a WSP that has failed, not a rail that carries little): the brake counts
  as *vented* while the reference is below ``vent_fraction`` of the braking
  demand (above the cut-off).  Venting is a failure only while the wheel is
  not sliding (creepage below ``slide_fraction`` of the active reference:
  the wheel rolls with the vehicle, so there is nothing to protect it
  from).  After ``max_vent_time`` of such venting (Open Rails: 7 s) the brake
  gets the full demand (mode ``release_lockout``) until the driver stops
  demanding braking (the reference-speed check's releases, mode ``speed_check``,
  are not counted).  Venting while the wheel slides (the WSP holding it at
  the reference on a rail that carries 10 % of the demand, for a whole stop)
  is the WSP doing its job and never trips; venting while the creepage stays
  more than ``held_band`` above the reference (the venting does not bring the
  wheel back: the WSP's output contradicts the wheel) is timed like venting
  while the wheel rolls.

References
----------
The active creepage (creep-velocity) reference is the fixed ``s_ref``
(``v_s_ref``), the paper's, or, with ``seek_b.enabled`` (``seek_d``), the
adhesion-seeking reference of :mod:`sdbm_ros.core.adhesion`, which then never
exceeds ``s_ref`` (``|v_s_ref|``): the fixed reference becomes the highest one
the seeking may choose.  Either way it
reaches the loop through a rate limit (``ref_rate``), so a reference changed
at runtime moves smoothly; a loop gain or time constant changed at runtime
re-initialises the integrator so that the output is continuous (bumpless),
for the loops with integral action.

"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any, Mapping, NamedTuple

import numpy as np

from .adhesion import (
    DRIVE_SEEK, force_estimate, seek_reference, seek_step, SeekParams, SeekState,
)
from .errors import check_keys, ConfigError
from .vehicle import VehicleParams

MODES = (
    'idle',
    'traction',
    'skid_protection',
    'braking',
    'slide_protection',
    'low_speed',
    'release_lockout',
    'speed_check',
    'fault',
)


#: the modes' indices in :data:`MODES` (the state holds the index: the batch engine compiles
#: the step, and a number costs it nothing to copy)
(M_IDLE, M_TRACTION, M_SKID, M_BRAKING, M_SLIDE, M_LOW_SPEED, M_LOCKOUT, M_SPEED_CHECK,
 M_FAULT) = range(len(MODES))


def mode_index(mode: str) -> int:
    """Return the index of ``mode`` in :data:`MODES` (-1: none of them)."""
    for i in range(len(MODES)):
        if MODES[i] == mode:
            return i
    return -1


#: a loop's numeric parameters, in the order of its state's key (:func:`loop_step`)
_LOOP_FIELDS = ('K_R', 'T_V', 'T', 'T_I', 'v_ref', 'v_sched_min', 'T_F', 'v_sched_max',
                'v_sched_low', 'v_filter_low')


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
    v_sched_max : highest speed used by the schedule [m/s] (150: none).  Above it the gain stays
        at K_R v_sched_max / v_ref: the lead's high-frequency gain, K_R T_V / T times the
        schedule, turns the wheel-speed sensor's noise into brake-reference steps in proportion
        to v (measured: the p99 step at 160 km/h, 216 N m, against 150 N m at 100 km/h); the
        unstable pole of the creepage loop is smallest at high speed, so a lower gain there
        keeps the design's margins (``sdbm analyze design``)
    v_sched_low : below this speed [m/s] the scheduled gain falls with v^2 instead of v
        (K_R v^2 / (v_ref v_sched_low)); 0: none.  A wheel-speed encoder's period measurement
        gives a new reading once a tooth (100 teeth, R = 0.46 m: every 29 ms at 1 m/s, six
        samples at 200 Hz) and holds it in between: the lead turned each new tooth into brake
        reference steps of 150-260 N m below 1.5 m/s, where the creepage loop needs the least
        gain of the whole stop.  The design check covers it down to the cut-off
        (``sdbm analyze design``: the gain margin below, not above, bounds it there)
    v_filter_low : below this speed [m/s] the measurement filter's time constant grows with
        1/v (T_F v_filter_low / v), the teeth's spacing in time; 0: none
    T_F : measurement filter time constant [s] of each of its two first-order sections; 0 =
        none (the paper).  A second-order low-pass on the measured part of the error before the
        lead (two sections: for the phase it costs at the crossover, twice the attenuation at
        the sample rate of one section): the lead's high-frequency gain K_R T_V / T (with the
        speed schedule, 20 times K_R at 44 m/s) turns a wheel-speed sensor's noise into a brake
        reference that jumps by thousands of N m from one sample to the next, and the clip at 0
        rectifies it into a mean torque that can hold a sliding wheel on the falling side
        (measured: encoder noise of 0.02 rad/s held s = 0.12 against s_R = 0.02 on oil)

    """

    K_R: float
    T_V: float
    T: float
    T_I: float = 0.0
    schedule: str = 'none'
    v_ref: float = 10.0
    v_sched_min: float = 0.5
    T_F: float = 0.0
    v_sched_max: float = 150.0
    v_sched_low: float = 0.0
    v_filter_low: float = 0.0

    def __post_init__(self) -> None:
        for name in _LOOP_FIELDS:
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
        if self.T_F < 0:
            raise ConfigError(f'T_F must be >= 0 s (0 = no measurement filter), got {self.T_F}')
        if self.schedule not in ('none', 'speed'):
            raise ConfigError(f"schedule must be 'none' or 'speed', got {self.schedule!r}")
        if self.v_ref <= 0 or self.v_sched_min <= 0:
            raise ConfigError('v_ref and v_sched_min must be > 0 m/s')
        if self.v_sched_low < 0 or self.v_filter_low < 0:
            raise ConfigError('v_sched_low and v_filter_low must be >= 0 m/s (0 = none)')
        if self.v_sched_max < self.v_sched_min:
            raise ConfigError(
                f'v_sched_max must be >= v_sched_min, got {self.v_sched_max} < {self.v_sched_min}'
            )

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str) -> 'LoopParams':
        """Build one loop from a mapping (K_R, T_V, T, T_I, schedule, v_ref, v_sched_min)."""
        check_keys(
            data,
            known=('schedule', *_LOOP_FIELDS),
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
        """K_R at vehicle speed v [m/s] (after the schedule, :func:`loop_gain`)."""
        return loop_gain(self, v)

    @property
    def scheduled(self) -> bool:
        """Return True if the gain is scheduled with the speed (``schedule='speed'``)."""
        return self.schedule == 'speed'

    def as_dict(self) -> dict:
        """Return the loop parameters as a plain mapping (the YAML form)."""
        return {k: getattr(self, k) for k in ('schedule', *_LOOP_FIELDS)}


def loop_gain(loop: LoopParams, v: float) -> float:
    """K_R at vehicle speed v [m/s] (after the schedule, ``v_sched_low`` included)."""
    if loop.scheduled:
        va = min(max(abs(v), loop.v_sched_min), loop.v_sched_max)
        k = loop.K_R * va / loop.v_ref
        if va < loop.v_sched_low:
            k *= va / loop.v_sched_low
        return k
    return loop.K_R


def loop_filter(loop: LoopParams, v: float) -> float:
    """Return the measurement filter's time constant [s] at speed v [m/s] (v_filter_low)."""
    va = max(abs(v), loop.v_sched_min)
    if va < loop.v_filter_low:
        return loop.T_F * loop.v_filter_low / va
    return loop.T_F


def lead_tustin(T_V: float, T: float, Ts: float) -> tuple[float, float, float]:
    """
    Unit-gain lead (T_V s + 1)/(T s + 1) by Tustin's rule s = 2/Ts (z-1)/(z+1).

    Returns (b0, b1, a1) of l[k] = b0 e[k] + b1 e[k-1] - a1 l[k-1].
    """
    cv, c = 2.0 * T_V / Ts, 2.0 * T / Ts
    return (cv + 1.0) / (c + 1.0), (1.0 - cv) / (c + 1.0), (1.0 - c) / (c + 1.0)


def filter_tustin(T_F: float, Ts: float) -> tuple[float, float]:
    """
    Unit-gain low-pass 1/(T_F s + 1) by Tustin's rule.

    Returns (b, a1) of y[k] = b (x[k] + x[k-1]) - a1 y[k-1]; T_F = 0 is the identity (b = 0.5,
    a1 = 1 would not be: the caller skips the filter).
    """
    c = 2.0 * T_F / Ts
    return 1.0 / (c + 1.0), (1.0 - c) / (c + 1.0)


def controller_tf_z(loop: LoopParams, v: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the discrete controller C(z) as implemented by :class:`LoopState` (num, den in z)."""
    b0, b1, a1 = lead_tustin(loop.T_V, loop.T, Ts)
    num: np.ndarray = np.array([b0, b1]) * loop_gain(loop, v)
    den: np.ndarray = np.array([1.0, a1])
    if loop.T_F > 0:  # two equal first-order sections
        fb, fa = filter_tustin(loop_filter(loop, v), Ts)
        for _ in range(2):
            num, den = np.convolve(num, [fb, fb]), np.convolve(den, [1.0, fa])
    if loop.T_I > 0:
        r = Ts / loop.T_I
        num, den = np.convolve(num, [1.0 + r, -1.0]), np.convolve(den, [1.0, -1.0])
    return num, den


#: a loop's parameters as its state remembers them (a change at runtime is re-initialised);
#: none yet (K_R, the first, is > 0 once set)
_NO_KEY = (0.0,) * 11


class LoopState(NamedTuple):
    """State of one loop: previous error and lead output, integrator [N m], limiting flag."""

    e_prev: float = 0.0
    l_prev: float = 0.0
    integ: float = 0.0
    limiting: bool = False
    started: bool = False
    above_s: float = 0.0  # how long the limited output has stood at the demand [s]
    u_prev: float = 0.0  # the last output [N m]
    x_prev: float = 0.0  # the last raw error (the measurement filter's input)
    m_prev: float = 0.0  # the last output of the filter's first section
    key: tuple = _NO_KEY  # the loop parameters of the last sample (a change is re-initialised)


#: a limiting loop hands the wheel back the whole demand only after its output has stood at the
#: demand this long [s]: one noisy sample of a measured speed must not throw away what the
#: integrator holds (found with the sensor models: without it, encoder noise of 0.02 rad/s made
#: the loop let go every few samples and hold s at 0.45 for s_R = 0.3)
#: (0.25 s, up from 0.05: near the creep-force peak a demand that the rail just carries makes the
#: output touch the demand every few samples; while the hold runs the wheel gets the whole demand
#: anyway, so a longer hold changes the mode's flapping, not the torque)
EXIT_HOLD_S = 0.25


def loop_step(
    st: LoopState,
    e: float,
    demand: float,
    v: float,
    loop: LoopParams,
    Ts: float,
    allow_limit: bool = True,
    ref: float = 0.0,
    may_engage: bool = True,
    hold: bool = False,
    max_rise: float = 0.0,
) -> tuple[float, LoopState]:
    """
    One controller sample.  Returns (torque reference in [0, demand] [N m], new state).

    ``demand`` >= 0 is this actuator's share of the driver's demand.
    ``allow_limit=False`` forces tracking (low speed, fault, idle); ``may_engage=False`` keeps
    a loop that does not limit from starting to (the wheel does not slip in this loop's sense
    yet: a wheel that comes out of traction into braking has a falling, negative creepage);
    ``hold=True`` keeps a limiting loop limiting (the reference-speed check and the wheel's
    return after it: the loop must not hand the wheel the whole demand then).
    ``ref``: the reference's part of ``e`` (e = ref - measured).  The lead (54) and the
    measurement filter act on the measured part only and the reference enters proportionally
    (set-point weighting): the feedback loop, its poles and margins are those of (54), but a
    reference that moves (a runtime change, the seeking law and its dither) is not
    differentiated by the lead (K_R T_V dr/dt kicked the brake to 0 and the full demand).
    ``max_rise`` > 0 [N m per sample]: while a loop with integral action limits, its output
    rises by at most this much a sample (it falls at once); 0: no limit.
    """
    b0, b1, a1 = lead_tustin(loop.T_V, loop.T, Ts)
    x = e - ref  # the measured part, raw; e below is it filtered
    e = m = x
    if loop.T_F > 0:  # two equal first-order sections: x -> m -> e
        fb, fa = filter_tustin(loop_filter(loop, v), Ts)
        if st.started:
            m = fb * (x + st.x_prev) - fa * st.m_prev
            e = fb * (m + st.m_prev) - fa * st.e_prev
    e_prev, l_prev = (
        (st.e_prev, st.l_prev) if st.started else (e, e)
    )  # start at the lead's steady state
    lead_m = b0 * e + b1 * e_prev - a1 * l_prev
    lead = lead_m + ref
    K = loop_gain(loop, v)
    y = K * lead
    key = (loop.K_R, loop.T_V, loop.T, loop.T_I, 1.0 if loop.scheduled else 0.0,
           loop.v_ref, loop.v_sched_min, loop.T_F, loop.v_sched_max, loop.v_sched_low,
           loop.v_filter_low)
    if loop.T_I <= 0.0:
        # the paper's structure: select-low of the demand and the lead compensator (54);
        # continuous in time, so it needs no tracking
        u = (
            min(max(y, 0.0), demand)
            if (allow_limit and demand > 0.0 and (may_engage or st.limiting))
            else demand
        )
        lim = allow_limit and 0.0 < demand and u < demand
        return u, LoopState(
            e_prev=e,
            l_prev=lead_m,
            integ=0.0,
            limiting=lim,
            started=True,
            above_s=0.0,
            u_prev=u,
            x_prev=x,
            m_prev=m,
            key=key,
        )
    limiting = st.limiting
    integ0 = st.integ
    if st.started and st.key[0] > 0.0 and key != st.key and st.limiting:  # K_R > 0: set
        # bumpless: parameters changed at runtime; the integrator takes the new lead's output so
        # that this sample's output equals the last one
        integ0 = st.u_prev - y * (1.0 + Ts / loop.T_I)
    if not allow_limit or demand <= 0.0:
        limiting = False
    elif not limiting and lead < 0.0 and may_engage:
        limiting = True  # about to pass the reference: take over at u ~ demand (no jump)
    integ = integ0
    u = demand
    above = 0.0
    if limiting:
        integ = integ0 + (Ts / loop.T_I) * y
        u = y + integ
        if u >= demand:  # the wheel takes the whole demand again: stop limiting, once it lasts
            above = st.above_s + Ts
            if above >= EXIT_HOLD_S - 1e-12 and not hold:
                limiting = False
            else:
                # clipped at the demand; the integrator goes on, so a lasting return of the
                # adhesion (creepage below the reference) keeps the output above the demand and
                # ends the limiting after EXIT_HOLD_S, while a noisy sample does not
                u = demand
    if limiting and max_rise > 0.0 and st.started and u > st.u_prev + max_rise:
        # the apply rate: the output rises by at most max_rise a sample while it limits (the
        # valve's wear, issue #17); release is never slowed. The integrator takes the rest
        # (back-calculation), so the loop resumes from the output it really gave
        u = st.u_prev + max_rise
        integ = u - y
    if not limiting:
        integ = demand - y  # tracking: output equals the demand, ready to take over
        u = demand
    if u < 0.0:
        u, integ = 0.0, -y  # anti-windup: hold the integrator at the clip
    return u, LoopState(
        e_prev=e, l_prev=lead_m, integ=integ, limiting=limiting, started=True, above_s=above,
        u_prev=u, key=key, x_prev=x, m_prev=m,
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
    #: the wheel slides while its creepage exceeds this share of the active reference; venting
    #: while it does not is what the release supervision times
    slide_fraction: float = 0.5
    #: ... and while it stays within this much [-] above the reference (venting that does not
    #: bring the wheel back is timed too)
    held_band: float = 0.1
    #: fastest change of the active creepage reference [1/s] and creep-velocity reference
    #: [m/s^2]: runtime changes and the seeking law reach the loop smoothly
    ref_rate: float = 0.1
    v_s_ref_rate: float = 5.0
    #: fastest rise of the brake reference [N m/s] while slide protection limits it (with
    #: integral action); release is never slowed. 0 = none, the default (README: what
    #: 30000 N m/s gains and costs, throughout and within brake_apply_window, measured)
    brake_apply_rate: float = 0.0
    #: ... in the first this many seconds [s] of each episode of slide protection (the catch)
    #: and below APPLY_BELOW_V (where the encoder's teeth come samples apart); 0 = throughout
    brake_apply_window: float = 0.0
    #: reference-speed check (with measured speeds only): every ``check_period`` s of slide
    #: protection the brake is released for ``check_time`` s, so that the wheel rolls up to the
    #: vehicle's speed and the estimator's reference speed (the fastest wheel) is corrected.
    #: When every wheel slides at once the reference speed is not observable: on a downhill
    #: gradient the estimate followed the sliding wheels to 0 while the train ran at 80 km/h.
    #: A check that found the reference speed right (corrected by at most CHECK_RIGHT) doubles
    #: the time to the next one, up to CHECK_BACKOFF times this period; one that corrected it
    #: brings the period back, and one that corrected it by more than CHECK_WRONG halves it
    #: until a check finds less (each check costs its wheel half a second of braking: measured,
    #: 3-4 % of a low-adhesion stop with measured speeds).
    #: 0 = off (the default with the plant's true speed)
    check_period: float = 0.0
    check_time: float = 0.45
    seek_b: SeekParams = SeekParams(enabled=False)  # braking: seek the creep-force peak
    seek_d: SeekParams = replace(DRIVE_SEEK, enabled=False)  # driving: seek the traction peak
    #: the SDBM's wheel, for the creep-force estimate (eq. 2): moment of inertia I_C [kg m^2]
    #: and load R k M g / n [N m per unit f_x]; the defaults are the paper's vehicle
    wheel_inertia: float = field(default_factory=lambda: VehicleParams().I_C)
    wheel_load: float = field(default_factory=lambda: VehicleParams().creep_torque_gain)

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
        if not 0.0 < self.held_band < 1.0:
            raise ConfigError(f'held_band must be in (0, 1), got {self.held_band}')
        if not 0.0 < self.slide_fraction < 1.0 or self.ref_rate <= 0 or self.v_s_ref_rate <= 0:
            raise ConfigError(
                'slide_fraction must be in (0, 1), ref_rate and v_s_ref_rate > 0, got '
                f'{self.slide_fraction}, {self.ref_rate}, {self.v_s_ref_rate}'
            )
        if self.check_period < 0 or not 0 < self.check_time < max(self.check_period, 1.0):
            raise ConfigError(
                'check_period must be >= 0 s (0 = off) and 0 < check_time < check_period, got '
                f'{self.check_period}, {self.check_time}'
            )
        if not self.brake_apply_rate >= 0.0:
            raise ConfigError(
                f'brake_apply_rate must be >= 0 N m/s (0 = none), got {self.brake_apply_rate}'
            )
        if not self.brake_apply_window >= 0.0:
            raise ConfigError(
                f'brake_apply_window must be >= 0 s (0 = throughout), got '
                f'{self.brake_apply_window}'
            )
        if self.wheel_inertia <= 0 or self.wheel_load <= 0:
            raise ConfigError('wheel_inertia (kg m^2) and wheel_load (N m) must be > 0')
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


class ControllerState(NamedTuple):
    """The controller between samples: both loops, the mode, the cut-off and vent supervision."""

    wsp: LoopState = LoopState()
    wkp: LoopState = LoopState()
    low_speed: bool = False
    mode_id: int = M_IDLE  # the mode: its index in MODES (``mode`` gives its name)
    last_brake_demand: float = 0.0  # N m, the newest valid braking demand (fail-safe)
    vent_time: float = 0.0  # s of continuous brake venting while the wheel does not slide
    lockout: bool = False  # release supervision tripped: full demand until the driver releases
    s_ref: float = math.nan  # the active creepage reference (after the rate limit; nan: unset)
    v_s_ref: float = math.nan  # the active creep-velocity reference [m/s]
    seek_b: SeekState = SeekState()
    seek_d: SeekState = SeekState()
    #: the force estimate's memory: the last two measured wheel speeds [rad/s], the last
    #: creepage and creep velocity, and the last torques applied [N m]
    #: the reference-speed check's clock [s]: runs while the brake loop limits; its start value
    #: staggers the SDBMs of a vehicle (:func:`check_offset`)
    check_clock: float = 0.0
    omega_prev: float = math.nan
    omega_prev2: float = math.nan
    s_prev: float = math.nan
    v_s_prev: float = math.nan
    torques_prev: tuple = (math.nan, math.nan)
    brake_prev: float = 0.0  # N m: the brake reference of the last sample
    #: s in this episode of slide protection (its reference-speed checks included; 0 outside)
    slide_time: float = 0.0
    ramp: bool = False  # the brake ramps to the full demand at the cut-off
    check_hold: float = 0.0  # N m: the brake reference when the latest check's release began
    #: the check's period now [s] (0: ``check_period``): it doubles after a check that found
    #: the reference speed right (:data:`CHECK_RIGHT`), up to ``CHECK_BACKOFF`` times the
    #: configured period, returns to the configured one after a check that corrected it, and
    #: is half that after one that corrected it by more than :data:`CHECK_WRONG`
    check_every: float = 0.0
    #: the reference speed at the latest release's start [m/s], its rate then [m/s^2], and
    #: the clock then [s]: what the speed would have been without the check's correction
    check_v0: float = math.nan
    check_a0: float = 0.0
    check_t0: float = 0.0
    #: the wheel's speed (v - v_s) low-passed at 10 ms and at 40 ms [m/s]: their difference is
    #: 30 ms times its rate (a check's release lasts while the wheel rolls up: CHECK_RISE)
    check_wf: float = math.nan
    check_ws: float = math.nan
    #: the reference speed of the last sample [m/s] and its rate low-passed (RATE_TAU) [m/s^2]
    v_last: float = math.nan
    v_rate: float = 0.0
    #: the SDBM's index in its vehicle (/sdbmK, 1-based): staggers its checks (check_offset)
    sdbm_index: int = 1

    @property
    def mode(self) -> str:
        """Return the mode's name (:data:`MODES`)."""
        return MODES[self.mode_id]


class ControllerOutput(NamedTuple):
    """One sample of the controller: drive and brake torque references [N m] and the mode."""

    T_D_ref: float  # N m, >= 0
    T_B_ref: float  # N m, >= 0
    mode_id: int  # the mode: its index in MODES (``mode`` gives its name)
    s_ref: float = math.nan  # the creepage reference the brake loop used [-]
    v_s_ref: float = math.nan  # the creep-velocity reference the drive loop used [m/s]

    @property
    def mode(self) -> str:
        """Return the mode's name (:data:`MODES`)."""
        return MODES[self.mode_id]


#: the mode says slide (skid) protection from when the loop holds the torque below this share
#: of the demand until the loop stops limiting: a loop that takes over and trims the last per
#: cent is not protecting anything (measured at the end of ``sdbm acceptance``'s patches_160, at
#: 2-3 m/s: the reference speed's noise made the loop take over at 99.6 % of the demand and hand
#: back, and the mode flapped 4 times in 0.7 s with the brake at the demand throughout; a
#: threshold without the hysteresis flapped 81 times where the rail recovers and the loop holds
#: the brake at 97-99 %); this package's number
PROTECTING = 0.98

#: the WSP takes over only from this creep velocity on [m/s], whatever the creepage: near
#: standstill one encoder tooth is several samples long and the measured wheel speed lags the
#: train by a tooth's worth, which reads as creepage (measured at 1 m/s on ``sdbm acceptance``'s
#: patches_160: 0.02 measured against 0.003 true, and the loop trimmed the brake in a saw-tooth
#: of 500 N m at the tooth rate the last 0.35 s before the cut-off, the wheel never sliding);
#: 0.05 m/s is 5 % creepage at 1 m/s, 0.1 % at 50 m/s; this package's number
ENGAGE_V_S_MIN = 0.05

#: a reference-speed check that corrected the reference speed by at most this much [m/s]
#: found it right, and the next one comes after twice the period, up to CHECK_BACKOFF times
#: ``check_period``; one that corrected it by more than CHECK_WRONG found it far off, and
#: the next comes after half the period (the learned offset of the estimator is then still
#: converging: on ``sdbm acceptance``'s 20 per mille downhill the estimate lagged the train by
#: up to 0.8 m/s between the first checks, and the stop reached 0.898 of the ideal; 0.903 with
#: it, the other seven runs unchanged).  CHECK_BACKOFF 3 since 0.15.3 (was 2): measured on 18
#: whole-vehicle scenario rows (the six scenarios with and without 0.02 rad/s of encoder noise,
#: and fig6/fig7 with it, four seeds each) the extensions over the ideal stop summed 1.341 ->
#: 1.309, and 12 hard rails with and without the noise 20.38 -> 21.46 of utilisation; 4 gave
#: 1.300 and 21.71, but 18 mode changes on ``sdbm acceptance``'s patches_160 (limit 12: the
#: estimate 0.04 m/s off for 17 s flapped two wheels in and out of slide protection at 5-8 m/s);
#: 3 and 8 locked wheels on noisy downhills until VENT_CHECK_S; this package's numbers
CHECK_RIGHT = 0.1
CHECK_WRONG = 0.3
CHECK_BACKOFF = 3.0

#: the low-pass of the reference speed's rate the check's correction is measured against [s]
RATE_TAU = 0.5

#: below this speed [m/s] (9 km/h) the brake returns from a reference-speed check on the
#: cut-off's ramp (LOW_SPEED_RAMP_S to the demand), not in a step: the loop's step back to the
#: demand threw the wheel from s = 0.05 to 0.9 within 0.3 s at 1.2 m/s, a lock-up just above
#: the cut-off (measured with 0.02 rad/s of encoder noise on mu0 = 0.05, A = 0.7, B = 0.15 from
#: 40 km/h and on mu0 = 0.08, A = 0.1, B = 0.15 from 160 km/h, 20 per mille downhill); no check
#: below it instead locked wheels of three other rails of the grid (their estimate was not
#: corrected for the last metres, and the cut-off came early); this package's number
SOFT_RETURN_V = 2.5

#: below this speed [m/s] the brake's apply rate (brake_apply_rate) binds whatever
#: brake_apply_window says: the shipped encoder's 100 teeth come 3-4 samples apart at 1.4-2 m/s
APPLY_BELOW_V = SOFT_RETURN_V

#: the last reference-speed check of a stop comes as the reference speed falls through this
#: many times the cut-off speed (6 km/h for the default 3 km/h), and not within this long [s]
#: of the wheel's previous check.  The estimate's error, a few tenths of a m/s that grow
#: between checks when the learned offset has not yet caught the gradient, is little against
#: 100 km/h and a large share of the speed near the cut-off: 0.2 m/s behind the train there
#: moved the hand-over to the full demand to 3.7 km/h, and every wheel locked at 3.0-3.3 km/h
#: (measured on two rails of ``bench/rail_grid.py``: mu0 = 0.05, A = 0.7, B = 0.15 from
#: 160 km/h, 20 per mille; mu0 = 0.12, A = 0.3, B = 0.8 from 40 km/h, -20 per mille).
#: FINAL_CHECK_GAP 4 s (0.13.0, was 1 s): a wheel that checked in the last 4 s has seen an
#: estimate the last check corrected (each check costs its wheel half a second of braking; on
#: fig6 with 0.02 rad/s of encoder noise SDBM 2's last check came 3.7 s after its first, and
#: the mean of 8 noise seeds went 10.2 % -> 9.8 % over the ideal stop); this package's numbers
FINAL_CHECK_SHARE = 2.0
FINAL_CHECK_GAP = 4.0

#: the SDBMs of a vehicle release for their checks this many check times apart
CHECK_STAGGER = 1.5

#: SDBM 1's first reference-speed check comes this long [s] into its slide protection (the
#: others as before: SDBM K's (K - 1) CHECK_STAGGER check times after its clock's start, the
#: first of them 3.5-5.6 s in): until the first check the prediction carries the estimate
#: alone, and it does not know the gradient; uphill it is the one that runs ahead of the train,
#: and no braked wheel corrects that (none is faster than the train).  Measured on the rail
#: grid's 40 km/h stops on 20 per mille uphill, mu0 0.12, A 0.1, B 1.2: the estimate 0.49 m/s
#: high at 2.5 s, the wheels held at the measured reference truly rolled at s = 0.001, adhesion
#: utilisation 0.743; 2 s in (0.12.0): 0.858.  All four SDBMs 2 s early instead (0.878 there)
#: cost the grid's marginal downhills their stop within 400 s; one check is enough, since the
#: vehicle has one estimate.  0.12.4: 1 s in, with the first check teaching the estimator the
#: whole gradient (:data:`~sdbm_ros.core.estimator.FIRST_STEP_MAX`): that stop 0.858 -> 0.915,
#: the grid's 60 stops from 40 km/h median 0.917 -> 0.932 (1.5 s: 0.930); this package's number
FIRST_CHECK_S = 1.0

#: a release lasts while its wheel still rolls up, up to CHECK_EXTEND_S [s] past its
#: check_time: while the brake or the drive is above CHECK_FREE_TORQUE [N m] (the estimator's
#: free_torque), or the wheel's speed rises faster than CHECK_RISE [m/s^2] above the train's
#: rate at the release's start (at least 0: a wheel that gains on a braking train is not
#: rolling with it).  At speed a released wheel rolls up slowly (its creep force falls with
#: the creepage, the creep velocity over the speed).  Measured at 160 km/h on mu0 = 0.05,
#: A = 0.3, B = 0.8 (20 per mille downhill): the brake was below 50 N m 0.22 s into the
#: release and the wheel rose at 0.9-1.9 m/s^2 until 0.42 s, so the release ended (0.45 s)
#: before the estimator took the wheel as rolling, and for 60 s no check corrected an estimate
#: that ran 0.1-1.3 m/s above the train.  CHECK_EXTEND_S keeps a release (0.65 s) shorter than
#: the stagger of the SDBMs' checks (0.675 s): never two at once; this package's numbers
CHECK_EXTEND_S = 0.2
CHECK_RISE = 0.3
CHECK_FREE_TORQUE = 50.0

#: a wheel in slide protection whose brake the safety timer has counted as vented for this long
#: [s] checks the reference speed at once (its slot, as the final check).  Measured at the end
#: of a stop on 20 per mille downhill (mu0 = 0.05, A = 0.7, B = 1.2 from 160 km/h, encoder
#: noise 0.02 rad/s, CHECK_BACKOFF 3): the stop's last check left the estimate 0.29 m/s above a
#: train crawling at 1.2-1.5 m/s, the measured creepage read 0.19 and every brake was vented
#: while the wheels truly rolled (s = 0.001); braked wheels that roll correct nothing, the
#: train gathered speed to 1.9 m/s, the safety timer tripped (release_lockout) and the full
#: demand locked the wheels; this package's number
VENT_CHECK_S = 1.0

#: the cut-off hands a wheel in slide protection the full demand only while the train slows
#: by at least this much [m/s^2] (its reference speed's rate, low-passed over RATE_TAU), or
#: once it is below HANDOVER_FLOOR times the cut-off speed: the cut-off is there for the last
#: metres of a stop, and a train that does not slow at the cut-off is not ending its stop.
#: Measured on the rail grid (mu0 = 0.03, A = 0.3, B = 0.8 from 40 km/h, 20 per mille
#: downhill): the train reached the cut-off slowing at 0.05 m/s^2 after 372 s, the full demand
#: locked every wheel, their sliding friction did not hold it on the gradient and it gathered
#: speed again to 3.5 km/h with every wheel locked, the estimate at 0; elsewhere on the grid
#: trains slow at 0.2-1.5 m/s^2 at the cut-off; this package's numbers
HANDOVER_DECEL = 0.1
HANDOVER_FLOOR = 0.5

#: below the cut-off the brake reaches the full demand in this long from what it had [s]
LOW_SPEED_RAMP_S = 0.5

#: the reference-speed check with measured speeds (a vehicle with the estimator) [s]: each
#: check costs its wheel about half a second of braking; measured on ``sdbm acceptance`` and
#: a 20 per mille uphill on leaves: 4 s cost up to 3 % more of the stop, 8 s let the estimate
#: stray by up to 1.6 m/s uphill (6 s: 0.7 m/s, mostly before the learned offset converges)
ESTIMATE_CHECK_PERIOD_S = 6.0


def check_offset(index: int, p: ControllerParams) -> float:
    """
    Return the start value of SDBM ``index``'s check clock [s] (1-based).

    The SDBMs of a vehicle release one after the other, 1.5 check times apart, never together;
    SDBM 1's first check comes :data:`FIRST_CHECK_S` into its slide protection.
    """
    if p.check_period <= 0:
        return 0.0
    if index == 1:
        return max(p.check_period - p.check_time - FIRST_CHECK_S, 0.0)
    return ((index - 1) * CHECK_STAGGER * p.check_time) % p.check_period


def measurement_bounds(p: ControllerParams) -> tuple[tuple[float, float], ...]:
    """
    Return the plausible (lo, hi) of v, s and v_s: -0.5 <= v <= v_max, |v_s| <= 2 v_max.

    s = v_s/v says nothing more (any finite s).  The controller node rejects samples outside
    at its inputs (as junk), :func:`measurements_plausible` checks the same.
    """
    return ((-0.5, p.v_max), (-math.inf, math.inf), (-2.0 * p.v_max, 2.0 * p.v_max))


def measurements_plausible(v: float, s: float, v_s: float, p: ControllerParams) -> bool:
    """Finite and physically possible (:func:`measurement_bounds`)."""
    (v_lo, v_hi), (s_lo, s_hi), (vs_lo, vs_hi) = measurement_bounds(p)
    return (
        math.isfinite(v)
        and math.isfinite(s)
        and math.isfinite(v_s)
        and v_lo <= v <= v_hi
        and s_lo <= s <= s_hi
        and vs_lo <= v_s <= vs_hi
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
    valid: bool = True,
    demand_valid: bool = True,
    wheel: tuple[float, float, float] | None = None,
) -> tuple[ControllerOutput, ControllerState]:
    """
    One sample of the WSP/WKP controller.

    Inputs (the others as named):
    demand : T_D,des - T_B,des [N m]; > 0 drive, < 0 brake
    v : vehicle velocity [m/s]; s : creepage [-]; v_s : creep velocity [m/s]
    valid : False when the node's measurements are stale
    demand_valid : False when the node's demand is stale (driver lost)
    wheel : (omega [rad/s] as measured, T_D, T_B [N m] actually applied over the last interval),
        for the creep-force estimate of the adhesion-seeking references; None: they hold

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
    if ok and low:
        low = v < p.v_cutoff + p.v_cutoff_hyst
    elif ok:
        # a wheel in slide protection is handed the full demand below the cut-off only if
        # the train is ending its stop (HANDOVER_DECEL), or below HANDOVER_FLOOR of it
        protecting_now = st.mode_id == M_SLIDE or st.mode_id == M_SPEED_CHECK
        crawling = st.v_rate > -HANDOVER_DECEL and v >= HANDOVER_FLOOR * p.v_cutoff
        low = v < p.v_cutoff and not (protecting_now and crawling)
    lockout = st.lockout and brake_dem > 0.0  # ends when the driver releases the brake
    # the creep-force coefficient from the wheel's balance (eq. 2), for the seeking laws
    # at the previous sample, from the central difference of the wheel speed: its noise is then
    # independent of that sample's creepage noise (a forward difference shares the newest
    # sample's noise with the creepage, which biases the slope upwards: measured, encoder noise
    # of 0.02 rad/s drove the reference to s = 0.12 on oil)
    f_hat = math.nan
    omega = math.nan
    torques = (math.nan, math.nan)
    if wheel is not None:
        omega, T_D_act, T_B_act = wheel
        torques = (T_D_act, T_B_act)
        if math.isfinite(omega) and math.isfinite(st.omega_prev2):
            f_hat = force_estimate(
                (omega - st.omega_prev2) / (2.0 * Ts),
                0.5 * (T_D_act + st.torques_prev[0]),
                0.5 * (T_B_act + st.torques_prev[1]),
                p.wheel_inertia,
                p.wheel_load,
            )
    seek_on = ok and not low and not lockout
    # the reference-speed check: a short release once every check period of slide protection
    # (a release, once begun, lasts its check_time: the loop, whose output the release overrides,
    # stops limiting while the wheel rolls up, which ended the releases after about 0.3 s, before
    # a brake that held 4 kN m was below the estimator's free torque)
    checking = p.check_period > 0 and seek_on and brake_dem > 0.0 and (
        st.wsp.limiting or st.mode_id == M_SPEED_CHECK
    )
    every = st.check_every if st.check_every > 0.0 else p.check_period
    clock = st.check_clock + Ts if checking else st.check_clock
    # the check before the cut-off (FINAL_CHECK_SHARE): as the reference speed falls through
    # that speed, a wheel in slide protection checks unless its last check ended less than
    # FINAL_CHECK_GAP ago: SDBM K releases (K - 1) CHECK_STAGGER check times later, as
    # check_offset staggers their clocks (one after the other, never together; the first
    # check corrects the vehicle's one estimate)
    slot = ((st.sdbm_index - 1) * CHECK_STAGGER * p.check_time) % every if every > 0.0 else 0.0
    final_at = every - p.check_time - slot
    if (
        checking and math.isfinite(st.v_last) and st.v_last >= FINAL_CHECK_SHARE * p.v_cutoff
        and v < FINAL_CHECK_SHARE * p.v_cutoff and clock >= FINAL_CHECK_GAP
        and clock < final_at
    ):
        clock = final_at
    # a wheel whose brake the safety timer has counted as vented for VENT_CHECK_S (the wheel
    # rolls, or its creepage stays above the reference's band: the venting does not bring it
    # back) checks now, in its slot, as the final check does: the release costs no braking (the
    # brake is vented), and a wheel that rolls with the train corrects an estimate that ran
    # ahead of it
    if (
        checking and st.vent_time >= VENT_CHECK_S and clock >= VENT_CHECK_S
        and clock < final_at
    ):
        clock = final_at
    # the reference speed's rate, low-passed, outside the releases (what it would have done
    # without a check's correction)
    v_rate = st.v_rate
    if ok and math.isfinite(st.v_last) and st.mode_id != M_SPEED_CHECK:
        v_rate += min(Ts / RATE_TAU, 1.0) * ((v - st.v_last) / Ts - v_rate)
    check_v0, check_a0, check_t0 = st.check_v0, st.check_a0, st.check_t0
    # the check's wheel speed (v - v_s), low-passed twice: their difference is 30 ms times its
    # rate; a release whose wheel still rolls up (CHECK_RISE above the train's rate, or the
    # brake not yet free) lasts up to CHECK_EXTEND_S past its check_time
    w_now = v - v_s if ok else math.nan
    if math.isfinite(w_now) and math.isfinite(st.check_wf):
        wf = st.check_wf + min(Ts / 0.01, 1.0) * (w_now - st.check_wf)
        wsl = st.check_ws + min(Ts / 0.04, 1.0) * (w_now - st.check_ws)
    else:
        wf = w_now
        wsl = w_now
    rising = (
        wheel is not None and math.isfinite(wf)
        and ((wf - wsl) / 0.03 > max(check_a0, 0.0) + CHECK_RISE
             or torques[1] >= CHECK_FREE_TORQUE or torques[0] >= CHECK_FREE_TORQUE)
    )
    extend = (
        st.mode_id == M_SPEED_CHECK and clock >= every and clock < every + CHECK_EXTEND_S
        and rising
    )
    if p.check_period > 0 and clock >= every and not extend:
        # a check's release has ended: the correction it brought says when to check next
        # (a reference speed that was right needs checking less often; doubling the period
        # halves the checks' cost to the stop)
        ended = every
        if math.isfinite(check_v0) and ok:
            corr = v - (check_v0 + check_a0 * (clock - check_t0))
            if abs(corr) <= CHECK_RIGHT:
                every = min(2.0 * every, CHECK_BACKOFF * p.check_period)
            elif abs(corr) > CHECK_WRONG:
                every = 0.5 * p.check_period
            else:
                every = p.check_period
        clock -= ended
        check_v0 = math.nan
    release = checking and clock >= every - p.check_time
    if release and st.mode_id != M_SPEED_CHECK:
        check_v0, check_a0, check_t0 = v, v_rate, clock
    # the seeking law learns nothing from a release and the wheel's return (one check time)
    quiet = p.check_period > 0 and (release or clock < p.check_time)
    # with seeking, s_ref and |v_s_ref| are the highest references it may choose
    # (conditions are computed before the calls: the batch engine's compiler takes no control
    # flow inside a call's keyword arguments)
    adapt_b = seek_on and brake_dem > 0.0 and st.wsp.limiting and wheel is not None and not quiet
    adapt_d = ok and drive_dem > 0.0 and st.wkp.limiting and wheel is not None
    sb = seek_step(st.seek_b, p.seek_b, f=f_hat, x=st.s_prev, dt=Ts, adapt=adapt_b, hi=p.s_ref)
    sd = seek_step(
        st.seek_d, p.seek_d, f=-f_hat, x=-st.v_s_prev, dt=Ts, adapt=adapt_d, hi=-p.v_s_ref
    )
    want_s = seek_reference(sb, p.seek_b, p.s_ref) if p.seek_b.enabled else p.s_ref
    want_vs = -seek_reference(sd, p.seek_d, -p.v_s_ref) if p.seek_d.enabled else p.v_s_ref
    s_R = want_s if math.isnan(st.s_ref) else st.s_ref + max(
        -p.ref_rate * Ts, min(p.ref_rate * Ts, want_s - st.s_ref)
    )
    v_s_R = want_vs if math.isnan(st.v_s_ref) else st.v_s_ref + max(
        -p.v_s_ref_rate * Ts, min(p.v_s_ref_rate * Ts, want_vs - st.v_s_ref)
    )
    e_b = (s_R - s) if ok else 0.0
    e_d = (v_s - v_s_R) if ok else 0.0
    v_use = v if ok else 0.0
    # below the cut-off the brake gets the full demand, reached within LOW_SPEED_RAMP_S from
    # what the protection held (a stop that reaches the cut-off in protection; a brake applied
    # below the cut-off gets the demand at once): the cut-off acts on the reference speed, whose
    # error near standstill (0.1 m/s measured on 20 per mille downhill) made a step to the full
    # demand lock every wheel at 3.06 km/h, above the cut-off the train really had;
    # and below SOFT_RETURN_V the brake returns from a reference-speed check on that ramp up to
    # the torque it held before the release, then at a tenth of its rate.  The ramp is the
    # loop's ceiling, so the loop tracks it and takes over from it as the wheel slides (a loop
    # that tracked the demand took over at the demand and let the ramp lock a wheel at 1.6 m/s)
    hold = st.brake_prev if release and st.mode_id != M_SPEED_CHECK else st.check_hold
    returning = v < SOFT_RETURN_V and (st.mode_id == M_SPEED_CHECK or (st.ramp and not low))
    rate = brake_dem / LOW_SPEED_RAMP_S
    if returning and st.brake_prev >= hold:
        rate *= 0.1
    step_up = st.brake_prev + rate * Ts
    ramp_on = (
        ok and brake_dem > 0.0 and not lockout and not release
        and ((low and (st.mode_id == M_SLIDE or st.mode_id == M_SPEED_CHECK or st.ramp))
             or returning)
        and step_up < brake_dem
    )
    ceiling = step_up if ramp_on else brake_dem
    allow_b = ok and not low and not lockout
    ref_b = s_R if ok else 0.0
    engage_b = ok and s >= p.slide_fraction * s_R and v_s >= ENGAGE_V_S_MIN
    # the apply rate in the catch and at low speed only (brake_apply_window)
    rise = 0.0
    if (p.brake_apply_window <= 0.0 or st.slide_time < p.brake_apply_window
            or v_use < APPLY_BELOW_V):
        rise = p.brake_apply_rate * Ts
    T_B, wsp = loop_step(
        st.wsp, e_b, ceiling, v_use, p.wsp, Ts, allow_limit=allow_b, ref=ref_b,
        may_engage=engage_b, max_rise=rise,
    )
    if release:
        T_B = 0.0  # the reference-speed check: the wheel rolls up to the vehicle's speed
    ramp = ramp_on and T_B >= ceiling  # the ramp limits; once the loop holds less, it has ended
    if lockout:
        # the supervisor's override, whatever the loop answers (a failed WSP's loop among them)
        T_B = brake_dem
    dem_d = drive_dem if ok else 0.0
    ref_d = -v_s_R if ok else 0.0
    engage_d = ok and -v_s >= p.slide_fraction * -v_s_R
    T_D, wkp = loop_step(
        st.wkp, e_d, dem_d, v_use, p.wkp, Ts, allow_limit=ok, ref=ref_d, may_engage=engage_d,
    )
    # the safety timer: the brake vented while the wheel does not slide (nothing to protect it
    # from: a failed WSP); a wheel held at its reference on a slippery rail resets it
    # held: the wheel slides and the loop holds it near its reference (the WSP doing its job);
    # below the band the wheel rolls (nothing to protect), above it the venting has no effect on
    # the wheel (its output contradicts the wheel: a stuck valve, a wrong sensor)
    held = ok and p.slide_fraction * s_R <= s <= s_R + p.held_band
    vented = brake_dem > 0.0 and T_B < p.vent_fraction * brake_dem
    # a check's release counts only within an episode the timer already counts (the releases
    # of VENT_CHECK_S, which must not put the trip off past max_vent_time)
    vent = st.vent_time + Ts if (
        (vented and not held and not release) or (release and st.vent_time > 0.0)
    ) else 0.0
    if vent > p.max_vent_time and not lockout:
        lockout = True  # the brake was vented too long: full demand from the next sample
    if not ok or not dem_ok:
        mode = M_FAULT
        if not ok:
            T_D = 0.0
    elif brake_dem > 0.0:
        if lockout:
            mode = M_LOCKOUT
        elif release:
            mode = M_SPEED_CHECK
        else:
            # hysteresis: protection begins once the loop holds the brake below PROTECTING of
            # the demand, and lasts while the loop limits
            protecting = wsp.limiting and (
                st.mode_id == M_SLIDE or st.mode_id == M_SPEED_CHECK
                or T_B < PROTECTING * brake_dem
            )
            mode = M_LOW_SPEED if low else (M_SLIDE if protecting else M_BRAKING)
    elif drive_dem > 0.0:
        protecting = wkp.limiting and (
            st.mode_id == M_SKID or T_D < PROTECTING * drive_dem
        )
        mode = M_SKID if protecting else M_TRACTION
    else:
        mode = M_IDLE
    slide_time = 0.0
    if mode == M_SLIDE or mode == M_SPEED_CHECK:
        slide_time = st.slide_time + Ts
    omega_keep = omega if math.isfinite(omega) else math.nan
    s_keep = s if ok else math.nan
    v_s_keep = v_s if ok else math.nan
    v_last = v if ok else math.nan
    return (
        ControllerOutput(T_D_ref=T_D, T_B_ref=T_B, mode_id=mode, s_ref=s_R, v_s_ref=v_s_R),
        ControllerState(
            wsp=wsp,
            wkp=wkp,
            low_speed=low,
            mode_id=mode,
            last_brake_demand=last_brake,
            vent_time=vent,
            lockout=lockout,
            s_ref=s_R,
            v_s_ref=v_s_R,
            check_clock=clock,
            seek_b=sb,
            seek_d=sd,
            omega_prev=omega_keep,
            omega_prev2=st.omega_prev,
            s_prev=s_keep,
            v_s_prev=v_s_keep,
            torques_prev=torques,
            brake_prev=T_B,
            slide_time=slide_time,
            ramp=ramp,
            check_hold=hold,
            check_every=every,
            check_v0=check_v0,
            check_a0=check_a0,
            check_t0=check_t0,
            check_wf=wf,
            check_ws=wsl,
            v_last=v_last,
            v_rate=v_rate,
            sdbm_index=st.sdbm_index,
        ),
    )
