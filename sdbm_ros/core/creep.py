"""
Polach creep-force model of the wheel-rail contact, eqs. (12)-(15) and (40).

All functions accept floats or numpy arrays and broadcast.  Units:

* ``s``   longitudinal creepage [-], eq. (4); > 0 braking, < 0 driving
* ``v_s`` creep velocity v - R omega [m/s], eq. (3)
* ``v``   vehicle velocity [m/s]
* ``f_x`` non-dimensional creep force (creep force / normal force) [-]

The creep force depends on the creepage through the shape function of
eq. (12) and on the creep velocity through the friction coefficient of
eq. (13).  In the paper's vehicle model both are tied together by
``v_s = s v``; :func:`creep_force_curve` evaluates that curve for a fixed
vehicle speed, which is what Fig. 4 shows.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import math
from typing import Mapping, NamedTuple

import numpy as np

from .errors import check_keys, ConfigError

TWO_OVER_PI = 2.0 / math.pi


@dataclass(frozen=True)
class PolachParams:
    """
    Parameters of the Polach creep-force curve.

    Attributes
    ----------
    mu0 : float
        Maximum friction coefficient at zero creep velocity [-], eq. (13).
    A : float
        Ratio mu_inf / mu0 of limit friction to maximum friction [-], eq. (14).
    B : float
        Exponential friction decrease with creep velocity [s/m], eq. (13).
    KA, KS : float
        Shape coefficients of eq. (12) [-], both > 0.

    """

    mu0: float
    A: float
    B: float
    KA: float = 250.0
    KS: float = 100.0

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if (
                not isinstance(val, (int, float))
                or isinstance(val, bool)
                or not math.isfinite(val)
            ):
                raise ConfigError(
                    f'creep parameter {f.name!r} must be a finite number, got {val!r}'
                )
        if not 0.0 < self.mu0 <= 2.0:
            raise ConfigError(f"creep parameter 'mu0' must be in (0, 2], got {self.mu0}")
        if not 0.0 <= self.A <= 1.0:
            raise ConfigError(
                f"creep parameter 'A' (mu_inf/mu0, eq. 14) must be in [0, 1], got {self.A}"
            )
        if self.B < 0.0:
            raise ConfigError(f"creep parameter 'B' [s/m] must be >= 0, got {self.B}")
        if self.KA <= 0.0 or self.KS <= 0.0:
            raise ConfigError(
                f"creep parameters 'KA' and 'KS' must be > 0, got KA={self.KA}, KS={self.KS}"
            )

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str = 'creep') -> 'PolachParams':
        """Build from a mapping such as a YAML section; names the bad field."""
        check_keys(
            data,
            known={f.name for f in fields(cls)},
            required=('mu0', 'A', 'B'),
            where=where,
            what='creep parameter',
        )
        try:
            return cls(
                **{
                    k: float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
                    for k, v in data.items()
                }
            )
        except ConfigError as exc:
            raise ConfigError(f'{where}: {exc}') from None

    def as_dict(self) -> dict:
        """Return mu0, A, B, KA, KS as a plain mapping."""
        return asdict(self)


#: The paper's named rail conditions.
NAMED_SETS: dict[str, PolachParams] = {
    # Fig. 4: dry rails
    'dry': PolachParams(mu0=0.5, A=0.4, B=0.6),
    # Fig. 5: phase-portrait conditions
    'fig5': PolachParams(mu0=0.1, A=0.6, B=0.4),
    # Fig. 6: nominal slippery rails
    'fig6': PolachParams(mu0=0.1, A=0.4, B=0.6),
    # Fig. 7: critical slippery rails (steeper falling branch)
    'fig7': PolachParams(mu0=0.15, A=0.15, B=0.95),
    # rail conditions of the track files (sdbm_ros.core.track): illustrative values inside the
    # ranges usually quoted for them (wet 0.15-0.25, leaves 0.05-0.1, oil or grease below 0.05),
    # not measurements; the falling-branch shape (A, B) is the paper's Fig. 6 one
    'wet': PolachParams(mu0=0.2, A=0.4, B=0.6),
    'leaves': PolachParams(mu0=0.08, A=0.3, B=0.8),
    'oil': PolachParams(mu0=0.05, A=0.4, B=0.6),
}


def named_set(name: str) -> PolachParams:
    """Return one of :data:`NAMED_SETS` or raise a ConfigError listing them."""
    try:
        return NAMED_SETS[name]
    except KeyError:
        raise ConfigError(
            f'unknown creep parameter set {name!r}; known: {sorted(NAMED_SETS)}'
        ) from None


class Creep(NamedTuple):
    """A creep-force set as plain numbers (what the compiled batch engine passes around)."""

    mu0: float
    A: float
    B: float
    KA: float
    KS: float


def friction_coefficient(v_s, p: PolachParams):
    """Friction coefficient mu(v_s) [-], eq. (13)."""
    return p.mu0 * ((1.0 - p.A) * np.exp(-p.B * np.abs(v_s)) + p.A)


def shape(s, p: PolachParams):
    """Creepage shape function of eq. (12) without mu: in (-1, 1), odd in s."""
    a = p.KA * s
    return TWO_OVER_PI * (a / (1.0 + a * a) + np.arctan(p.KS * s))


def creep_force(s, v_s, p: PolachParams):
    """Non-dimensional creep force f_x(s, v_s) [-], eqs. (12)-(13)."""
    return friction_coefficient(v_s, p) * shape(s, p)


def creep_force_partials(s: float, v_s: float, p: PolachParams) -> tuple[float, float, float]:
    """
    F_x and its partial derivatives w.r.t. s and v_s, for scalars.

    Returns ``(f_x, df_x/ds, df_x/dv_s)``.  This is the integrator's inner
    loop, so it uses :mod:`math` on floats; it evaluates the same eqs. (12)
    and (13) as :func:`creep_force`, and ``test_creep`` checks the two agree.
    The kink of |v_s| in eq. (13) at v_s = 0 gets the one-sided derivative
    with sign(0) = 0.
    """
    e = math.exp(-p.B * abs(v_s))
    mu = p.mu0 * ((1.0 - p.A) * e + p.A)
    dmu = -p.mu0 * (1.0 - p.A) * p.B * e * (1.0 if v_s > 0.0 else -1.0 if v_s < 0.0 else 0.0)
    a = p.KA * s
    b = p.KS * s
    den = 1.0 + a * a
    sh = TWO_OVER_PI * (a / den + math.atan(b))
    dsh = TWO_OVER_PI * (p.KA * (1.0 - a * a) / (den * den) + p.KS / (1.0 + b * b))
    return mu * sh, mu * dsh, dmu * sh


def creep_force_curve(s, v, p: PolachParams):
    """Creep-force curve f_x(s) at fixed vehicle speed v [m/s] (v_s = s v), Fig. 4."""
    return creep_force(s, np.multiply(s, v), p)


def creep_force_curve_slope(s, v, p: PolachParams):
    """
    Total slope d f_x / d s of the full curve (12)-(13) at fixed v.

    Analytic derivative of :func:`creep_force_curve`:
    df/ds = mu(v_s) shape'(s) + v mu'(v_s) shape(s) with v_s = s v.
    Compare with :func:`creep_force_approx_slope` (eq. 40) to see where the
    approximation (15) holds.
    """
    s = np.asarray(s, dtype=float)
    v_s = s * v
    e = np.exp(-p.B * np.abs(v_s))
    mu = p.mu0 * ((1.0 - p.A) * e + p.A)
    dmu = -p.mu0 * (1.0 - p.A) * p.B * e * np.sign(v_s)
    a = p.KA * s
    b = p.KS * s
    dsh = TWO_OVER_PI * (p.KA * (1.0 - a * a) / (1.0 + a * a) ** 2 + p.KS / (1.0 + b * b))
    return mu * dsh + v * dmu * shape(s, p)


def creep_force_approx(s, v, p: PolachParams):
    """Approximation (15) of the creep force for |s| > 0.1: mu(v|s|) sgn(s)."""
    return p.mu0 * ((1.0 - p.A) * np.exp(-p.B * v * np.abs(s)) + p.A) * np.sign(s)


def creep_force_approx_slope(s, v, p: PolachParams):
    """Slope of the approximation, eq. (40): mu0 (A - 1) B v exp(-B v |s|)."""
    return p.mu0 * (p.A - 1.0) * p.B * v * np.exp(-p.B * v * np.abs(s))


def peak(v: float, p: PolachParams, *, sign: float = 1.0) -> tuple[float, float]:
    """
    Creepage and value of the creep-force maximum at vehicle speed v.

    Returns ``(s_peak, f_peak)`` for braking (``sign=+1``) or the minimum for
    driving (``sign=-1``).  Found on a log grid and refined by bisection on
    the analytic slope, so it is exact to ~1e-10 in s (:func:`peaks`, one speed).
    """
    s_pk, f_pk = peaks(np.array([float(v)]), p, sign=sign)
    return float(s_pk[0]), float(f_pk[0])


def peaks(v, p: PolachParams, *, sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Return :func:`peak` at each of the speeds ``v`` [m/s] (arrays of s_peak and f_peak)."""
    v = np.asarray(v, dtype=float).reshape(-1)
    grid = np.logspace(-5, 0.5, 600)
    f = creep_force_curve(sign * grid[None, :], v[:, None], p) * sign
    i = np.argmax(f, axis=1)
    lo = grid[np.maximum(i - 1, 0)]
    hi = grid[np.minimum(i + 1, grid.size - 1)]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        up = creep_force_curve_slope(sign * mid, v, p) > 0.0
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    s_pk = 0.5 * (lo + hi)
    f_pk = creep_force_curve(sign * s_pk, v, p)
    # still rising at |s| = 3: no interior peak
    edge = i == grid.size - 1
    s_pk = np.where(edge, grid[-1], s_pk)
    f_pk = np.where(edge, sign * f[np.arange(v.size), -1], f_pk)
    return sign * s_pk, f_pk
