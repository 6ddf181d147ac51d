"""``plant``: the wheel-rail/vehicle model of one SDBM (eqs. 1-15), thin over the core.

Subscribes ``drive/torque`` and ``brake/torque`` (actual torques); publishes
``vehicle/velocity``, ``wheel/velocity`` and ``wheel/creep`` every tick.
In wall time each tick integrates the time that really passed since the
last one (so a late tick on a loaded machine does not slow the physics).
With ``publish_clock`` it owns ``/clock`` and paces the simulated time
(``real_time_factor``; 0 = as fast as the graph answers), stepping only once
the torques of the previous tick have arrived (see base: lockstep).
"""
from __future__ import annotations

from dataclasses import dataclass

from rosgraph_msgs.msg import Clock

from ..core.param_specs import creep_from, vehicle_from
from ..core.vehicle import VehicleState, integrate, kinematics
from .base import CLOCK_QOS, GRAPH_QOS, SdbmNode, guarded, run
from .msgs import TwistStamped, Vector3Stamped, WrenchStamped, creep_msg, torque_of, twist_msg


@dataclass(frozen=True)
class PlantConfig:
    vehicle: object
    creep: object
    initial_v: float


class PlantNode(SdbmNode):
    SPEC_KEY = "plant"

    def __init__(self, **kw):
        super().__init__("plant", **kw)
        self.master = bool(self._vals["publish_clock"])
        self.rtf = float(self._vals["real_time_factor"])
        self.wait_recorder = bool(self._vals["wait_for_recorder"])
        self._recorder_seen = False
        self.add_input("T_D", WrenchStamped, "drive/torque", torque_of)
        self.add_input("T_B", WrenchStamped, "brake/torque", torque_of)
        self.pub_v = self.create_publisher(TwistStamped, "vehicle/velocity", GRAPH_QOS)
        self.pub_w = self.create_publisher(TwistStamped, "wheel/velocity", GRAPH_QOS)
        self.pub_c = self.create_publisher(Vector3Stamped, "wheel/creep", GRAPH_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS) if self.master else None
        self.x = VehicleState.rolling(self.cfg.initial_v, self.cfg.vehicle)
        self.h = None
        self._last_ns = None
        if self.master:
            self.sim = True  # the plant keeps the lockstep itself; its own timer is wall time
            self.destroy_timer(self.timer)
            period = self.dt / self.rtf if self.rtf > 0 else 0.0005
            self.timer = self.create_timer(period, self._master_timer)

    def build(self, vals):
        return PlantConfig(vehicle=vehicle_from(vals), creep=creep_from(vals), initial_v=vals["initial_v"])

    # the clock master steps when the torques of the previous tick are in
    @guarded
    def _master_timer(self) -> None:
        self._step_master(paced=self.rtf > 0)

    def _advance(self) -> None:
        if self.master and self.rtf == 0:
            self._step_master(paced=False)

    #: every topic of the SDBM's graph; the clock waits until the recorder subscribes to all of them
    GRAPH_TOPICS = ("vehicle/velocity", "wheel/velocity", "wheel/creep", "drive/torque", "brake/torque",
                    "drive/torque_ref", "brake/torque_ref", "controller/mode", "driver/torque_demand", "driver/status")

    def _recorder_ready(self) -> bool:
        if self._recorder_seen:
            return True
        ns = self.get_namespace().rstrip("/")
        for rel in self.GRAPH_TOPICS:
            if not any(i.node_name == "recorder" for i in self.get_subscriptions_info_by_topic(f"{ns}/{rel}")):
                return False
        self._recorder_seen = True
        self.get_logger().info("recorder subscribed: the clock starts")
        return True

    def _step_master(self, paced: bool) -> None:
        if self.k_next == 0 and self.wait_recorder and not self._recorder_ready():
            return
        while self.ready(self.k_next):
            k = self.k_next
            self.tick(k, k * self.period_ns)
            self.k_next = k + 1
            if paced:
                break

    def tick(self, k, now_ns):
        cfg = self.cfg
        if k is None:
            # wall time: integrate over the time that really passed, so the physics keeps up with the
            # stamps when a tick comes late (a loaded machine); bounded to 5 periods
            dt = self.dt if self._last_ns is None else min(max((now_ns - self._last_ns) * 1e-9, 0.2 * self.dt),
                                                             5.0 * self.dt)
            self._last_ns = now_ns
        else:
            dt = self.dt  # sim time: exactly one period per tick
        if k != 0:  # tick 0 publishes the initial state
            T_D = self.value("T_D", k) or 0.0
            T_B = self.value("T_B", k) or 0.0
            self.x, info = integrate(self.x, T_D, T_B, dt, cfg.vehicle, cfg.creep, h0=self.h)
            self.h = info.h_next
        kin = kinematics(self.x, cfg.vehicle, cfg.creep)
        if self.pub_clock is not None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = now_ns // 1_000_000_000, now_ns % 1_000_000_000
            self.pub_clock.publish(c)
        R = cfg.vehicle.R
        self.pub_v.publish(twist_msg(self.pub_v, now_ns, linear_x=self.x.v))
        self.pub_w.publish(twist_msg(self.pub_w, now_ns, linear_x=R * self.x.omega, angular_y=self.x.omega))
        self.pub_c.publish(creep_msg(self.pub_c, now_ns, kin.s, kin.v_s, kin.f_x))


def main(args=None):
    raise SystemExit(run(lambda: PlantNode(), args))


if __name__ == "__main__":
    main()
