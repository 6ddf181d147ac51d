"""
``sdbm_graph``: every node of one SDBM in one process, on one LeanExecutor (nodes/executor.py).

Same nodes, names, topics and parameters as the separate processes; use it
with ``--ros-args -r __ns:=/sdbm1 --params-file ...``.  The nodes' periodic inputs
come from the nodes beside them without DDS (:mod:`.intra`, as rclcpp's
intra-process comms; every sample is still published for the rest of the graph);
``--no-intra-process`` sends them through DDS as between processes.

``vehicle_graph --sdbms N [--estimator] [--record DIR [--log-time receive|stamp]]``: a whole
vehicle in one process: the vehicle simulator (and the estimator) in ``/vehicle``, and brake,
drive, controller and driver of each SDBM in ``/sdbm1`` ... ``/sdbmN`` (the namespaces are the
nodes' own: no ``__ns`` remap); with ``--record`` the recorder too (:func:`in_process_recorder`).
"""

from __future__ import annotations

import sys

from .actuator import BrakeNode, DriveNode
from .base import run
from .controller import ControllerNode
from .driver import DriverNode
from .plant import PlantNode


#: the in-process recorder's flush period [s] (a recorder process: 0.5, param_specs)
IN_PROCESS_FLUSH_S = 0.1
#: the in-process recorder's discovery period [s] (a recorder process: 0.2)
IN_PROCESS_DISCOVERY_S = 1.0


def in_process_recorder(output: str, log_time: str):
    """
    Return the recorder as a node of this process (``--record DIR``; ``sdbm launch`` does it).

    It takes the periodic topics from the nodes beside it as they are sent (intra.IntraBus.tap),
    not over DDS, and the rest (diagnostics, status, parameters) from DDS as a recorder
    process does; a topic that gets a publisher elsewhere comes from DDS.
    """
    from rclpy.parameter import Parameter

    from .recorder import RecorderNode

    return RecorderNode(
        namespace='/',
        parameter_overrides=[
            Parameter('output', value=output),
            Parameter('log_time', value=log_time),
            # in the loop's own thread: a short chunk at a time (a flush of 0.5 s of a vehicle,
            # 4800 samples, made the next tick late), and the graph looked at once a second
            Parameter('flush_period', value=IN_PROCESS_FLUSH_S),
            Parameter('discovery_period', value=IN_PROCESS_DISCOVERY_S),
        ],
    )


def main(args=None):
    raise SystemExit(
        run(
            lambda: [PlantNode(), BrakeNode(), DriveNode(), ControllerNode(), DriverNode()],
            args,
            intra_process=True,
        )
    )


def main_vehicle(args=None):
    import argparse

    argv = list(args if args is not None else sys.argv)
    ours = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    ap = argparse.ArgumentParser(prog='vehicle_graph', add_help=False)
    ap.add_argument('--sdbms', type=int, default=4)
    ap.add_argument('--estimator', action='store_true')
    ap.add_argument('--record', default=None)
    ap.add_argument('--log-time', default='receive', choices=('receive', 'stamp'))
    known, _ = ap.parse_known_args(ours)

    def nodes():
        from .estimator import EstimatorNode
        from .vehicle import VehicleNode

        out = [VehicleNode(namespace='/vehicle')]
        if known.estimator:
            out.append(EstimatorNode(namespace='/vehicle'))
        for i in range(1, known.sdbms + 1):
            ns = f'/sdbm{i}'
            out += [
                BrakeNode(namespace=ns),
                DriveNode(namespace=ns),
                ControllerNode(namespace=ns),
                DriverNode(namespace=ns),
            ]
        if known.record:
            out.append(in_process_recorder(known.record, known.log_time))
        return out

    raise SystemExit(run(nodes, args, intra_process=True))


if __name__ == '__main__':
    main()
