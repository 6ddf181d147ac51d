"""
The vehicle's reference speed from what a WSP measures.

That is the wheel speeds of every SDBM, and a radar when there is one.

The paper's controller reads the true vehicle speed v (eqs. 3-4 need it for the creep velocity
and the creepage).  A WSP has only its wheel-speed sensors, and estimates v the way WSP systems
do:

* a prediction from the torques the SDBMs apply (the brake's and the drive's actual torques,
  which an SDBM measures): the body's acceleration is what the wheels' torques leave after
  spinning the wheels, from eqs. (1)-(2) and (9) summed over the n SDBMs,
  dv/dt = -(sum (T_B,i - T_D,i) / (R k M)) - ((lambda - 1) / (n k)) sum R domega_i/dt,
  bounded to ``decel_max`` and ``accel_max``;
* braking: no braked wheel turns faster than the vehicle moves, so the estimate is the
  prediction or the fastest wheel, whichever is higher; traction: the prediction or the
  slowest wheel, whichever is lower, except while every wheel reads below ``v_resolved`` (a
  start from standstill, where the encoders' teeth are samples apart and a period
  measurement reads the speed of half a tooth's travel ago): then the prediction alone, up
  to that speed.  Only wheels whose torque agrees with the demand bound it: a wheel whose
  drive still beats its brake by ``free_torque`` when braking begins runs ahead of the train
  (and mirrored when driving).  When every wheel slides at once, the prediction carries the
  estimate (corrected by the next wheel that rolls again);
* with a radar sample, a complementary correction pulls the estimate towards it at
  ``radar_gain`` [1/s];
* a wheel that has been *free* for ``free_time`` (its brake and drive torque both below
  ``free_torque``: the creep force is then zero, so the wheel rolls at the vehicle's speed)
  and has *settled* for as long (its speed's rate, from the difference of two low-passes of
  it, 10 ms and 40 ms, or of two at twice those (:data:`SETTLE_FILTERS`), lies between the
  prediction's 40 ms low-passed rate minus ``free_rate`` and plus ``free_rise`` [m/s^2], when
  braking; mirrored when driving: a wheel that rolls with a decelerating train cannot gain
  on it, so one the rail still pushes up slides) pulls the estimate towards itself from both
  sides at
  ``free_gain`` [1/s].  A released wheel on a rail whose friction falls steeply with creep
  velocity (Polach's B = 1.2) takes seconds to roll up from a deep slide: counted free before
  it settles, it pulled the estimate down with it (measured: 17 m/s of error from 160 km/h).
  This is the reference-speed check's wheel (:mod:`sdbm_ros.core.controller`): it corrects
  an estimate that ran ahead of the train (uphill), which the braking rule above (no wheel
  faster than the vehicle) never does;
* the corrections reach the published estimate through a first-order lag of ``corr_tau``
  (the prediction at once): every SDBM's lead differentiates the estimate;
* the prediction carries a learned acceleration offset ``bias`` [m/s^2]: what the torques do
  not tell, the gradient (g times the gradient, 0.2 m/s^2 on 20 per mille) and the error of the
  model's mass.  When every wheel slides the prediction runs alone; the next correction (a
  wheel that rolls again, a free wheel) measures its error over that time, and the offset
  moves ``bias_gain`` of the way to the rate that error says (the first time all the way,
  up to ``FIRST_STEP_MAX``, if it says a gradient of at least 5 per mille), within
  ``bias_max``: the sum of an episode's corrections (those of
  the ``bias_gap`` after a quiet spell) over the time the error gathered (the quiet spell and
  the episode up to its last correction) counts once, when a wheel was free in it, and it
  applies while a brake is held below ``PROTECTING_SHARE`` (90 %) of its demand.  A pull
  that left at least ``LEFT_MIN`` of its gap (a check whose wheel rolled up too late to be
  taken as rolling for long) hands what it left to the next episode: that one's rate is its
  corrections plus what its own pull left, less what the previous one left.
  Corrections less than ``bias_gap`` after the previous ones (wheels that roll, and the noise
  of their sensors) teach it nothing.  Measured on leaves with a 20 per mille downhill
  gradient (``sdbm acceptance``, downhill_100): without it the estimate fell 0.2 m/s behind
  the train every second of sliding, and every check corrected it by up to 1 m/s.

Adhesion (reference-speed) estimation of this kind is described in the WSP literature, e.g.
M. Spiryagin et al., "Design and Simulation of Rail Vehicles" (CRC Press, 2014), on adhesion
and wheel slide control; the gains and thresholds here are this package's numbers.

From the estimate each SDBM's creep velocity and creepage follow as the plant computes the true
ones, eqs. (3)-(4) with the regularised speed: v_s,i = v_ref - R omega_i and
s_i = v_s,i / sqrt(v_ref^2 + v_reg^2).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from .errors import ConfigError


#: the learned offset applies while a brake is held below this share of its SDBM's demand (a
#: WSP limiting it: the wheels slide); this package's number, measured on the acceptance
#: programme (``sdbm acceptance``: 0.225, the share of a WSP venting the brake, left the offset
#: off on leaves, where the WSP holds the brakes at about half the demand, and the estimate fell
#: behind the train at the gradient's rate between the checks on 20 per mille downhill)
PROTECTING_SHARE = 0.9

#: the learned offset moves at most this far per episode [m/s^2]: an episode measures the error
#: the prediction gathered since the previous correction, and after a check that corrected only
#: part of an error gathered over 30 s the rest came 1.3 s later and was taken for a rate of
#: 1.1 m/s^2 (measured on mu0 = 0.03, A = 0.1, B = 0.15, 20 per mille downhill from 160 km/h:
#: the offset went from +0.30 to -0.27, the estimate fell behind the train for good and the
#: wheels locked); this package's number
BIAS_STEP_MAX = 0.1
#: the first episode learned from (nothing learned yet) takes the whole rate its error says
#: (``bias_gain`` applies from the second), up to this [m/s^2] (g times 20 per mille, the
#: steepest gradient of the rail grid and the acceptance programme).  Uphill, until the first
#: check the estimate runs ahead of the train and the wheels held at the measured reference
#: roll at almost no true creepage; after a first episode at bias_gain (0.5), capped at
#: BIAS_STEP_MAX, half the gradient was left to the next checks (measured on the rail grid,
#: mu0 = 0.12, A = 0.1, B = 1.2 from 40 km/h on 20 per mille uphill: the estimate 0.1 m/s above
#: the train for the next 2 s); this package's number
FIRST_STEP_MAX = 0.2
#: ... when that rate is at least this [m/s^2] (5 per mille): a smaller one is as much the
#: sensors' lag and the model's error as a gradient (fig6, level: the first check said
#: 0.03 m/s^2, learned whole it put the estimate off by a few cm/s until the next check, whose
#: correction stepped every wheel's brake reference by up to 440 N m at once; p99 step 201 ->
#: 271 N m, with this 221); this package's number
FIRST_RATE_MIN = 0.05


@dataclass(frozen=True)
class EstimatorParams:
    """Bounds of the reference speed [m/s^2], radar gain [1/s], regularisation speed [m/s]."""

    decel_max: float = 2.5
    accel_max: float = 1.5
    radar_gain: float = 5.0
    v_reg: float = 0.01
    free_torque: float = 50.0  # N m: a wheel with less brake and drive torque is free
    # s: ... for this long (the wheel's spin-up once the brake is off: a check's release of
    # 0.45 s leaves about 0.1 s of pull after the brake's 70 ms lag has taken 4 kN m below
    # 50 N m; 0.15 s left none, and the estimate ran ahead of the train uncorrected)
    free_time: float = 0.05
    free_gain: float = 20.0  # 1/s: the free wheel's pull on the estimate
    #: m/s^2: a free wheel pulls only once its speed's rate is below this (braking; above its
    #: negative when driving): a wheel that still spins up from a slide does not roll yet
    free_rate: float = 0.5
    #: m/s^2: ... and only while it rises no faster than this above the prediction's rate
    #: (braking; falls, when driving): a released wheel that the rail still pushes up slides
    free_rise: float = 0.1
    bias_gain: float = 0.5  # share of the measured prediction error taken per correction [-]
    bias_gap: float = 0.5  # s: corrections closer than this to the previous ones teach nothing
    bias_max: float = 0.5  # m/s^2: bound of the learned offset (0 = no learning)
    #: m/s: driving, wheel speeds below this say too little: from standstill an encoder of
    #: 100 teeth gives its first speed after about a tooth's travel (29 mm; 0.25 s on fig7's
    #: start), and the estimate, held at the slowest wheel's 0 by the traction rule, stayed
    #: 0.2 m/s behind the train for good: the skid protection read that as wheelspin and held
    #: the drive at 3-8 % of the demand (measured: fig7 with measured speeds, traction 1 % of
    #: the rail's peak).  Past the first teeth a period measurement reads the speed of half a
    #: tooth ago: at 1 m/s/s, 0.05 m/s behind at 0.3 m/s, 0.02 m/s at 1 m/s, and nothing lifts
    #: a low estimate in traction (measured with 0.3 m/s here: 0.15 m/s behind the train on
    #: fig7 for good, the traction at 0.47 of the rail's peak with 0.02 rad/s of encoder
    #: noise; with 1 m/s, 0.96).  Below it the prediction carries the estimate, at most up to it
    v_resolved: float = 1.0
    #: s: the published reference speed follows the prediction at once and each correction
    #: (the braking bound of a wheel faster than the estimate, a free wheel's pull, the radar)
    #: through a first-order lag of this time constant; 0: at once.  A correction moves every
    #: SDBM's measured creepage at once, and each lead differentiates it: a check's wheel that
    #: lifted the estimate by 0.02 m/s in two samples stepped every other wheel's brake
    #: reference by 270-400 N m a sample (fig6, measured speeds: p99 step 253 N m; with 0.15 s,
    #: 182 N m together with the low-speed schedule, :class:`~sdbm_ros.core.controller.LoopParams`)
    corr_tau: float = 0.15

    def __post_init__(self) -> None:
        for name in ('decel_max', 'accel_max', 'v_reg', 'free_time', 'bias_gap', 'v_resolved'):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise ConfigError(f'estimator: {name} must be a number > 0, got {val!r}')
        for name in (
            'radar_gain', 'free_torque', 'free_gain', 'bias_max', 'free_rate', 'free_rise',
            'corr_tau',
        ):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise ConfigError(f'estimator: {name} must be >= 0, got {val!r}')
        if not 0.0 <= self.bias_gain <= 1.0:
            raise ConfigError(f'estimator: bias_gain must be in [0, 1], got {self.bias_gain!r}')


@dataclass(frozen=True)
class Estimate:
    """One sample of the estimator: the reference speed and every SDBM's creep from it."""

    v_ref: float
    v_s: tuple[float, ...]
    s: tuple[float, ...]
    #: the estimator's memory: the learned acceleration offset [m/s^2], the time since the
    #: last correction [s], how long the prediction had run alone before the latest episode of
    #: corrections and how long ago that began [s], and how long each wheel has been free [s]
    bias: float = 0.0
    since: float = 0.0
    alone: float = 0.0
    episode: float = 0.0
    free: tuple[float, ...] = ()
    #: the latest episode: the sum of its corrections [m/s], whether a wheel was free in it,
    #: and whether it has been learned from
    ep_corr: float = 0.0
    ep_free: bool = False
    ep_done: bool = True
    #: each wheel's speed low-passed at 10 ms and at 40 ms [m/s]: their difference is 30 ms
    #: times its rate (the free wheel's settling)
    w_fast: tuple[float, ...] = ()
    w_slow: tuple[float, ...] = ()
    w_fast2: tuple[float, ...] = ()  # the second pair of SETTLE_FILTERS
    w_slow2: tuple[float, ...] = ()
    #: how long each free wheel's rate has been within the settling window [s], and the
    #: prediction's rate low-passed at 40 ms [m/s^2]
    settled: tuple[float, ...] = ()
    a_f: float = math.nan
    #: how many episodes the offset has learned from, and when in the latest episode its last
    #: correction came [s]
    learned: int = 0
    ep_last: float = 0.0
    #: the estimate before ``corr_tau``'s lag (the estimator's own memory) [m/s], and the part
    #: of the corrections the published one (``v_ref``) has yet to take [m/s]
    v_raw: float = math.nan
    lag: float = 0.0
    #: what the latest free wheel's pull left of the gap between it and the estimate (its
    #: speed less the estimate after the pull [m/s]; 0 after a correction by the braking or
    #: traction bound), and what it had left when the latest episode began (LEFT_MIN)
    left: float = 0.0
    left0: float = 0.0


#: the settle test's two pairs of low-passes of each wheel's speed [s]: a wheel has settled
#: while the rate of either pair, (fast - slow) / (slow - fast), lies in the window.  Encoder
#: noise of 0.02 rad/s (white, at 200 Hz) gives the 10/40 ms pair's rate a standard deviation
#: of 0.13 m/s^2 against the window's +0.1 m/s^2: a wheel rolling at a constant speed was
#: settled for 10 samples on end in 13 % of its samples (the 20/80 ms pair: 0.04 m/s^2, 95 %),
#: so with noise the checks' wheels corrected almost nothing: on fig6 at 0.02 rad/s the
#: estimate stayed 0.085 m/s above the train from the traction phase to the cut-off, every
#: check cost its half second for nothing, and the wheels held the measured reference at half
#: the true creepage below 3 m/s (8 noise seeds: 11.1 % over the ideal stop).  The pair at
#: twice the time constants has a third of the noise and settles a few samples later; alone
#: it took the release's pull from the wheels at 160 km/h, which roll up slowly
#: (track_long_low_adhesion: the estimate 0.5 m/s above the train between checks, 0.22 with
#: both); this package's numbers
SETTLE_FILTERS = ((0.01, 0.04), (0.02, 0.08))

#: the slower pair counts only while the prediction says the train slows by at least
#: SLOW_DECEL_MIN [m/s^2] (5 times that pair's noise) and the wheel slows by at least
#: SLOW_RATE_SHARE of the prediction's rate (braking; mirrored when driving): a released wheel
#: that slides is pushed up by the rail (its speed rises, or stays), one that rolls with a
#: braking train slows with it.  Without them the pair took released wheels sliding deep on
#: mu0 0.03, A 0.1, B 1.2 (sliding friction 0.003) from 160 km/h for rolling ones, at all three
#: gradients of the rail grid: the estimate 37-111 m/s off, every wheel locked; with them
#: those stops are 0.12.4's (0.938, 0.965); this package's numbers
SLOW_DECEL_MIN = 0.2
SLOW_RATE_SHARE = 0.5

#: a free wheel's pull that leaves at least this much [m/s] of the gap between it and the
#: estimate (the check's release ended first) has not corrected the whole error: the next
#: episode's corrections include what it left, and the learned offset takes the error gathered
#: between the two, the new gap less the one left.  Without it the rest of an error gathered
#: over 40 s was taken for a rate of the 9 s since the partial correction (measured with
#: 0.02 rad/s of encoder noise on mu0 = 0.03, A = 0.7, B = 0.15 from 160 km/h, 20 per mille
#: uphill: at 160 km/h the released wheels roll up too late for the estimator to take them as
#: rolling for more than a few samples, the estimate ran up to 8 m/s ahead of the train, and
#: the offset learned -0.26 m/s^2 against the gradient's -0.196; the estimate fell behind the
#: train at 0.06 m/s^2 and every wheel locked at 3.3 km/h; with it the offset learns -0.196
#: from the first check and no wheel locks).  Below it the gap left is the wheel's noise
#: (the encoder's 0.02 rad/s: a few cm/s), which taught the offset nothing but its noise
#: (track_sudden_drop with that noise: 5.7 -> 6.8 % over the ideal stop without the floor);
#: this package's number
LEFT_MIN = 0.1


def estimator_step(
    v_prev: float | None,
    wheel_speeds,
    demand: float,
    radar: float | None,
    p: EstimatorParams,
    dt: float,
    *,
    torques=None,
    wheel_prev=None,
    vehicle=None,
    prev: Estimate | None = None,
) -> Estimate:
    """
    Return the estimate of this sample.

    ``v_prev``: the previous reference speed (None at the start); ``prev``: the previous
    :class:`Estimate` (its memory: the learned offset, the free wheels), which, when given, also
    supplies ``v_prev``; ``wheel_speeds``: R omega of every SDBM [m/s] as measured
    (``wheel_prev``: the previous sample's); ``demand``: the driver's demand per SDBM (their
    mean; < 0 brake, > 0 drive); ``radar``: the radar's speed [m/s] or None; ``torques``:
    (T_D, T_B) of every SDBM over the last interval [N m] and ``vehicle`` the
    :class:`~sdbm_ros.core.vehicle.VehicleParams`, for the prediction (without them the estimate
    may only move at the bounds).
    """
    ws = [float(w) for w in wheel_speeds]
    if prev is not None:
        v_prev = prev.v_raw if math.isfinite(prev.v_raw) else prev.v_ref
    lag = prev.lag if prev is not None else 0.0
    bias = prev.bias if prev is not None else 0.0
    since = prev.since if prev is not None else 0.0
    alone = prev.alone if prev is not None else 0.0
    episode = prev.episode if prev is not None else 0.0
    ep_corr = prev.ep_corr if prev is not None else 0.0
    ep_free = prev.ep_free if prev is not None else False
    ep_done = prev.ep_done if prev is not None else True
    learned = prev.learned if prev is not None else 0
    ep_last = prev.ep_last if prev is not None else 0.0
    left = prev.left if prev is not None else 0.0
    left0 = prev.left0 if prev is not None else 0.0
    free_prev = prev.free if prev is not None and len(prev.free) == len(ws) else (0.0,) * len(ws)
    settled_prev = (
        prev.settled if prev is not None and len(prev.settled) == len(ws) else (0.0,) * len(ws)
    )
    settled = (0.0,) * len(ws)
    a_f = math.nan
    (tf, ts), (tf2, ts2) = SETTLE_FILTERS
    if prev is not None and len(prev.w_fast) == len(ws) and len(prev.w_fast2) == len(ws):
        af, asl = min(dt / tf, 1.0), min(dt / ts, 1.0)
        w_fast = tuple(f + af * (w - f) for f, w in zip(prev.w_fast, ws))
        w_slow = tuple(f + asl * (w - f) for f, w in zip(prev.w_slow, ws))
        af, asl = min(dt / tf2, 1.0), min(dt / ts2, 1.0)
        w_fast2 = tuple(f + af * (w - f) for f, w in zip(prev.w_fast2, ws))
        w_slow2 = tuple(f + asl * (w - f) for f, w in zip(prev.w_slow2, ws))
    else:
        w_fast = w_slow = w_fast2 = w_slow2 = tuple(ws)
    if torques is not None:
        free = tuple(
            f + dt if (td < p.free_torque and tb < p.free_torque) else 0.0
            for f, (td, tb) in zip(free_prev, torques)
        )
    else:
        free = (0.0,) * len(ws)
    if v_prev is None or not math.isfinite(v_prev):
        v = max(ws) if demand <= 0.0 else min(ws)
        corr = 0.0
    else:
        lo, hi = v_prev - p.decel_max * dt, v_prev + p.accel_max * dt
        if torques is not None and vehicle is not None and wheel_prev is not None:
            vp = vehicle
            net = sum(tb - td for td, tb in torques)
            spin = sum(w - w0 for w, w0 in zip(ws, wheel_prev))  # sum of R domega over dt
            pred = v_prev - dt * net / (vp.R * vp.k * vp.M) - (vp.lam - 1.0) / (vp.n * vp.k) * spin
            # the offset is what the torques leave out while the wheels slide (a WSP holds a
            # brake below PROTECTING_SHARE of its demand); wheels that take the whole demand roll,
            # and there a wrong offset would carry the estimate away from them unchecked
            # (measured: +0.05 m/s at 5 m/s on dry rail made the WSP engage there)
            protecting = demand < 0.0 and any(tb < PROTECTING_SHARE * -demand for _, tb in torques)
            pred = min(max(pred + (dt * bias if protecting else 0.0), lo), hi)
        else:
            pred = lo if demand <= 0.0 else hi  # the bound alone
        # the bounds come from the wheels whose torque agrees with the demand: a wheel still
        # driven when the demand turns to braking runs ahead of the train until its creep
        # reverses (measured on fig6: the estimate rose to the spinning wheels, 0.1 m/s above
        # the train, and stayed there through the braking), and mirrored
        if torques is not None:
            if demand <= 0.0:
                agree = [w for w, (td, tb) in zip(ws, torques) if td - tb < p.free_torque]
            else:
                agree = [w for w, (td, tb) in zip(ws, torques) if tb - td < p.free_torque]
        else:
            agree = ws
        if not agree:
            v = pred  # no wheel bounds the vehicle's speed yet
        elif demand <= 0.0:
            v = min(max(pred, max(agree)), hi)  # braking: no wheel is faster than the vehicle
        elif max(agree) < p.v_resolved:
            # traction from (near) standstill: no wheel speed is resolved yet; the prediction
            # alone, up to the speed the wheels would resolve
            v = max(min(pred, p.v_resolved), lo)
        else:
            v = max(min(pred, min(agree)), lo)  # traction: no wheel is slower than the vehicle
        # a free wheel rolls at the vehicle's speed: it pulls from both sides, once it has
        # settled: its rate ((fast - slow) / 30 ms) is the prediction's within free_rate (a
        # wheel spinning up from a slide, or still falling, does not roll with the train; on a
        # rail whose sliding friction is 0.005 a released wheel spins up at only 0.5 m/s^2)
        # the prediction's rate through the wheels' 40 ms low-pass (its spin term carries
        # every wheel's sample noise: measured +-0.1 m/s^2 from one sample to the next, which
        # let a wheel spinning up at 0.16 m/s^2 through for one sample)
        a_pred = (pred - v_prev) / dt
        a_f = a_pred if prev is None or not math.isfinite(prev.a_f) else (
            prev.a_f + min(dt / 0.04, 1.0) * (a_pred - prev.a_f)
        )
        # one-sided: a free wheel's speed may fall faster than the prediction by up to
        # free_rate, but rise above it by free_rise only (braking; mirrored when driving): a
        # released wheel that the rail pushes up is still sliding (a wheel that rolls with a
        # decelerating train cannot gain on it), and the pull is there to bring down an
        # estimate that ran ahead of the train, whose wheel then falls against the prediction
        # (measured: a two-sided 0.5 m/s^2 took wheels spinning up at 0.2-0.4 m/s^2 from a
        # 3 m/s slide on mu0 = 0.03, A = 0.1, B = 1.2 for rolling ones, and the estimate and the
        # learned offset followed them down to a lock-up)
        # and it pulls only once it has been free and within that window for free_time on end
        # (a wheel's rate passes through the window when its brake comes back on)
        sign = 1.0 if demand <= 0.0 else -1.0
        g, g2 = ts - tf, ts2 - tf2
        settled = tuple(
            st + dt if (
                f > 0.0
                and (-g * p.free_rate < sign * ((wf - wsl) - g * a_f) < g * p.free_rise
                     or (-g2 * p.free_rate < sign * ((wf2 - wsl2) - g2 * a_f) < g2 * p.free_rise
                         and sign * a_f < -SLOW_DECEL_MIN
                         and sign * (wf2 - wsl2) < SLOW_RATE_SHARE * sign * a_f * g2))
            ) else 0.0
            for st, f, wf, wsl, wf2, wsl2 in zip(settled_prev, free, w_fast, w_slow, w_fast2,
                                                 w_slow2)
        )
        rolling = [
            w for w, f, st in zip(ws, free, settled) if f >= p.free_time and st >= p.free_time
        ]
        if rolling and p.free_gain > 0:
            target = max(rolling) if demand <= 0.0 else min(rolling)
            v += min(p.free_gain * dt, 1.0) * (target - v)
            left = target - v  # what the pull has yet to correct
        corr = v - pred
        if not rolling and abs(corr) > 1e-12:
            left = 0.0  # the braking (traction) bound took the estimate to a wheel
    # the learned offset: the corrections after the prediction ran alone measure its error
    # (an episode: the corrections of the bias_gap after a quiet spell of at least bias_gap,
    # e.g. a check's wheel rolling up; later ones are the rolling wheels' and their noise's).
    # Its corrections are summed and learned from once, at its end: the check's wheel corrects
    # most of the error while its brake is still decaying, before it counts as free (measured:
    # learning from the corrections of free wheels alone learned nothing, and the estimate fell
    # behind the train at the gradient's 0.2 m/s^2 between checks on 20 per mille downhill)
    if abs(corr) > 1e-12:
        if since >= p.bias_gap:  # the first correction after a quiet spell
            alone, episode, ep_corr, ep_free, ep_done = since, 0.0, 0.0, False, False
            left0 = prev.left if prev is not None else 0.0
        if episode < p.bias_gap:
            ep_corr += corr
            ep_last = episode
        since = 0.0
    else:
        since += dt
    if not ep_done and episode < p.bias_gap:
        # only with a free wheel (a check's wheel): a braked wheel that rolls again on a rail
        # that got better corrects the estimate too, but says nothing of the prediction's rate
        # (measured: learning from those flapped the modes on leaves recovering to dry rail)
        ep_free = ep_free or any(f > 0.0 for f in free)
    episode += dt
    if not ep_done and episode >= p.bias_gap:
        if ep_free and alone >= p.bias_gap and p.bias_max > 0:
            # the rate: the episode's corrections over the time the error gathered in, the
            # quiet spell and the episode up to its last correction (the free wheel also
            # corrects what the prediction gathers while it pulls: over the quiet spell alone,
            # 2 s before a check took a 20 per mille gradient for 25 per mille); a pull that
            # left LEFT_MIN or more of its gap counts what it left as error still to come, and
            # the gap the previous one left as error gathered before (not in this time)
            now = left if abs(left) >= LEFT_MIN else 0.0
            before = left0 if abs(left0) >= LEFT_MIN else 0.0
            rate = (ep_corr + now - before) / (alone + ep_last)
            first = learned == 0 and abs(rate) >= FIRST_RATE_MIN
            step = (1.0 if first else p.bias_gain) * rate
            cap = FIRST_STEP_MAX if first else BIAS_STEP_MAX
            step = min(max(step, -cap), cap)
            learned += 1
            bias = min(max(bias + step, -p.bias_max), p.bias_max)
        ep_done = True
    if radar is not None and math.isfinite(radar):
        v += min(p.radar_gain * dt, 1.0) * (radar - v)
    v = max(v, 0.0)
    v_raw = v
    # what the SDBMs read: the prediction at once, the corrections (v - pred) through the lag
    if p.corr_tau > 0.0 and v_prev is not None and math.isfinite(v_prev):
        lag = (lag + (v - pred)) * math.exp(-dt / p.corr_tau)
        v = max(v - lag, 0.0)
    else:
        lag = 0.0
    nu = math.sqrt(v * v + p.v_reg * p.v_reg)
    v_s = tuple(v - w for w in ws)  # eq. (3) with the estimate
    return Estimate(
        v_ref=v, v_s=v_s, s=tuple(x / nu for x in v_s),  # eq. (4), regularised
        v_raw=v_raw, lag=lag, left=left, left0=left0,
        bias=bias, since=since, alone=alone, episode=episode, free=free,
        ep_corr=ep_corr, ep_free=ep_free, ep_done=ep_done, w_fast=w_fast, w_slow=w_slow,
        w_fast2=w_fast2, w_slow2=w_slow2,
        settled=settled, a_f=a_f, learned=learned, ep_last=ep_last,
    )
