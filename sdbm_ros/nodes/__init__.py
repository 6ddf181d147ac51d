"""Thin rclpy nodes over ``sdbm_ros.core``: one module and one executable per node.

``EXECUTABLES`` maps each ``ros2 run sdbm_ros <name>`` executable to its entry
point; setup.py installs them into ``lib/sdbm_ros``.  This module imports
nothing, so setup.py can read it.
"""

EXECUTABLES: dict[str, str] = {}
