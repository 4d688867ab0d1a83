"""
The whole graph in one process: reference, controller and plant on one executor.

``ros2 run alqg_ros graph [--ros-args --params-file F -p mode:=realtime ...]`` (or
``python -m alqg_ros.ros.graph_process``) is the single-process entry for users: the same
nodes as the three executables, the same parameters (a ``/**`` params file or ``-p`` sets them
on every node that declares them), but one DDS participant and no inter-process hop, so a step
costs an in-process delivery instead of a loopback round trip.

Executor and timer, chosen for latency (docs/ros_graph.md, "Realtime mode"): the
``EventsExecutor`` (7-10 times the throughput of ``SingleThreadedExecutor`` here), which runs
the plant's steady-clock 1 kHz timer and the message callbacks on one thread in the order they
become ready, so the measurement callback of the controller runs right after the plant's tick
published it; the realtime controller's design worker is the only other thread. The reference
is created first and the plant last, so the plant's start-up check sees a controller that is
already there. With the plant's ``exit_when_done`` the process exits 0 after the run, else on
SIGINT/SIGTERM.
"""

import sys
from typing import Any, Dict, List, Optional

from alqg_ros.ros.controller_node import ControllerNode
from alqg_ros.ros.node_common import run_nodes
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.reference_node import ReferenceNode


#: The nodes of the graph, in the order they are created.
GRAPH_NODES = (('reference', ReferenceNode), ('controller', ControllerNode),
               ('plant', PlantNode))


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run reference, controller and plant in this process (``ros2 run alqg_ros graph``).

    Parameters
    ----------
    argv : list of str, optional
        Command line (default ``sys.argv``).

    Returns
    -------
    int
        0 when the run completed or was stopped, 1 on a startup timeout or failure, 2 on a
        configuration error.

    """
    status: Dict[str, Any] = {}

    def _done(nodes: List[Any]) -> bool:
        plant = nodes[-1]
        status['failed'] = plant.failed
        return plant.done and (plant.failed is not None
                               or plant.get_parameter('exit_when_done').value)

    code = run_nodes([factory for _, factory in GRAPH_NODES], argv,
                     [name for name, _ in GRAPH_NODES], _done)
    if code == 0 and status.get('failed'):
        print(f'graph: {status["failed"]}', file=sys.stderr)
        return 1
    return code


if __name__ == '__main__':
    sys.exit(main())
