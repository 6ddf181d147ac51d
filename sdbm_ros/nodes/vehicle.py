"""
``vehicle``: a whole vehicle's simulator: one body, the wheel of every SDBM, their sensors.

A HIL rig has one simulator for the whole vehicle, and so does this node: it replaces the n
plants of ``sdbm launch --vehicle`` and keeps each SDBM's topics as a plant publishes them
(``/sdbmI/vehicle/velocity``, ``wheel/velocity``, ``wheel/creep``), so controllers, actuators,
recorder and checks are the same.  What it adds:

* the body speed from the creep forces of all n wheels (each carries M/n, the body feels them
  all; :func:`sdbm_ros.core.vehicle.integrate_wheels`, which for n wheels on one rail is the
  paper's n-th part model exactly).  One process for the body and its wheels because they are
  one stiff system: the creep pole reaches -2e5 rad/s near standstill, which a body speed
  exchanged over topics, one sample late, cannot follow;
* each wheel at its own position on the track (``wheel_positions``), the gradient, and the
  rail conditioning of sliding wheels (:class:`sdbm_ros.core.track.RailState`);
* the sensors a WSP has (:mod:`sdbm_ros.core.sensors`): ``/sdbmI/sensor/wheel_speed`` per
  SDBM and, with a radar, ``~/sensor/radar`` (linear.x: speed [m/s]; linear.y: 1 when valid,
  0 in a dropout).

Scheduling is the plant's (:class:`sdbm_ros.nodes.plant.PlantNode`): a timer in wall time; in
simulated time the vehicle's clock master, tick k once the torques stamped t_(k-1) of every
SDBM are in.  The clock stops once every SDBM's driver has finished.
"""

from __future__ import annotations

import time

from .base import PERIODIC_PUB_QOS, run, STATE_QOS
from .msgs import String, TwistStamped, Vector3Stamped, WrenchStamped
from .plant import PlantConfig, PlantNode
from ..core.errors import ConfigError
from ..core.param_specs import creep_from, sensors_from, vehicle_from
from ..core.sensors import Encoder, encoder_seed, Radar
from ..core.track import load_track, RailState
from ..core.vehicle import VehicleSim, VehicleState


class VehicleNode(PlantNode):
    SPEC_KEY = 'vehicle'

    def __init__(self, **kw):
        super().__init__('vehicle', **kw)

    def build(self, vals):
        cfg = PlantConfig(
            vehicle=vehicle_from(vals),
            creep=creep_from(vals),
            initial_v=vals['initial_v'],
            torque_max=float(vals['torque_max']),
            torque_timeout_ns=int(vals['torque_timeout'] * 1e9),
            track=load_track(vals['track']) if vals['track'] else None,
        )
        n = int(vals['sdbms'])
        if cfg.vehicle.n != n:
            raise ConfigError(
                f'sdbms = {n} but vehicle.n = {cfg.vehicle.n}: every SDBM carries M/n of the '
                'vehicle, so the simulator needs all n of them'
            )
        pos = [float(x) for x in vals['wheel_positions']] or [0.0]
        self.offsets = [pos[i % len(pos)] for i in range(n)]
        self.sensors = sensors_from(vals, 1.0 / float(vals['rate_hz']))
        return cfg

    # ------------------------------------------------------------------ graph
    def _setup_io(self) -> None:
        cfg = self.cfg
        n = cfg.vehicle.n
        self.nss = [f'/sdbm{i}' for i in range(1, n + 1)]
        hi = cfg.torque_max
        trig = self._on_torque if self.master else None
        self.pubs = []
        for i, ns in enumerate(self.nss):
            self.add_input(
                f'T_D{i}',
                WrenchStamped,
                f'{ns}/drive/torque',
                ('wrench.torque.y',),
                [(-1e-6, hi)],
                trig,
            )
            self.add_input(
                f'T_B{i}',
                WrenchStamped,
                f'{ns}/brake/torque',
                ('wrench.torque.y',),
                [(-1e-6, hi)],
                trig,
            )
            self.pubs.append(
                tuple(
                    self.create_publisher(mt, f'{ns}/{rel}', PERIODIC_PUB_QOS)
                    for mt, rel in (
                        (TwistStamped, 'vehicle/velocity'),
                        (TwistStamped, 'wheel/velocity'),
                        (Vector3Stamped, 'wheel/creep'),
                        (TwistStamped, 'sensor/wheel_speed'),
                    )
                )
            )
        sens = self.sensors
        self.pub_radar = (
            self.create_publisher(TwistStamped, '~/sensor/radar', PERIODIC_PUB_QOS)
            if sens.radar.enabled
            else None
        )
        rail = RailState(cfg.track) if cfg.track is not None else None
        self.sim = VehicleSim(cfg.vehicle, n, cfg.initial_v, cfg.creep, rail, self.offsets)
        self.us = [(0.0, 0.0)] * n
        self.encoders = [
            Encoder(sens.encoder, self.dt, encoder_seed(sens.seed, i + 1), self.sim.ws[i])
            for i in range(n)
        ]
        self.radar = Radar(sens.radar, self.dt, sens.seed * 1000)
        # the leading wheel's, for the diagnostics
        self.x = VehicleState(self.sim.v, self.sim.ws[0])
        self.finished: set[str] = set()

    def _watch_drivers(self) -> None:
        for ns in self.nss:
            self.create_subscription(
                String, f'{ns}/driver/status', self._driver_status(ns), STATE_QOS
            )

    def _driver_status(self, ns: str):
        def cb(msg) -> None:
            if msg.data != 'finished' or ns in self.finished:
                return
            self.finished.add(ns)
            if len(self.finished) == len(self.nss) and not self.scenario_finished:
                self.scenario_finished = True
                self.get_logger().info(
                    f'every SDBM finished: the clock stops at t = {(self.t_x or 0) / 1e9:.3f} s'
                )
                self._publish_diagnostics()  # the final counts

        return cb

    def _graph_namespaces(self) -> list[str]:
        return list(self.nss)

    def _loop_closed(self) -> bool:
        return all(self.slots[f'T_B{i}'].latest is not None for i in range(len(self.nss)))

    def _ready(self, k: int) -> bool:
        if k == 0:
            return True
        st = (k - 1) * self.period_ns
        return all(
            self.slots[f'T_D{i}'].has(st) and self.slots[f'T_B{i}'].has(st)
            for i in range(len(self.nss))
        )

    # ------------------------------------------------------------------- tick
    def tick(self, k: int, t_ns: int) -> None:
        sim = self.sim
        if self.t_x is not None and t_ns > self.t_x:
            try:
                info = sim.advance(
                    [u[0] for u in self.us], [u[1] for u in self.us], (t_ns - self.t_x) * 1e-9
                )
            except ValueError as exc:
                self.set_fault('integration', str(exc))
            else:
                if info.forced:
                    self.integrations_forced += 1
                    self.warn_limited(
                        'forced', f'integrator work bound reached at t = {t_ns / 1e9:.3f} s'
                    )
        self.t_x = t_ns
        self.pos = sim.pos
        self.x = VehicleState(sim.v, sim.ws[0])
        self._publish_clock(t_ns)
        R = sim.vp.R
        t_s = k * self.dt  # as the offline loop counts its time (the same float)
        if self.pub_radar is not None:
            r = self.radar.sample(sim.v)
            self.emit(
                self.pub_radar,
                self._twist.pack(
                    t_ns, (r if r is not None else 0.0, float(r is not None), 0.0, 0.0, 0.0, 0.0)
                ),
            )
        for i, kin in enumerate(sim.kinematics()):
            w = sim.ws[i]
            pv, pw, pc, ps = self.pubs[i]
            self.emit(pv, self._twist.pack(t_ns, (sim.v, 0.0, 0.0, 0.0, 0.0, 0.0)))
            self.emit(pw, self._twist.pack(t_ns, (R * w, 0.0, 0.0, 0.0, w, 0.0)))
            self.emit(pc, self._vec.pack(t_ns, (kin.s, kin.v_s, kin.f_x)))
            wm = self.encoders[i].sample(t_s, sim.angles[i], w)
            self.emit(ps, self._twist.pack(t_ns, (R * wm, 0.0, 0.0, 0.0, wm, 0.0)))
        self._note_sent(t_ns)
        # latch the torques that answer the previous sample (lockstep: exactly those)
        for i in range(len(self.nss)):
            sd, sb = self.slots[f'T_D{i}'], self.slots[f'T_B{i}']
            if self.lockstep:
                if k > 0:
                    prev = (k - 1) * self.period_ns
                    self.us[i] = (sd.at(prev)[0], sb.at(prev)[0])
            elif sd.latest is not None and sb.latest is not None:
                self.us[i] = (sd.latest[0], sb.latest[0])
                if i == 0 and sd.latest_stamp == sb.latest_stamp:
                    sent = self.sent.pop(sd.latest_stamp, None)
                    if sent is not None:
                        self.stats.latency(max(sd.latest_rx_ns, sb.latest_rx_ns) - sent)

    def _watchdog(self) -> None:
        if self.lockstep:
            return
        now = time.monotonic_ns()
        lim = self.cfg.torque_timeout_ns
        stale = [
            f'{ns}/{kind}'
            for i, ns in enumerate(self.nss)
            for kind, key in (('drive/torque', f'T_D{i}'), ('brake/torque', f'T_B{i}'))
            if self.t_x is not None and not self.slots[key].fresh(now, lim)
        ]
        self.set_fault(
            'torques',
            f'no valid {", ".join(stale)} for more than {lim / 1e6:.0f} ms; holding the last ones'
            if stale
            else None,
        )

    def diagnostic_values(self):
        return {
            'integrations_forced': self.integrations_forced,
            't': (self.t_x or 0) / 1e9,
            'v': self.sim.v,
            'x': self.sim.pos,
        }


def main(args=None):
    raise SystemExit(run(lambda: VehicleNode(), args))


if __name__ == '__main__':
    main()
