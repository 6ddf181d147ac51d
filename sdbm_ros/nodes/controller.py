"""``controller``: wheelslide (WSP) and wheelskid (WKP) protection, thin over the core.

Subscribes ``driver/torque_demand``, ``vehicle/velocity`` and ``wheel/creep``;
publishes ``drive/torque_ref``, ``brake/torque_ref`` and ``controller/mode``.
All control logic is :func:`sdbm_ros.core.controller.controller_step`.
"""
from __future__ import annotations

import time

from ..core.controller import ControllerOutput, ControllerState, controller_step
from ..core.param_specs import controller_from
from .base import GRAPH_QOS, SdbmNode, run
from .msgs import String, TwistStamped, Vector3Stamped, WrenchStamped, string_msg, torque_msg, torque_of


class ControllerNode(SdbmNode):
    SPEC_KEY = "controller"

    def __init__(self, **kw):
        super().__init__("controller", **kw)
        self.add_input("demand", WrenchStamped, "driver/torque_demand", torque_of)
        self.add_input("v", TwistStamped, "vehicle/velocity", lambda m: m.twist.linear.x)
        self.add_input("creep", Vector3Stamped, "wheel/creep", lambda m: (m.vector.x, m.vector.y))
        self.pub_d = self.create_publisher(WrenchStamped, "drive/torque_ref", GRAPH_QOS)
        self.pub_b = self.create_publisher(WrenchStamped, "brake/torque_ref", GRAPH_QOS)
        self.pub_mode = self.create_publisher(String, "controller/mode", GRAPH_QOS)
        self.state = ControllerState()
        self._last_mode = None
        self.measured = False

    def build(self, vals):
        return (controller_from(vals), float(vals["stale_timeout"]))

    def tick(self, k, now_ns):
        p, stale_timeout = self.cfg
        demand = self.value("demand", k)
        v = self.value("v", k)
        creep = self.value("creep", k)
        valid = v is not None and creep is not None
        if valid and k is None:  # wall time: measurements must be fresh
            limit = stale_timeout * 1e9
            mono = time.monotonic_ns()
            valid = all(mono - self.inputs[n].latest_rx_ns <= limit for n in ("v", "creep"))
        self.measured = self.measured or (v is not None and creep is not None)
        if not self.measured and not demand:
            # start-up: nothing measured and nothing asked; the loops' state starts with the first sample
            out = ControllerOutput(T_D_ref=0.0, T_B_ref=0.0, mode="idle")
        else:
            s, v_s = creep if creep is not None else (float("nan"), float("nan"))
            out, self.state = controller_step(self.state, demand if demand is not None else 0.0,
                                              v if v is not None else float("nan"), s, v_s, p, valid=valid)
        self.pub_d.publish(torque_msg(self.pub_d, out.T_D_ref, now_ns))
        self.pub_b.publish(torque_msg(self.pub_b, out.T_B_ref, now_ns))
        self.pub_mode.publish(string_msg(self.pub_mode, out.mode))
        if out.mode != self._last_mode:
            self.get_logger().info(f"mode {self._last_mode} -> {out.mode}")
            self._last_mode = out.mode


def main(args=None):
    raise SystemExit(run(lambda: ControllerNode(), args))


if __name__ == "__main__":
    main()
