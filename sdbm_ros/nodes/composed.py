"""
``sdbm_graph``: every node of one SDBM in one process, on one LeanExecutor (nodes/executor.py).

Same nodes, names, topics and parameters as the separate processes; use it
with ``--ros-args -r __ns:=/sdbm1 --params-file ...``.  The nodes' periodic inputs
come from the nodes beside them without DDS (:mod:`.intra`, as rclcpp's
intra-process comms; every sample is still published for the rest of the graph);
``--no-intra-process`` sends them through DDS as between processes.

``vehicle_graph --sdbms N [--estimator]``: a whole vehicle in one process: the vehicle
simulator (and the estimator) in ``/vehicle``, and brake, drive, controller and driver of each
SDBM in ``/sdbm1`` ... ``/sdbmN`` (the namespaces are the nodes' own: no ``__ns`` remap).
"""

from __future__ import annotations

import sys

from .actuator import BrakeNode, DriveNode
from .base import run
from .controller import ControllerNode
from .driver import DriverNode
from .plant import PlantNode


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
        return out

    raise SystemExit(run(nodes, args, intra_process=True))


if __name__ == '__main__':
    main()
