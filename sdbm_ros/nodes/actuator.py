"""``brake`` (hydraulic brake, eq. 20) and ``drive`` (SR drive, eq. 19).

Subscribes ``<kind>/torque_ref``, publishes ``<kind>/torque`` (actual torque,
>= 0) through the core's exact first-order lag.
"""
from __future__ import annotations

from ..core.actuators import lag_step
from ..core.param_specs import actuator_from
from .base import GRAPH_QOS, SdbmNode, run
from .msgs import WrenchStamped, torque_msg, torque_of


class ActuatorNode(SdbmNode):
    def __init__(self, kind: str, **kw):
        self.SPEC_KEY = kind
        super().__init__(kind, **kw)
        self.kind = kind
        self.add_input("ref", WrenchStamped, f"{kind}/torque_ref", torque_of)
        self.pub = self.create_publisher(WrenchStamped, f"{kind}/torque", GRAPH_QOS)
        self.T = 0.0

    def build(self, vals):
        return actuator_from(vals, where=self.SPEC_KEY)

    def tick(self, k, now_ns):
        ref = self.value("ref", k)
        self.T = lag_step(self.T, ref if ref is not None else 0.0, self.dt, self.cfg)
        self.pub.publish(torque_msg(self.pub, self.T, now_ns))


class BrakeNode(ActuatorNode):
    def __init__(self, **kw):
        super().__init__("brake", **kw)


class DriveNode(ActuatorNode):
    def __init__(self, **kw):
        super().__init__("drive", **kw)


def main_brake(args=None):
    raise SystemExit(run(lambda: BrakeNode(), args))


def main_drive(args=None):
    raise SystemExit(run(lambda: DriveNode(), args))
