"""
``brake`` (hydraulic brake, eq. 20) and ``drive`` (SR drive, eq. 19).

Subscribes ``<kind>/torque_ref``, publishes ``<kind>/torque`` (actual torque,
>= 0) through the core's exact first-order lag.  Event driven: each
reference (stamped t_k) is answered at once with the torque stamped t_k
(:mod:`sdbm_ros.core.schedule`).

Watchdog: without a valid reference for ``ref_timeout`` the actuator goes to
its fail-safe torque and keeps publishing it (steady clock): the brake, by
default, to the driver's braking demand (it subscribes to
``driver/torque_demand`` for that, as a brake whose WSP valves lose power
leaves the brake to the driver), the drive to 0.  When references come back
the lag continues from the torque it has (bumpless).
"""

from __future__ import annotations

from dataclasses import dataclass
import time

from .base import PERIODIC_PUB_QOS, run, SdbmNode
from .msgs import WrenchStamped
from ..core.actuators import ActuatorParams, lag_step
from ..core.interface import StampedCodec, WRENCH
from ..core.param_specs import actuator_from


@dataclass(frozen=True)
class ActuatorConfig:
    lag: ActuatorParams
    ref_timeout_ns: int
    failsafe: str
    failsafe_torque: float


class ActuatorNode(SdbmNode):
    def __init__(self, kind: str, **kw):
        self.SPEC_KEY = kind
        super().__init__(kind, **kw)
        self.kind = kind
        lim = 100.0 * self.cfg.lag.T_max  # beyond this a reference is nonsense, not a large demand
        self.add_input(
            'ref',
            WrenchStamped,
            f'{kind}/torque_ref',
            ('wrench.torque.y',),
            [(-lim, lim)],
            self._on_ref,
        )
        if self.cfg.failsafe == 'demand':
            self.add_input(
                'demand',
                WrenchStamped,
                'driver/torque_demand',
                ('wrench.torque.y',),
                [(-1e7, 1e7)],
            )
        self.pub = self.create_publisher(WrenchStamped, f'{kind}/torque', PERIODIC_PUB_QOS)
        self._codec = StampedCodec(WRENCH)
        self.T = 0.0
        self.last_t = None
        self.failsafe_since = None
        self._fs_last = None
        self.start_supervision(self._watchdog)

    def build(self, vals):
        return ActuatorConfig(
            lag=actuator_from(vals, where=self.SPEC_KEY),
            ref_timeout_ns=int(vals['ref_timeout'] * 1e9),
            failsafe=vals['failsafe'],
            failsafe_torque=float(vals['failsafe_torque']),
        )

    def _on_ref(self, stamp: int) -> None:
        slot = self.slots['ref']
        if self.lockstep:
            self.in_order(slot, lambda t, r: self._answer(t, r[0] if r is not None else None))
        elif self.last_t is None or stamp != self.last_t:
            self._answer(stamp, slot.latest[0])

    def _answer(self, t_ns: int, ref: float | None) -> None:
        t0 = time.monotonic_ns()
        if self.failsafe_since is not None:
            self.failsafe_since = None
            self.set_fault('reference', None)
        if (
            ref is None
        ):  # lockstep: this tick's reference was rejected: hold the last torque's reference
            ref = self.T
        dt = self.dt
        if not self.lockstep and self.last_t is not None:
            # wall time: the lag runs over the time that really passed since the last reference
            # (the
            # controller's watchdog sends them at 40 Hz while the plant is silent), at most 0.1 s
            dt = min(max((t_ns - self.last_t) * 1e-9, self.dt), 0.1)
        self.T = lag_step(self.T, ref, dt, self.cfg.lag)
        self.emit(self.pub, self._codec.pack(t_ns, (0.0, 0.0, 0.0, 0.0, self.T, 0.0)))
        self.last_t = t_ns
        self.stats.tick(0, time.monotonic_ns() - t0)

    def failsafe_target(self) -> float:
        if self.cfg.failsafe == 'demand':
            d = self.slots['demand'].latest
            return max(-d[0], 0.0) if d is not None else self.cfg.failsafe_torque
        return self.cfg.failsafe_torque

    def _watchdog(self) -> None:
        if self.lockstep or self.last_t is None:
            return  # lockstep: the plant waits for us; before the first reference: nothing to hold
        now = time.monotonic_ns()
        if self.slots['ref'].fresh(now, self.cfg.ref_timeout_ns):
            return
        target = self.failsafe_target()
        if self.failsafe_since is None:
            self.failsafe_since = now
            self._fs_last = now
            self.set_fault(
                'reference',
                f'no valid {self.kind}/torque_ref for more than '
                f'{self.cfg.ref_timeout_ns / 1e6:.0f} ms: fail-safe torque {target:.0f} N m '
                f'({self.cfg.failsafe})',
            )
        dt = max((now - self._fs_last) * 1e-9, 1e-6)
        self._fs_last = now
        self.T = lag_step(self.T, target, dt, self.cfg.lag)
        self.emit(
            self.pub,
            self._codec.pack(
                self.get_clock().now().nanoseconds, (0.0, 0.0, 0.0, 0.0, self.T, 0.0)
            ),
        )

    def diagnostic_values(self):
        return {'torque': self.T, 'failsafe': self.failsafe_since is not None}


class BrakeNode(ActuatorNode):
    def __init__(self, **kw):
        super().__init__('brake', **kw)


class DriveNode(ActuatorNode):
    def __init__(self, **kw):
        super().__init__('drive', **kw)


def main_brake(args=None):
    raise SystemExit(run(lambda: BrakeNode(), args))


def main_drive(args=None):
    raise SystemExit(run(lambda: DriveNode(), args))
