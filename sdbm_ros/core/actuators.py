"""
Actuator models: SR drive (eq. 19) and hydraulic brake (eq. 20).

Both are first-order lags of their inner torque loops,
``tau dT/dt + T = T_ref``, discretised exactly for a reference held constant
over the sample (zero-order hold):

    T[k+1] = T_ref + (T[k] - T_ref) exp(-dt / tau)

The reference is first clipped to the actuator's range [0, T_max]: the SR
drive only drives and the brake only brakes (section 3.3), so both torques
are >= 0.  An optional rate limit [N m/s] bounds |T[k+1] - T[k]| / dt, as a
hydraulic valve or a current-limited drive does.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Mapping

from .errors import check_keys, ConfigError


@dataclass(frozen=True)
class ActuatorParams:
    """
    tau: time constant T_Drive or T_Brake [s] (0 = ideal); T_max [N m].

    Rate_limit [N m/s] (0 = none).
    """

    tau: float
    T_max: float = 10000.0
    rate_limit: float = 0.0

    def __post_init__(self) -> None:
        for name in ('tau', 'T_max', 'rate_limit'):
            val = getattr(self, name)
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not math.isfinite(val)
            ):
                raise ConfigError(
                    f'actuator parameter {name!r} must be a finite number, got {val!r}'
                )
        if self.tau < 0.0:
            raise ConfigError(f'actuator time constant tau must be >= 0 s, got {self.tau}')
        if self.T_max <= 0.0:
            raise ConfigError(f'actuator torque limit T_max must be > 0 N m, got {self.T_max}')
        if self.rate_limit < 0.0:
            raise ConfigError(
                f'actuator rate_limit must be >= 0 N m/s (0 = none), got {self.rate_limit}'
            )

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str) -> 'ActuatorParams':
        """Build from a YAML mapping (tau, T_max, rate_limit); errors name ``where``."""
        check_keys(
            data,
            known=('tau', 'T_max', 'rate_limit'),
            required=('tau',),
            where=where,
            what='actuator parameter',
        )
        try:
            return cls(**{k: float(v) for k, v in data.items()})
        except (TypeError, ValueError) as exc:
            raise ConfigError(f'{where}: {exc}') from None


#: Shipped defaults (see config/): SR drive 8 ms, hydraulic brake 70 ms.
SR_DRIVE = ActuatorParams(tau=0.008, T_max=6000.0)
HYDRAULIC_BRAKE = ActuatorParams(tau=0.07, T_max=8000.0)


def clip_reference(T_ref: float, p: ActuatorParams) -> float:
    """Clip a torque reference to [0, T_max] [N m]; NaN is treated as 0 (safe: no torque)."""
    if not T_ref > 0.0:  # also catches NaN
        return 0.0
    return T_ref if T_ref < p.T_max else p.T_max


def lag_step(T: float, T_ref: float, dt: float, p: ActuatorParams) -> float:
    """Advance the actual torque T [N m] by dt [s] towards T_ref, eqs. (19)/(20), exactly."""
    if not dt > 0.0:
        raise ValueError('lag_step: dt must be > 0 s')
    ref = clip_reference(T_ref, p)
    if p.tau > 0.0:
        nxt = ref + (T - ref) * math.exp(-dt / p.tau)
    else:
        nxt = ref
    if p.rate_limit > 0.0:
        d = p.rate_limit * dt
        nxt = min(max(nxt, T - d), T + d)
    return nxt
