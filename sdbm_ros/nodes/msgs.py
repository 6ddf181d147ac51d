"""Message conversions of the topic interface (docs/interface.md); no physics here.

Each builder refills one message object per publisher (``pub``) instead of
building a new one every tick (that costs ~30 us in rclpy); ``publish``
serialises it at once, so refilling it next tick is safe.
"""
from __future__ import annotations

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import String

from .base import set_stamp

__all__ = ["TwistStamped", "Vector3Stamped", "WrenchStamped", "String", "torque_msg", "torque_of"]

FRAME = "wheel"
_POOL: dict = {}  # publisher -> its message object


def _msg(pub, cls):
    m = _POOL.get(pub)
    if m is None:
        m = _POOL[pub] = cls()
        if hasattr(m, "header"):
            m.header.frame_id = FRAME
    return m


def torque_of(m: WrenchStamped) -> float:
    return m.wrench.torque.y


def torque_msg(pub, value: float, ns: int) -> WrenchStamped:
    m = _msg(pub, WrenchStamped)
    set_stamp(m, ns)
    m.wrench.torque.y = float(value)
    return m


def twist_msg(pub, ns: int, *, linear_x: float = 0.0, angular_y: float = 0.0) -> TwistStamped:
    m = _msg(pub, TwistStamped)
    set_stamp(m, ns)
    m.twist.linear.x = float(linear_x)
    m.twist.angular.y = float(angular_y)
    return m


def creep_msg(pub, ns: int, s: float, v_s: float, f_x: float) -> Vector3Stamped:
    m = _msg(pub, Vector3Stamped)
    set_stamp(m, ns)
    m.vector.x, m.vector.y, m.vector.z = float(s), float(v_s), float(f_x)
    return m


def string_msg(pub, text: str) -> String:
    m = _msg(pub, String)
    m.data = text
    return m
