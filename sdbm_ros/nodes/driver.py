"""``driver``: plays a scenario as the torque demand ``driver/torque_demand``.

Wall time: waits until the loop is alive (plant, controller and both
actuators publish), then starts the scenario clock.  Sim time: the scenario
starts at t = 0 of the simulated clock.  Publishes ``driver/status``
(``waiting``, ``running``, ``finished``) so a launcher knows when the run is
over (the scenario's ``end`` conditions: standstill hold or max duration).
"""
from __future__ import annotations

from ..core.scenario import load_scenario
from .base import GRAPH_QOS, SdbmNode, run
from .msgs import String, TwistStamped, WrenchStamped, string_msg, torque_msg


class DriverNode(SdbmNode):
    SPEC_KEY = "driver"

    def __init__(self, **kw):
        super().__init__("driver", **kw)
        self.scenario = self.cfg
        self.pub = self.create_publisher(WrenchStamped, "driver/torque_demand", GRAPH_QOS)
        self.pub_status = self.create_publisher(String, "driver/status", GRAPH_QOS)
        # liveness only (not lockstep inputs): what must be running before the scenario starts
        self.alive = {}
        self._liveness = [
            self.create_subscription(typ, topic, lambda m, n=name: self.alive.__setitem__(n, True), GRAPH_QOS)
            for name, typ, topic in (("controller", String, "controller/mode"),
                                     ("drive", WrenchStamped, "drive/torque"), ("brake", WrenchStamped, "brake/torque"))]
        # the speed decides the end of the run: a lockstep input, so sim-time runs end on the same tick
        self.add_input("v", TwistStamped, "vehicle/velocity", lambda m: m.twist.linear.x)
        self.t0_ns = None
        self.stopped_since = None
        self.status = "waiting"
        self._last_status, self._last_status_ns = None, 0
        self.start_delay_ns = int(self._vals["start_delay"] * 1e9)

    def build(self, vals):
        return load_scenario(vals["scenario"])

    def tick(self, k, now_ns):
        sc = self.scenario
        if k is not None:  # sim time: the scenario runs on the simulated clock from t = 0
            self.t0_ns = 0
        elif self.t0_ns is None and len(self.alive) == 3 and self.inputs["v"].latest is not None:
            self.t0_ns = now_ns + self.start_delay_ns
            self.get_logger().info(f"graph connected: scenario {sc.name!r} starts")
            for sub in self._liveness:  # only needed until the start; they cost CPU at the full rate
                self.destroy_subscription(sub)
            self._liveness = []
        if self.t0_ns is None or now_ns < self.t0_ns:
            self.pub.publish(torque_msg(self.pub, 0.0, now_ns))
            self._status("waiting", now_ns)
            return
        t = (now_ns - self.t0_ns) / 1e9
        demand = sc.demand_at(t)
        self.pub.publish(torque_msg(self.pub, demand, now_ns))
        v = self.value("v", k)
        if v is not None and v <= sc.v_stop:
            self.stopped_since = t if self.stopped_since is None else self.stopped_since
        else:
            self.stopped_since = None
        if self.status != "finished" and sc.is_finished(t, v or 0.0, self.stopped_since):
            self.status = "finished"
            self.get_logger().info(f"scenario {sc.name!r} finished at t = {t:.2f} s")
        elif self.status == "waiting":
            self.status = "running"
        self._status(self.status, now_ns)

    def _status(self, text: str, now_ns: int) -> None:
        # on change, and once a second (a latched topic: late subscribers get the last one)
        if text != self._last_status or now_ns - self._last_status_ns >= 1_000_000_000:
            self.pub_status.publish(string_msg(self.pub_status, text))
            self._last_status, self._last_status_ns = text, now_ns


def main(args=None):
    raise SystemExit(run(lambda: DriverNode(), args))


if __name__ == "__main__":
    main()
