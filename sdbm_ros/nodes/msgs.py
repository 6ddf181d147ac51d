"""Message conversions of the topic interface (docs/interface.md); no physics here."""
from __future__ import annotations

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import String

from .base import set_stamp

__all__ = ["TwistStamped", "Vector3Stamped", "WrenchStamped", "String", "torque_msg", "torque_of"]


class Reuse:
    """One message object per publisher, refilled every tick (building a message costs ~30 us in rclpy)."""

    def __init__(self):
        self._m = {}

    def get(self, key, cls):
        m = self._m.get(key)
        if m is None:
            m = self._m[key] = cls()
            if hasattr(m, "header"):
                m.header.frame_id = "wheel"
        return m


_POOL = Reuse()


def torque_msg(value: float, ns: int, frame: str = "wheel", *, key=None) -> WrenchStamped:
    m = _POOL.get(key, WrenchStamped) if key is not None else WrenchStamped()
    set_stamp(m, ns)
    if key is None:
        m.header.frame_id = frame
    m.wrench.torque.y = float(value)
    return m


def torque_of(m: WrenchStamped) -> float:
    return m.wrench.torque.y


def twist_msg(ns: int, *, linear_x: float = 0.0, angular_y: float = 0.0, frame: str = "wheel", key=None) -> TwistStamped:
    m = _POOL.get(key, TwistStamped) if key is not None else TwistStamped()
    set_stamp(m, ns)
    if key is None:
        m.header.frame_id = frame
    m.twist.linear.x = float(linear_x)
    m.twist.angular.y = float(angular_y)
    return m


def creep_msg(ns: int, s: float, v_s: float, f_x: float, frame: str = "wheel", key=None) -> Vector3Stamped:
    m = _POOL.get(key, Vector3Stamped) if key is not None else Vector3Stamped()
    set_stamp(m, ns)
    if key is None:
        m.header.frame_id = frame
    m.vector.x, m.vector.y, m.vector.z = float(s), float(v_s), float(f_x)
    return m


def string_msg(text: str, key=None) -> String:
    m = _POOL.get(key, String) if key is not None else String()
    m.data = text
    return m
