"""
ROS 2 launch file: the SDBM graph for N SDBMs, like `sdbm launch` (for machines with launch_ros).

    ros2 launch sdbm_ros sdbm.launch.py sdbms:=2 scenario:=fig6 [params:=my.yaml] [composed:=true]
    [sim_time:=false]
    ros2 launch sdbm_ros sdbm.launch.py vehicle:=true scenario:=track_sudden_drop
    [true_speed:=true] [radar:=true]     # a whole vehicle of vehicle.n SDBMs (docs/vehicle.md)

Recording (`--record` of `sdbm launch`) is the `recorder` executable: add
`record:=DIR`.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

NODES = ('plant', 'brake', 'drive', 'controller', 'driver')
SDBM_NODES = ('brake', 'drive', 'controller', 'driver')  # a whole vehicle: the plants' part is its


def _nodes(context):
    share = get_package_share_directory('sdbm_ros')
    n = int(context.launch_configurations['sdbms'])
    scenario = context.launch_configurations['scenario']
    composed = context.launch_configurations['composed'].lower() == 'true'
    sim = context.launch_configurations['sim_time'].lower() == 'true'
    files = [os.path.join(share, 'config', 'sdbm.yaml')]
    if context.launch_configurations['params']:
        files.append(context.launch_configurations['params'])
    import tempfile

    from sdbm_ros.core.param_specs import read_params_files
    from sdbm_ros.core.scenario import load_scenario, node_overrides, ros_params_sections
    import yaml

    sc = load_scenario(scenario)
    record = bool(context.launch_configurations['record'])
    vehicle = context.launch_configurations['vehicle'].lower() == 'true'
    estimate = vehicle and context.launch_configurations['true_speed'].lower() != 'true'
    radar = context.launch_configurations['radar'].lower() == 'true'
    vals = read_params_files(files)
    if vehicle:
        n = int(vals['plant']['vehicle.n'])  # a vehicle simulates all of its SDBMs
    # the one function that maps a scenario to node parameters (also used by `sdbm launch`), as a
    # parameter file with one section per node: composed in one process, every node still reads
    # only its own section (the plant is the clock, the others are in the lockstep)
    over = ros_params_sections(
        node_overrides(
            sc,
            sc.source or scenario,
            sim_time=sim,
            record=record,
            vehicle={'sdbms': n, 'plant': vals['plant'], 'estimate': estimate, 'radar': radar}
            if vehicle
            else None,
        )
    )
    fd, over_file = tempfile.mkstemp(prefix='sdbm_launch_', suffix='.yaml')
    with os.fdopen(fd, 'w') as f:
        yaml.safe_dump(over, f, sort_keys=False)
    params = files + [over_file]
    actions = []
    if vehicle:
        remaps = [('/clock', '/vehicle/clock')] if sim else []  # one clock for the vehicle
        if composed:
            sims = [('vehicle_graph', ['--sdbms', str(n)] + (['--estimator'] if estimate else []))]
        else:
            sims = [('vehicle', [])] + ([('estimator', [])] if estimate else [])
        for name, arguments in sims:
            actions.append(
                Node(
                    package='sdbm_ros',
                    executable=name,
                    # vehicle_graph gives each node its own namespace: no __ns remap for it
                    namespace=None if name == 'vehicle_graph' else 'vehicle',
                    arguments=arguments,
                    parameters=params,
                    remappings=remaps,
                    output='screen',
                )
            )
        if not composed:
            for i in range(1, n + 1):
                for name in SDBM_NODES:
                    actions.append(
                        Node(
                            package='sdbm_ros',
                            executable=name,
                            namespace=f'sdbm{i}',
                            parameters=params,
                            remappings=remaps,
                            output='screen',
                        )
                    )
        n = 0  # no separate SDBMs below
    for i in range(1, n + 1):
        ns = f'sdbm{i}'
        remaps = [('/clock', f'/{ns}/clock')] if sim else []
        for name in ['sdbm_graph'] if composed else NODES:
            actions.append(
                Node(
                    package='sdbm_ros',
                    executable=name,
                    namespace=ns,
                    parameters=params,
                    remappings=remaps,
                    output='screen',
                )
            )
    record = context.launch_configurations['record']
    if record:
        actions.append(
            Node(
                package='sdbm_ros',
                executable='recorder',
                parameters=[{'output': record}],
                output='screen',
            )
        )
    return actions


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument('sdbms', default_value='1', description='number of SDBMs'),
            DeclareLaunchArgument(
                'scenario', default_value='fig6', description='scenario name or file'
            ),
            DeclareLaunchArgument(
                'params', default_value='', description='parameter file on top of config/sdbm.yaml'
            ),
            DeclareLaunchArgument(
                'composed', default_value='false', description='one process per SDBM'
            ),
            DeclareLaunchArgument(
                'sim_time',
                default_value='true',
                description='simulated time (default, as `sdbm launch`): per-SDBM clock, lockstep',
            ),
            DeclareLaunchArgument(
                'record', default_value='', description='record to this bag directory'
            ),
            DeclareLaunchArgument(
                'vehicle',
                default_value='false',
                description='a whole vehicle: one simulator, the speed estimator, vehicle.n SDBMs',
            ),
            DeclareLaunchArgument(
                'true_speed',
                default_value='false',
                description='with vehicle: the controllers read the true speed (no estimator)',
            ),
            DeclareLaunchArgument(
                'radar', default_value='false', description='with vehicle: a Doppler radar'
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
