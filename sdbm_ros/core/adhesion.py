"""
Adhesion-seeking references: move the creepage reference to the creep-force peak of the rail.

The paper's WSP holds a fixed creepage s_R = 0.3.  On low adhesion at speed the creep-force peak
of Polach's model lies at s = 0.01-0.08 (friction falls with creep velocity, eq. 13), so a fixed
0.3 brakes on the far falling side and wastes up to half the adhesion.  This module estimates,
from what an SDBM measures, the creep-force coefficient and its slope against creepage, and moves
the reference to the peak (or a configured margin past it).

Estimate of the creep-force coefficient
---------------------------------------
From eq. (2), I_C domega/dt = R f_x k M g / n + T_D - T_B, with the actual (measured) drive and
brake torques and the measured wheel speed:

    f_hat = (I_C domega/dt - T_D + T_B) / (R k M g / n)

The wheel's inertia I_C and its load R k M g / n are the SDBM's own data; neither the rail's
Polach parameters nor mu are used.

Slope and the seeking law (extremum seeking with a dither)
----------------------------------------------------------
A small sinusoidal dither d(t) = a s_c sin(2 pi f_d t) is added to the centre reference s_c;
the loop makes the wheel follow it, so the creepage and the force move together at f_d.  Both
are high-passed (time constant 1 / (2 pi f_d)) and their covariance and the creepage's variance
are averaged exponentially over ``avg_periods`` dither periods; their ratio is the local slope
df/ds, a recursive least-squares estimate of f = f_0 + b (s - s_0) with forgetting (the
continuous form of RLS with one regressor).  The law moves the centre by

    ds_c/dt = gain * s_c * clip(b s_c / f_hat + margin, -1, 1)

bounded by ``rate_max``: up the rising side (elasticity b s / f > 0), down the falling side,
standing where the elasticity is -margin (0: the peak).  The centre stays within
[s_min, s_max] and holds (no adaptation) while the estimate lacks excitation, outside slide
protection, below the cut-off speed, and while the measurements are invalid.

Why this method: the literature offers slope estimation by recursive least squares or Kalman
filters, extremum seeking with a dither, and re-adhesion control by peak detection.  The peak of
a friction curve is where the slope passes zero, so any method needs the slope; without
excitation a constant creepage says nothing about it (the regressor is constant), which is why
the RLS estimate here is fed by a dither, i.e. extremum seeking.  Peak detection with a
disturbance observer (Ohishi et al., "Anti-slip re-adhesion control based on disturbance
observer considering bogie vibration") needs no dither but reacts only after the peak is passed;
Spiryagin et al. ("Design and Simulation of Rail Vehicles", and their adhesion-estimation work
for locomotive traction) and Pichlik ("Comparison of different Kalman filters types performance
for a locomotive slip control purposes") estimate the slope with Kalman filters, which need a
model of how adhesion varies.  The dithered RLS is the smallest of these that works without a
rail model, and its parameters have plain meanings.

The same law seeks the creep-velocity reference when driving (v_s < 0): the traction force
coefficient is -f_hat and the centre is |v_s,R|.

Numbers: the defaults below (dither 1 Hz of 10 % of the reference, averaging over 2 periods,
start at s = 0.05, bounds 0.01-0.3) are this package's own, tuned on the shipped scenarios and
tracks and on a box of rails not shipped; see docs/vehicle.md.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import NamedTuple

from .errors import ConfigError


@dataclass(frozen=True)
class SeekParams:
    """
    The adhesion-seeking law of one loop (braking: creepage; driving: creep velocity).

    Attributes
    ----------
    enabled : seek the peak; False holds the fixed reference (the paper's)
    start : the reference it starts from when the loop first limits [-] or [m/s]
    lo, hi : bounds of the reference [-] or [m/s]
    dither : dither amplitude as a share of the reference [-]
    dither_hz : dither frequency [Hz]
    avg_periods : averaging of the slope estimate, in dither periods [-]
    gain : adaptation speed [1/s] (relative change of the reference per second at elasticity 1)
    rate_max : fastest change of the reference [1/s for creepage, m/s^2 for creep velocity]
    margin : target elasticity -margin: 0 is the peak, > 0 stands past it on the falling side
    min_excitation : least creepage (creep velocity) variance, relative to the dither's, for an
        estimate to count [-]

    """

    enabled: bool = True
    start: float = 0.05
    lo: float = 0.01
    hi: float = 0.3
    dither: float = 0.1
    dither_hz: float = 1.0
    avg_periods: float = 2.0
    gain: float = 1.0
    rate_max: float = 0.05
    margin: float = 0.05
    min_excitation: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name == 'enabled':
                if not isinstance(val, bool):
                    raise ConfigError(
                        f'adaptive reference: enabled must be true or false, got {val!r}'
                    )
                continue
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not math.isfinite(val)
            ):
                raise ConfigError(
                    f'adaptive reference: {f.name} must be a finite number, got {val!r}'
                )
        if not 0.0 < self.lo <= self.start <= self.hi:
            raise ConfigError(
                f'adaptive reference: needs 0 < lo <= start <= hi, got lo = {self.lo}, '
                f'start = {self.start}, hi = {self.hi}'
            )
        checks = (
            (0.0 <= self.dither < 0.5, 'dither must be in [0, 0.5)'),
            (self.dither_hz > 0.0, 'dither_hz must be > 0'),
            (self.avg_periods >= 0.5, 'avg_periods must be >= 0.5'),
            (self.gain >= 0.0, 'gain must be >= 0'),
            (self.rate_max > 0.0, 'rate_max must be > 0'),
            (-0.5 <= self.margin <= 0.9, 'margin must be in [-0.5, 0.9]'),
            (0.0 < self.min_excitation <= 1.0, 'min_excitation must be in (0, 1]'),
        )
        for ok, msg in checks:
            if not ok:
                raise ConfigError(f'adaptive reference: {msg}, got {self}')

    def as_dict(self) -> dict:
        """Return the parameters as a plain mapping (the YAML form)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: driving: the creep-velocity reference |v_s,R| [m/s] seeks the traction peak
DRIVE_SEEK = SeekParams(start=0.3, lo=0.05, hi=6.0, rate_max=1.0)


class SeekState(NamedTuple):
    """The seeking law between samples (a NamedTuple: the batch engine compiles its steps)."""

    centre: float = math.nan  # the reference without the dither (nan: not started)
    phase: float = 0.0  # dither phase [rad]
    lp_f: float = math.nan  # low-passed force coefficient and creepage (high-pass = x - lp)
    lp_x: float = math.nan
    c_fx: float = 0.0  # covariance of the high-passed force and creepage
    c_xx: float = 0.0  # variance of the high-passed creepage
    f_mean: float = 0.0  # averaged force coefficient
    slope: float = math.nan  # the last estimate df/dx (nan: not enough excitation)

    def reference(self, p: SeekParams, hi: float | None = None) -> float:
        """Return the reference with its dither (see :func:`seek_reference`)."""
        return seek_reference(self, p, p.hi if hi is None else hi)


def seek_reference(st: SeekState, p: SeekParams, hi: float) -> float:
    """Return the reference with its dither (the centre alone before the loop starts)."""
    top = max(min(p.hi, hi), p.lo)
    c = min(p.start if math.isnan(st.centre) else st.centre, top)
    return c * (1.0 + p.dither * math.sin(st.phase))


def seek_step(
    st: SeekState, p: SeekParams, f: float, x: float, dt: float, adapt: bool,
    hi: float | None = None,
) -> SeekState:
    """
    One sample of the seeking law.

    ``f``: the force coefficient estimate in the loop's own sense (> 0 braking force when
    braking, traction force when driving); ``x``: the loop's measured variable (creepage when
    braking, |creep velocity| when driving); ``adapt``: the loop is limiting (the wheel is on the
    reference) and the measurements are valid.  While not adapting the centre holds, the dither
    stops and the estimate restarts when adapting starts again.  ``hi`` lowers the upper bound
    (the controller's s_ref or |v_s,R|: the highest reference the seeking may choose).
    """
    if not p.enabled:
        return st
    if not adapt or not (math.isfinite(f) and math.isfinite(x)):
        return SeekState(centre=st.centre, phase=0.0, lp_f=math.nan, lp_x=math.nan, c_fx=0.0,
                         c_xx=0.0, f_mean=st.f_mean, slope=math.nan)
    top = p.hi if hi is None else max(min(p.hi, hi), p.lo)
    centre = min(p.start, top) if math.isnan(st.centre) else min(st.centre, top)
    w = 2.0 * math.pi * p.dither_hz
    a_hp = min(w * dt, 1.0)  # the high-pass corner at the dither frequency
    a_avg = min(dt * p.dither_hz / p.avg_periods, 1.0)
    if math.isnan(st.lp_f):
        lp_f, lp_x, c_fx, c_xx, f_mean = f, x, 0.0, 0.0, f
    else:
        lp_f = st.lp_f + a_hp * (f - st.lp_f)
        lp_x = st.lp_x + a_hp * (x - st.lp_x)
        hf, hx = f - lp_f, x - lp_x
        c_fx = st.c_fx + a_avg * (hf * hx - st.c_fx)
        c_xx = st.c_xx + a_avg * (hx * hx - st.c_xx)
        f_mean = st.f_mean + a_avg * (f - st.f_mean)
    # the dither's own variance at the reference: (a c)^2 / 2
    need = p.min_excitation * 0.5 * (p.dither * centre) ** 2
    slope = c_fx / c_xx if c_xx > need and c_xx > 0.0 else math.nan
    if math.isfinite(slope) and f_mean > 1e-4:
        elasticity = slope * centre / f_mean
        drive = max(-1.0, min(1.0, elasticity + p.margin))
        rate = max(-p.rate_max, min(p.rate_max, p.gain * centre * drive))
        centre = min(max(centre + rate * dt, p.lo), top)
    return SeekState(
        centre=centre,
        phase=(st.phase + w * dt) % (2.0 * math.pi),
        lp_f=lp_f,
        lp_x=lp_x,
        c_fx=c_fx,
        c_xx=c_xx,
        f_mean=f_mean,
        slope=slope,
    )


def force_estimate(omega_dot: float, T_D: float, T_B: float, I_C: float, load: float) -> float:
    """
    Return the creep-force coefficient from the wheel's balance, eq. (2) solved for f_x.

    ``omega_dot`` [rad/s^2], torques [N m], ``I_C`` [kg m^2], ``load`` = R k M g / n [N m].
    """
    return (I_C * omega_dot - T_D + T_B) / load
