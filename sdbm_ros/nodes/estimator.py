"""
``estimator``: the vehicle's reference speed from the measured wheel speeds of every SDBM.

Thin over :func:`sdbm_ros.core.estimator.estimator_step`.  Subscribes, for every SDBM
``/sdbmI``: ``sensor/wheel_speed`` (the encoder), ``driver/torque_demand`` (braking or
traction), ``drive/torque`` and ``brake/torque`` (the actual torques, for the prediction), and
the vehicle's ``sensor/radar`` when there is one; publishes ``/sdbmI/estimate/velocity`` and
``/sdbmI/estimate/creep``, which a controller with ``speed_source: estimate`` reads in place of
the simulator's true ``vehicle/velocity`` and ``wheel/creep``.

Tick k runs once every SDBM's wheel speed stamped t_k is in (event driven); with ``lockstep``
also the demands stamped t_k, the torques stamped t_(k-2) (those the simulator applied over the
last interval) and the radar's t_k, so a simulated-time run equals the offline loop
(:func:`sdbm_ros.core.closed_loop.simulate_vehicle`).  Its parameters are tunable at runtime.
A watchdog reports wheel speeds that stop; the controllers then see no estimate and brake in
their fault mode.
"""

from __future__ import annotations

import math
import time

from .base import PERIODIC_PUB_QOS, run, SdbmNode
from .msgs import TwistStamped, Vector3Stamped, WrenchStamped
from ..core.estimator import estimator_step
from ..core.interface import StampedCodec, TWIST, VECTOR3
from ..core.param_specs import estimator_from, vehicle_from

BIG = 1e6


class EstimatorNode(SdbmNode):
    SPEC_KEY = 'estimator'

    def __init__(self, **kw):
        super().__init__('estimator', **kw)
        n = int(self._vals['sdbms'])
        self.nss = [f'/sdbm{i}' for i in range(1, n + 1)]
        trig = self._on_sample
        for i, ns in enumerate(self.nss):
            self.add_input(
                f'w{i}',
                TwistStamped,
                f'{ns}/sensor/wheel_speed',
                ('twist.linear.x',),
                [(-1e-6, BIG)],
                trig,
            )
            self.add_input(
                f'd{i}',
                WrenchStamped,
                f'{ns}/driver/torque_demand',
                ('wrench.torque.y',),
                [(-BIG, BIG)],
                trig if self.lockstep else None,
            )
            for kind in ('drive', 'brake'):
                self.add_input(
                    f'{kind}{i}',
                    WrenchStamped,
                    f'{ns}/{kind}/torque',
                    ('wrench.torque.y',),
                    [(-1e-6, BIG)],
                    trig if self.lockstep else None,
                )
        self.radar_on = bool(self._vals['radar'])
        if self.radar_on:
            self.add_input(
                'radar',
                TwistStamped,
                '/vehicle/vehicle/sensor/radar',
                ('twist.linear.x', 'twist.linear.y'),
                [(-1e-6, BIG), (0.0, 1.0)],
                trig,
            )
        self.pubs = [
            (
                self.create_publisher(TwistStamped, f'{ns}/estimate/velocity', PERIODIC_PUB_QOS),
                self.create_publisher(Vector3Stamped, f'{ns}/estimate/creep', PERIODIC_PUB_QOS),
            )
            for ns in self.nss
        ]
        self._twist = StampedCodec(TWIST)
        self._vec = StampedCodec(VECTOR3)
        self.v_ref = None
        self.est = None  # the last Estimate (the estimator's memory)
        self.meas_prev = None
        self.last_t = None
        self.start_supervision(self._watchdog)

    def build(self, vals):
        vp = vehicle_from(vals)
        if vp.n != int(vals['sdbms']):
            from ..core.errors import ConfigError

            raise ConfigError(f'sdbms = {vals["sdbms"]} but vehicle.n = {vp.n}')
        return estimator_from(vals), vp, int(float(vals['stale_timeout']) * 1e9)

    # --------------------------------------------------------------- triggers
    def _on_sample(self, stamp: int) -> None:
        sl = self.slots
        n = len(self.nss)
        if self.lockstep:
            while True:
                t = self.k_next * self.period_ns
                t2 = (self.k_next - 2) * self.period_ns
                need = [f'w{i}' for i in range(n)] + [f'd{i}' for i in range(n)]
                if self.radar_on:
                    need.append('radar')
                if not all(sl[x].has(t) for x in need):
                    return
                if self.k_next >= 2 and not all(
                    sl[f'{kd}{i}'].has(t2) for i in range(n) for kd in ('drive', 'brake')
                ):
                    return
                self._tick(t, t2 if self.k_next >= 2 else None)
                self.k_next += 1
        # wall time: every stamp once, in order, when every wheel's speed of it is in
        if not all(sl[f'w{i}'].has(stamp) for i in range(n)):
            return
        if self.last_t is not None and stamp <= self.last_t:
            return
        self._tick(stamp, None)

    def _watchdog(self) -> None:
        if self.lockstep:
            return
        _, _, stale_ns = self.cfg
        now = time.monotonic_ns()
        stale = [
            f'{ns}/sensor/wheel_speed'
            for i, ns in enumerate(self.nss)
            if self.last_t is not None and not self.slots[f'w{i}'].fresh(now, stale_ns)
        ]
        self.set_fault(
            'wheel_speeds',
            f'no valid {", ".join(stale)} for more than {stale_ns / 1e6:.0f} ms: no estimate'
            if stale
            else None,
        )

    # ------------------------------------------------------------------- tick
    def _tick(self, t_ns: int, torque_stamp: int | None) -> None:
        t0 = time.monotonic_ns()
        p, vp, _ = self.cfg
        sl = self.slots
        n = len(self.nss)
        nan = float('nan')

        def val(name, stamp=None):
            s = sl[name]
            x = s.at(stamp) if stamp is not None else s.latest
            return x[0] if x else nan

        meas = [val(f'w{i}', t_ns) for i in range(n)]
        if self.lockstep:
            dem = sum(val(f'd{i}', t_ns) for i in range(n)) / n  # per SDBM (the mean)
            torques = (
                [
                    (val(f'drive{i}', torque_stamp), val(f'brake{i}', torque_stamp))
                    for i in range(n)
                ]
                if torque_stamp is not None
                else [(0.0, 0.0)] * n
            )
            rs = sl['radar'].at(t_ns) if self.radar_on else None
        else:
            dem = sum(val(f'd{i}') for i in range(n)) / n
            torques = [(val(f'drive{i}'), val(f'brake{i}')) for i in range(n)]
            rs = (
                sl['radar'].latest
                if self.radar_on and sl['radar'].fresh(time.monotonic_ns(), 2 * self.period_ns)
                else None
            )
        radar = rs[0] if rs and rs[1] > 0.5 else None
        ok = all(math.isfinite(x) for x in meas)
        if not math.isfinite(dem):
            dem = -1.0  # no demand heard: assume braking (the fastest wheel; the safe side)
        if not all(math.isfinite(a) and math.isfinite(b) for a, b in torques):
            torques = None  # the bounds alone
        if ok:
            est = estimator_step(
                self.v_ref,
                meas,
                dem,
                radar,
                p,
                self.dt,
                torques=torques,
                wheel_prev=self.meas_prev,
                vehicle=vp,
                prev=self.est,
            )
            self.v_ref, self.meas_prev, self.est = est.v_ref, meas, est
            for i, (pv, pc) in enumerate(self.pubs):
                self.emit(pv, self._twist.pack(t_ns, (est.v_ref, 0.0, 0.0, 0.0, 0.0, 0.0)))
                self.emit(pc, self._vec.pack(t_ns, (est.s[i], est.v_s[i], 0.0)))
        else:
            # a wheel speed was rejected: no estimate this tick (the controllers' watchdogs
            # brake in fault mode when it lasts); lockstep sends NaN so the graph goes on
            self.warn_limited('bad_wheel', f'a wheel speed of t = {t_ns / 1e9:.3f} s was invalid')
            if self.lockstep:
                for pv, pc in self.pubs:
                    self.emit(pv, self._twist.pack(t_ns, (nan, 0.0, 0.0, 0.0, 0.0, 0.0)))
                    self.emit(pc, self._vec.pack(t_ns, (nan, nan, 0.0)))
        self.last_t = t_ns
        self.stats.tick(0, time.monotonic_ns() - t0)

    def diagnostic_values(self):
        return {
            'v_ref': self.v_ref if self.v_ref is not None else float('nan'),
            'acceleration_offset': self.est.bias if self.est is not None else 0.0,
        }


def main(args=None):
    raise SystemExit(run(lambda: EstimatorNode(), args))


if __name__ == '__main__':
    main()
