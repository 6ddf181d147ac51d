"""
``plant``: the wheel-rail/vehicle model of one SDBM (eqs. 1-15), thin over the core.

Subscribes ``drive/torque`` and ``brake/torque`` (actual torques); publishes
``vehicle/velocity``, ``wheel/velocity`` and ``wheel/creep`` every tick.  The
plant owns the SDBM's rate (:mod:`sdbm_ros.core.schedule`): at tick k it
integrates up to t_k with the torques latched at the previous tick, publishes
the sample y_k stamped t_k, and latches the newest torques (the answer to
y_(k-1)).

* Wall time: a timer at the rate; slots that a late callback skipped are
  counted and integrated (the physics keeps up with the wall clock).
* ``publish_clock`` (simulated time): the plant is the lockstep's clock
  master.  It publishes ``/clock`` and tick k as soon as the torques stamped
  t_(k-1) are in (``real_time_factor`` paces it; 0 = as fast as the graph
  answers).  The clock stops when the SDBM's driver reports ``finished``,
  so each SDBM's record ends where its own scenario ends: at the sample the driver finished
  at, or one tick after (the status comes on another path than the torques that let the
  next tick go; what the check judges ends at the driver's sample either way).

Torques that are non-finite, negative beyond rounding or above
``torque_max`` are rejected (the last good ones stay); without torques for
``torque_timeout`` the plant reports the fault on /diagnostics.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

from rclpy.timer import TimerInfo
from rosgraph_msgs.msg import Clock

from .base import CLOCK_QOS, guarded, PERIODIC_PUB_QOS, run, SdbmNode, STATE_QOS, STEADY
from .msgs import String, TwistStamped, Vector3Stamped, WrenchStamped
from ..core.interface import PERIODIC, StampedCodec, TWIST, VECTOR3
from ..core.param_specs import creep_from, vehicle_from
from ..core.schedule import PeriodicSchedule
from ..core.track import load_track
from ..core.vehicle import integrate, kinematics, VehicleState


@dataclass(frozen=True)
class PlantConfig:
    vehicle: object
    creep: object
    initial_v: float
    torque_max: float
    torque_timeout_ns: int
    track: object = None  # sdbm_ros.core.track.Track or None
    position_offset: float = 0.0


class PlantNode(SdbmNode):
    SPEC_KEY = 'plant'

    def __init__(self, name: str = 'plant', **kw):
        super().__init__(name, **kw)
        self.master = bool(self._vals['publish_clock'])
        self.lockstep = self.master
        self.rtf = float(self._vals['real_time_factor'])
        self.wait_recorder = bool(self._vals['wait_for_recorder'])
        self._recorder_seen = False
        self._recorder_topics: set[str] = set()  # what the recorder announces it records
        self._recorder_wait_t0 = None
        self._twist = StampedCodec(TWIST)
        self._vec = StampedCodec(VECTOR3)
        self.pub_clock = self.create_publisher(Clock, '/clock', CLOCK_QOS) if self.master else None
        self.h = None
        self.sent: dict[int, int] = {}  # stamp -> monotonic publish time (latency)
        self.integrations_forced = 0
        self.schedule = None
        self.scenario_finished = False
        self.t_x = None  # time of the state [ns]
        self.pos = 0.0  # distance run [m] (the vehicle's front; a wheel is its offset behind)
        self._setup_io()
        if self.master and self.wait_recorder:
            self.create_subscription(
                String,
                '/recorder/subscribed',
                lambda m: self._recorder_topics.update(m.data.split('\n')),
                STATE_QOS,
            )
        if self.master:
            # simulated time: the SDBM's clock stops where its scenario ends, so each SDBM's record
            # ends there too (in wall time the plant, a simulated vehicle, goes on running until
            # stopped)
            self._watch_drivers()
            period = (
                self.dt / self.rtf if self.rtf > 0 else 0.05
            )  # rtf 0: torques trigger; the timer only restarts
            self.timer = self.create_timer(period, self._master_timer, clock=STEADY)
        else:
            self.timer = self.create_timer(self.dt, self._wall_timer)
        self.start_supervision(self._watchdog)

    def _setup_io(self) -> None:
        """Create the inputs, outputs and state of one SDBM (the vehicle simulator: n of each)."""
        hi = self.cfg.torque_max
        trig = self._on_torque if self.master else None
        self.add_input(
            'T_D', WrenchStamped, 'drive/torque', ('wrench.torque.y',), [(-1e-6, hi)], trig
        )
        self.add_input(
            'T_B', WrenchStamped, 'brake/torque', ('wrench.torque.y',), [(-1e-6, hi)], trig
        )
        self.pub_v = self.create_publisher(TwistStamped, 'vehicle/velocity', PERIODIC_PUB_QOS)
        self.pub_w = self.create_publisher(TwistStamped, 'wheel/velocity', PERIODIC_PUB_QOS)
        self.pub_c = self.create_publisher(Vector3Stamped, 'wheel/creep', PERIODIC_PUB_QOS)
        self.x = VehicleState.rolling(self.cfg.initial_v, self.cfg.vehicle)
        self.u = (0.0, 0.0)  # latched (T_D, T_B) [N m]

    def _loop_closed(self) -> bool:
        return self.slots['T_B'].latest is not None

    def _watch_drivers(self) -> None:
        self.create_subscription(String, 'driver/status', self._on_driver_status, STATE_QOS)

    def build(self, vals):
        return PlantConfig(
            vehicle=vehicle_from(vals),
            creep=creep_from(vals),
            initial_v=vals['initial_v'],
            torque_max=float(vals['torque_max']),
            torque_timeout_ns=int(vals['torque_timeout'] * 1e9),
            track=load_track(vals['track']) if vals['track'] else None,
            position_offset=float(vals['position_offset']),
        )

    def creep_now(self):
        """Return the creep-force set at the wheel's position (the track's, else the fixed set)."""
        cfg = self.cfg
        if cfg.track is None:
            return cfg.creep
        return cfg.track.creep_at(self.pos - cfg.position_offset)

    # ------------------------------------------------------------ scheduling
    def _wall_timer(self, info: TimerInfo = None) -> None:
        self._wall_tick(info)

    @guarded
    def _wall_tick(self, info) -> None:
        # the schedule is the timer's own grid (its expected call times), lateness the time past it
        now = self.get_clock().now().nanoseconds
        expected = info.expected_call_time if info is not None else now
        if hasattr(expected, 'nanoseconds'):
            expected = expected.nanoseconds
        if self.schedule is None:
            self.schedule = PeriodicSchedule(expected, self.period_ns)
        due = self.schedule.due(now)
        if due is None:
            return
        k, skipped, lateness = due
        t0 = time.monotonic_ns()
        self.tick(k, self.schedule.slot_ns(k))
        cb = time.monotonic_ns() - t0
        if not self._loop_closed():
            return  # start-up: the loop is not closed yet; its ticks are not counted
        self.stats.tick(lateness, cb, skipped)
        if skipped or lateness > self.period_ns:
            self.warn_limited(
                'late',
                f'tick {k} ran {lateness / 1e6:.1f} ms late ({skipped} slots skipped, '
                f'tick took {cb / 1e6:.2f} ms)',
            )

    @guarded
    def _master_timer(self) -> None:
        self._step_master(paced=self.rtf > 0)

    def _on_torque(self, _stamp: int) -> None:
        if self.rtf == 0:
            self._step_master(paced=False)

    # : every topic of the SDBM's graph; the clock waits until the recorder subscribes to all of
    # them
    GRAPH_TOPICS = PERIODIC + ('controller/mode',)

    def _graph_namespaces(self) -> list[str]:
        return [self.get_namespace().rstrip('/')]

    def _recorder_ready(self) -> bool:
        if self._recorder_seen:
            return True
        # the graph's view, or the recorder's own announcement (/recorder/subscribed): Fast DDS
        # once left a plant's view without the recorder's subscriptions for good, and the clock
        # never started
        missing = [
            f'{ns}/{rel}'
            for ns in self._graph_namespaces()
            for rel in self.GRAPH_TOPICS
            if f'{ns}/{rel}' not in self._recorder_topics
            and not any(
                i.node_name == 'recorder'
                for i in self.get_subscriptions_info_by_topic(f'{ns}/{rel}')
            )
        ]
        if missing:
            now = time.monotonic()
            self._recorder_wait_t0 = self._recorder_wait_t0 or now
            if now - self._recorder_wait_t0 > 10.0:
                self.warn_limited(
                    'recorder',
                    f'waiting for the recorder to subscribe to {", ".join(missing[:4])}'
                    + (f' and {len(missing) - 4} more' if len(missing) > 4 else ''),
                    every_s=10.0,
                )
            return False
        self._recorder_seen = True
        self.get_logger().info('recorder subscribed: the clock starts')
        return True

    def _ready(self, k: int) -> bool:
        """Lockstep: tick k latches the torques stamped t_(k-1); both must be in."""
        if k == 0:
            return True
        st = (k - 1) * self.period_ns
        return self.slots['T_D'].has(st) and self.slots['T_B'].has(st)

    def _on_driver_status(self, msg) -> None:
        if msg.data == 'finished' and not self.scenario_finished:
            self.scenario_finished = True
            self.get_logger().info(
                f'scenario finished: the clock stops at t = {(self.t_x or 0) / 1e9:.3f} s'
            )
            self._publish_diagnostics()  # the final counts, so the record's last report is whole

    def _step_master(self, paced: bool) -> None:
        if self.k_next == 0 and self.wait_recorder and not self._recorder_ready():
            return
        if self.scenario_finished:
            return
        while self._ready(self.k_next):
            k = self.k_next
            t0 = time.monotonic_ns()
            self.tick(k, k * self.period_ns)
            self.stats.tick(0, time.monotonic_ns() - t0)
            self.k_next = k + 1
            if paced:
                break

    # ----------------------------------------------------------------- tick
    def tick(self, k: int, t_ns: int) -> None:
        cfg = self.cfg
        if self.t_x is not None and t_ns > self.t_x:
            dt = (t_ns - self.t_x) * 1e-9
            v_before = self.x.v
            try:
                self.x, info = integrate(
                    self.x, self.u[0], self.u[1], dt, cfg.vehicle, self.creep_now(), h0=self.h
                )
            except (
                ValueError
            ) as exc:  # inputs are checked, so this is a model limit: keep the state, say so
                self.set_fault('integration', str(exc))
            else:
                self.h = info.h_next
                self.pos += 0.5 * (v_before + self.x.v) * dt  # as the offline loop integrates it
                if info.forced:
                    self.integrations_forced += 1
                    self.warn_limited(
                        'forced', f'integrator work bound reached at t = {t_ns / 1e9:.3f} s'
                    )
        self.t_x = t_ns
        kin = kinematics(self.x, cfg.vehicle, self.creep_now())
        self._publish_clock(t_ns)
        R = cfg.vehicle.R
        v, w = self.x.v, self.x.omega
        self.emit(self.pub_v, self._twist.pack(t_ns, (v, 0.0, 0.0, 0.0, 0.0, 0.0)))
        self.emit(self.pub_w, self._twist.pack(t_ns, (R * w, 0.0, 0.0, 0.0, w, 0.0)))
        self.emit(self.pub_c, self._vec.pack(t_ns, (kin.s, kin.v_s, kin.f_x)))
        self._note_sent(t_ns)
        # latch the torques that answer the previous sample (lockstep: exactly those)
        sd, sb = self.slots['T_D'], self.slots['T_B']
        if self.lockstep:
            prev = (k - 1) * self.period_ns
            if k > 0:
                self.u = (sd.at(prev)[0], sb.at(prev)[0])
        else:
            if sd.latest is not None and sb.latest is not None:
                self.u = (sd.latest[0], sb.latest[0])
                st = sd.latest_stamp
                sent = self.sent.pop(st, None) if st == sb.latest_stamp else None
                if sent is not None:
                    # loop latency: from this plant's sample to both torques that answer it, back
                    # here
                    self.stats.latency(max(sd.latest_rx_ns, sb.latest_rx_ns) - sent)

    def _publish_clock(self, t_ns: int) -> None:
        """Publish t_ns as the simulated clock's new time (the plant is the clock)."""
        if self.pub_clock is not None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
            self.emit(self.pub_clock, c)

    def _note_sent(self, t_ns: int) -> None:
        """Remember when sample t_ns went out (the loop latency is measured from it)."""
        self.sent[t_ns] = time.monotonic_ns()
        if len(self.sent) > 64:
            self.sent.pop(next(iter(self.sent)))

    # -------------------------------------------------------------- watchdog
    def _watchdog(self) -> None:
        if self.lockstep:
            return
        now = time.monotonic_ns()
        lim = self.cfg.torque_timeout_ns
        stale = [
            n for n in ('T_D', 'T_B') if self.t_x is not None and not self.slots[n].fresh(now, lim)
        ]
        self.set_fault(
            'torques',
            f'no valid {" and ".join(stale)} for more than {lim / 1e6:.0f} ms; '
            'holding the last ones'
            if stale
            else None,
        )

    def diagnostic_values(self):
        return {
            'integrations_forced': self.integrations_forced,
            't': (self.t_x or 0) / 1e9,
            'v': self.x.v,
            'x': self.pos - self.cfg.position_offset,
        }


def main(args=None):
    raise SystemExit(run(lambda: PlantNode(), args))


if __name__ == '__main__':
    main()
