"""
Linearisation on the unstable branch and pole variation, eqs. (28)-(53).

Transfer functions are ``(num, den)`` pairs of polynomial coefficients,
highest power first (numpy/scipy convention), in the Laplace variable.

Operating point P: vehicle speed v [m/s] (frozen, assumption (21)) and
creepage s0 on the falling branch (|s0| >= 0.1, where (15) holds).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import itertools
import math
from typing import Iterator, Mapping

import numpy as np

from .creep import creep_force_approx_slope, creep_force_curve_slope, PolachParams
from .errors import check_keys, ConfigError
from .vehicle import VehicleParams

TF = tuple[np.ndarray, np.ndarray]


# ------------------------------------------------------------ sigma and pole
def sigma_approx(v, s0, mu0, A, B, k):
    """
    sigma(v), eq. (33), with the slope of approximation (15), eq. (40) [-].

    sigma = -k/v df_x/ds = k mu0 (1 - A) B exp(-B v |s0|); broadcasts.
    """
    return k * mu0 * (1.0 - A) * B * np.exp(-B * np.multiply(v, np.abs(s0)))


def sigma_full(v, s0, cp: PolachParams, k: float):
    """
    sigma(v), eq. (33), with the slope of the full Polach curve (12)-(13) [-].

    Differs from :func:`sigma_approx` where (15) does not hold (small |s0|,
    near the peak, where it even changes sign: the stable branch).
    """
    return -k / np.asarray(v, dtype=float) * creep_force_curve_slope(s0, v, cp)


def sigma_from_eq40(v, s0, cp: PolachParams, k: float):
    """
    Compute the same as :func:`sigma_approx` via :func:`creep_force_approx_slope`.

    (eq. 40) of a creep set.
    """
    return -k / np.asarray(v, dtype=float) * creep_force_approx_slope(s0, v, cp)


def pole(sigma, vp: VehicleParams):
    """Pole of G_WR1 and G_WR2, eq. (36): s_P = g/(lambda - 1) sigma [rad/s]."""
    return vp.g / (vp.lam - 1.0) * np.asarray(sigma)


# -------------------------------------------------------- transfer functions
def g_wr2(v: float, p: float, vp: VehicleParams) -> TF:
    """G_WR2(s) = (eta / v) / (s - s_P), eq. (35): S(s) = -G_WR2 (T_D - T_B)."""
    return np.array([vp.eta / v]), np.array([1.0, -p])


def g_wr1(p: float, vp: VehicleParams) -> TF:
    """
    G_WR1(s) = eta / (s - s_P), eq. (38): V_s(s) = -G_WR1 (T_D - T_B).

    G_WR2 = G_WR1 / v (39).
    """
    return np.array([vp.eta]), np.array([1.0, -p])


def g_lag(tau: float) -> TF:
    """G_D (48) or G_B (49): 1 / (tau s + 1)."""
    return np.array([1.0]), np.array([tau, 1.0]) if tau > 0 else np.array([1.0])


def tf_mul(*tfs: TF, gain: float = 1.0) -> TF:
    """Multiply two transfer functions given as (num, den) polynomial pairs."""
    num, den = np.array([gain]), np.array([1.0])
    for n, d in tfs:
        num, den = np.convolve(num, n), np.convolve(den, d)
    return num, den


def g_sk(p: float, T_drive: float, vp: VehicleParams) -> TF:
    """G_SK = V_s / T_D,ref = -G_D G_WR1, eqs. (50)/(52)."""
    return tf_mul(g_lag(T_drive), g_wr1(p, vp), gain=-1.0)


def g_sl(v: float, p: float, T_brake: float, vp: VehicleParams) -> TF:
    """G_SL = S / T_B,ref = G_B G_WR2, eqs. (51)/(53)."""
    return tf_mul(g_lag(T_brake), g_wr2(v, p, vp))


# ----------------------------------------------------------- parameter box
_BOX_FIELDS = ('mu0', 'A', 'B', 'k', 's0', 'v')


@dataclass(frozen=True)
class ParameterBox:
    """
    Uncertain rail conditions, eqs. (16)-(18), and the operating range.

    Each field is a closed interval ``(min, max)``: mu0 [-], A [-], B [s/m],
    k [-] (normal-force factor), s0 = |s0| [-] (operating creepage, >= 0.1 so
    that (15) holds), v [m/s] (speed range of a braking or driving run).
    """

    mu0: tuple[float, float]
    A: tuple[float, float]
    B: tuple[float, float]
    k: tuple[float, float]
    s0: tuple[float, float]
    v: tuple[float, float]

    def __post_init__(self) -> None:
        for name in _BOX_FIELDS:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ConfigError(
                    f'box: {name} must be an interval [min, max] with min <= max, got [{lo}, {hi}]'
                )
        if self.mu0[0] <= 0 or self.B[0] <= 0 or self.k[0] <= 0 or self.v[0] <= 0:
            raise ConfigError('box: mu0, B, k and v must be > 0')
        if not (0.0 <= self.A[0] and self.A[1] < 1.0):
            raise ConfigError(f'box: A must lie in [0, 1), got {list(self.A)}')
        if self.s0[0] < 0.1:
            raise ConfigError(
                'box: s0 (|s0|) must be >= 0.1 where approximation (15) holds, got '
                f'{list(self.s0)}'
            )

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str = 'box') -> 'ParameterBox':
        """Build the box from a mapping of [min, max] ranges; errors name ``where``."""
        check_keys(data, known=_BOX_FIELDS, required=_BOX_FIELDS, where=where)
        vals = {}
        for name in _BOX_FIELDS:
            iv = data[name]
            if (
                not isinstance(iv, (list, tuple))
                or len(iv) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in iv)
            ):
                raise ConfigError(f'{where}: {name} must be [min, max] (two numbers), got {iv!r}')
            vals[name] = (float(iv[0]), float(iv[1]))
        try:
            return cls(**vals)
        except ConfigError as exc:
            raise ConfigError(f'{where}: {exc}') from None

    def as_dict(self) -> dict:
        """Return the ranges as a plain mapping."""
        return {f.name: list(getattr(self, f.name)) for f in fields(self)}

    def contains(self, cp: PolachParams) -> bool:
        """Return True if the creep set lies inside the box (mu0, A, B)."""
        return (
            self.mu0[0] <= cp.mu0 <= self.mu0[1]
            and self.A[0] <= cp.A <= self.A[1]
            and self.B[0] <= cp.B <= self.B[1]
        )

    def corners(self) -> Iterator[dict]:
        """Return the 2^5 corners of (mu0, A, B, k, s0) as dicts."""
        names = ('mu0', 'A', 'B', 'k', 's0')
        for combo in itertools.product(*(getattr(self, n) for n in names)):
            yield dict(zip(names, combo))


# ---------------------------------------------------- bounds, eqs. (42)-(47)
def transition_speed(box: ParameterBox) -> float:
    """v_T of eq. (43) [m/s]; +inf when B_min = B_max."""
    bmin, bmax = box.B
    if bmin == bmax:
        return math.inf
    return (math.log(bmin) - math.log(bmax)) / (box.s0[1] * (bmin - bmax))


def sigma_min(v, box: ParameterBox):
    """Lower bound of sigma(v) over the box, eqs. (42)-(44)."""
    v = np.asarray(v, dtype=float)
    z_min = box.k[0] * box.mu0[0] * (1.0 - box.A[1])  # eq. (44)
    bmin, bmax = box.B
    s_max = box.s0[1]
    return np.where(
        v <= transition_speed(box),
        z_min * bmin * np.exp(-bmin * s_max * v),
        z_min * bmax * np.exp(-bmax * s_max * v),
    )


def sigma_max(v, box: ParameterBox):
    """Upper bound of sigma(v) over the box, eqs. (45)-(46)."""
    v = np.asarray(v, dtype=float)
    z_max = box.k[1] * box.mu0[1] * (1.0 - box.A[0])  # eq. (46)
    bmin, bmax = box.B
    s_min = box.s0[0]
    out = z_max / (s_min * v) * math.exp(-1.0)
    out = np.where(v < 1.0 / (bmax * s_min), z_max * bmax * np.exp(-bmax * s_min * v), out)
    out = np.where(v > 1.0 / (bmin * s_min), z_max * bmin * np.exp(-bmin * s_min * v), out)
    return out


def pole_range(box: ParameterBox, vp: VehicleParams) -> tuple[float, float]:
    """
    Pole variation over a whole run, eq. (47).

    [g/(l-1) sigma_min(v_max), g/(l-1) sigma_max(v_min)] [rad/s].
    """
    c = vp.g / (vp.lam - 1.0)
    return float(c * sigma_min(box.v[1], box)), float(c * sigma_max(box.v[0], box))


def sigma_brute_force(
    v: float, box: ParameterBox, n: int = 201, n_coarse: int = 5
) -> tuple[float, float, dict, dict]:
    """
    sigma_min/max at speed v by searching a grid of the box (reference for the closed forms).

    ``n`` points on B and s0 (where the extremes can be interior), ``n_coarse``
    on mu0, A and k.  Returns (min, max, argmin, argmax), parameters as dicts.
    """
    counts = {'mu0': n_coarse, 'A': n_coarse, 'B': n, 'k': n_coarse, 's0': n}
    axes = [
        np.linspace(getattr(box, name)[0], getattr(box, name)[1], counts[name])
        for name in ('mu0', 'A', 'B', 'k', 's0')
    ]
    mu0, A, B, k, s0 = np.meshgrid(*axes, indexing='ij', sparse=True)
    sig = sigma_approx(v, s0, mu0, A, B, k)
    imin, imax = (
        np.unravel_index(np.argmin(sig), sig.shape),
        np.unravel_index(np.argmax(sig), sig.shape),
    )
    names = ('mu0', 'A', 'B', 'k', 's0')
    at = lambda idx: {nm: float(axes[j][idx[j]]) for j, nm in enumerate(names)}  # noqa: E731
    return float(sig[imin]), float(sig[imax]), at(imin), at(imax)


def worst_sigma_params(v: float, box: ParameterBox) -> dict:
    """Return the box point (mu0, A, B, k, s0) of sigma_max(v): the most unstable pole."""
    bmin, bmax = box.B
    s_min = box.s0[0]
    b = min(max(1.0 / (s_min * v), bmin), bmax)
    return {'mu0': box.mu0[1], 'A': box.A[0], 'B': b, 'k': box.k[1], 's0': s_min}
