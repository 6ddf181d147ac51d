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
* braking: no wheel turns faster than the vehicle moves, so the estimate is the prediction or
  the fastest wheel, whichever is higher; traction: the prediction or the slowest wheel,
  whichever is lower.  When every wheel slides at once, the prediction carries the estimate
  (corrected by the next wheel that rolls again);
* with a radar sample, a complementary correction pulls the estimate towards it at
  ``radar_gain`` [1/s].

From the estimate each SDBM's creep velocity and creepage follow as the plant computes the true
ones, eqs. (3)-(4) with the regularised speed: v_s,i = v_ref - R omega_i and
s_i = v_s,i / sqrt(v_ref^2 + v_reg^2).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from .errors import ConfigError


@dataclass(frozen=True)
class EstimatorParams:
    """Bounds of the reference speed [m/s^2], radar gain [1/s], regularisation speed [m/s]."""

    decel_max: float = 2.5
    accel_max: float = 1.5
    radar_gain: float = 5.0
    v_reg: float = 0.01

    def __post_init__(self) -> None:
        for name in ('decel_max', 'accel_max', 'v_reg'):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise ConfigError(f'estimator: {name} must be a number > 0, got {val!r}')
        if not (math.isfinite(self.radar_gain) and self.radar_gain >= 0):
            raise ConfigError(f'estimator: radar_gain must be >= 0, got {self.radar_gain!r}')


@dataclass(frozen=True)
class Estimate:
    """One sample of the estimator: the reference speed and every SDBM's creep from it."""

    v_ref: float
    v_s: tuple[float, ...]
    s: tuple[float, ...]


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
) -> Estimate:
    """
    Return the estimate of this sample.

    ``v_prev``: the previous reference speed (None at the start); ``wheel_speeds``: R omega of
    every SDBM [m/s] as measured (``wheel_prev``: the previous sample's); ``demand``: the
    driver's demand (< 0 brake, > 0 drive); ``radar``: the radar's speed [m/s] or None;
    ``torques``: (T_D, T_B) of every SDBM over the last interval [N m] and ``vehicle`` the
    :class:`~sdbm_ros.core.vehicle.VehicleParams`, for the prediction (without them the estimate
    may only move at the bounds).
    """
    ws = [float(w) for w in wheel_speeds]
    if v_prev is None or not math.isfinite(v_prev):
        v = max(ws) if demand <= 0.0 else min(ws)
    else:
        lo, hi = v_prev - p.decel_max * dt, v_prev + p.accel_max * dt
        if torques is not None and vehicle is not None and wheel_prev is not None:
            vp = vehicle
            net = sum(tb - td for td, tb in torques)
            spin = sum(w - w0 for w, w0 in zip(ws, wheel_prev))  # sum of R domega over dt
            pred = v_prev - dt * net / (vp.R * vp.k * vp.M) - (vp.lam - 1.0) / (vp.n * vp.k) * spin
            pred = min(max(pred, lo), hi)
        else:
            pred = lo if demand <= 0.0 else hi  # the bound alone
        if demand <= 0.0:
            v = min(max(pred, max(ws)), hi)  # braking: no wheel is faster than the vehicle
        else:
            v = max(min(pred, min(ws)), lo)  # traction: no wheel is slower than the vehicle
    if radar is not None and math.isfinite(radar):
        v += min(p.radar_gain * dt, 1.0) * (radar - v)
    v = max(v, 0.0)
    nu = math.sqrt(v * v + p.v_reg * p.v_reg)
    v_s = tuple(v - w for w in ws)  # eq. (3) with the estimate
    return Estimate(v_ref=v, v_s=v_s, s=tuple(x / nu for x in v_s))  # eq. (4), regularised
