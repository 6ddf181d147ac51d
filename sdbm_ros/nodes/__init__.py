"""
Thin rclpy nodes over ``sdbm_ros.core``: one module and one executable per node.

``EXECUTABLES`` maps each ``ros2 run sdbm_ros <name>`` executable to its entry
point; setup.py installs them into ``lib/sdbm_ros``.  This module imports
nothing, so setup.py can read it.
"""

EXECUTABLES: dict[str, str] = {
    'plant': 'sdbm_ros.nodes.plant:main',
    'brake': 'sdbm_ros.nodes.actuator:main_brake',
    'drive': 'sdbm_ros.nodes.actuator:main_drive',
    'controller': 'sdbm_ros.nodes.controller:main',
    'driver': 'sdbm_ros.nodes.driver:main',
    'vehicle': 'sdbm_ros.nodes.vehicle:main',
    'estimator': 'sdbm_ros.nodes.estimator:main',
    'sdbm_graph': 'sdbm_ros.nodes.composed:main',
    'vehicle_graph': 'sdbm_ros.nodes.composed:main_vehicle',
    'recorder': 'sdbm_ros.nodes.recorder:main',
}
