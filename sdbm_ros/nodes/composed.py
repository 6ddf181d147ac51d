"""
``sdbm_graph``: every node of one SDBM in one process, on one LeanExecutor (nodes/executor.py).

Same nodes, names, topics and parameters as the separate processes; use it
with ``--ros-args -r __ns:=/sdbm1 --params-file ...``.
"""

from __future__ import annotations

from .actuator import BrakeNode, DriveNode
from .base import run
from .controller import ControllerNode
from .driver import DriverNode
from .plant import PlantNode


def main(args=None):
    raise SystemExit(
        run(lambda: [PlantNode(), BrakeNode(), DriveNode(), ControllerNode(), DriverNode()], args)
    )


if __name__ == '__main__':
    main()
