"""
The message types of the topic interface (docs/interface.md); the nodes publish and take raw CDR.

The fields and units are in :mod:`sdbm_ros.core.interface`; the CDR codec is
there too (no ROS import).
"""

from __future__ import annotations

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import String

__all__ = ['TwistStamped', 'Vector3Stamped', 'WrenchStamped', 'String']
