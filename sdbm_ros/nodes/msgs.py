"""Message conversions of the topic interface (docs/interface.md); no physics here."""
from __future__ import annotations

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import String

from .base import set_stamp

__all__ = ["TwistStamped", "Vector3Stamped", "WrenchStamped", "String", "torque_msg", "torque_of"]


def torque_msg(value: float, ns: int, frame: str = "wheel") -> WrenchStamped:
    m = WrenchStamped()
    set_stamp(m, ns)
    m.header.frame_id = frame
    m.wrench.torque.y = float(value)
    return m


def torque_of(m: WrenchStamped) -> float:
    return m.wrench.torque.y


def twist_msg(ns: int, *, linear_x: float = 0.0, angular_y: float = 0.0, frame: str = "wheel") -> TwistStamped:
    m = TwistStamped()
    set_stamp(m, ns)
    m.header.frame_id = frame
    m.twist.linear.x = float(linear_x)
    m.twist.angular.y = float(angular_y)
    return m


def creep_msg(ns: int, s: float, v_s: float, f_x: float, frame: str = "wheel") -> Vector3Stamped:
    m = Vector3Stamped()
    set_stamp(m, ns)
    m.header.frame_id = frame
    m.vector.x, m.vector.y, m.vector.z = float(s), float(v_s), float(f_x)
    return m


def string_msg(text: str) -> String:
    m = String()
    m.data = text
    return m
