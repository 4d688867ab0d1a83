"""
Helpers of the rclpy tests: private contexts on reserved domain ids, spinning until a condition.

Every graph gets a private :class:`rclpy.context.Context` initialised on a domain id reserved
with :func:`alqg_ros.ros.domain.reserve_domain_id` (domain_coordinator, so concurrent test
processes of this project never share a domain), with discovery kept on localhost.
"""

import contextlib
import os
import time
from typing import Any, Callable, Iterator, List, Optional

from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
from alqg_ros.ros.node_common import make_executor
import rclpy
from rclpy.context import Context


os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

#: Default deadline of :meth:`RosGraph.spin_until` in s. Every caller asserts the condition,
#: so the deadline costs nothing when all is well; 10 s was short for discovery plus a few
#: steps on a loaded 2-core machine.
DEFAULT_DEADLINE = 60.0


class RosGraph:
    """
    A private context, its executor and the nodes added to it.

    Parameters
    ----------
    domain_id : int
        The ROS domain id.
    executor_kind : str
        ``'events'`` or ``'single'``.

    """

    def __init__(self, domain_id: int, executor_kind: str = 'events') -> None:
        """Initialise the context on ``domain_id`` and create the executor."""
        self.domain_id = domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.executor = make_executor(self.context, executor_kind)
        self.nodes: List[Any] = []

    def add(self, node: Any) -> Any:
        """
        Add a node to the executor and return it.

        Parameters
        ----------
        node : rclpy.node.Node
            A node built with ``context=graph.context``.

        Returns
        -------
        rclpy.node.Node
            The node.

        """
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, condition: Callable[[], bool],
                   timeout: float = DEFAULT_DEADLINE) -> bool:
        """
        Spin until ``condition()`` is true or ``timeout`` wall-clock seconds passed.

        Parameters
        ----------
        condition : callable
            The predicate.
        timeout : float
            Deadline in s (a deadline, reached only when the condition never comes).

        Returns
        -------
        bool
            The final value of ``condition()``.

        """
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return bool(condition())
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for_steps(self, count: int) -> None:
        """
        Process ``count`` executor iterations (for "nothing else happens" checks).

        Parameters
        ----------
        count : int
            Iterations of ``spin_once(timeout_sec=0.01)``.

        """
        for _ in range(count):
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Shut the executor down, destroy the nodes, shut the context down."""
        try:
            self.executor.shutdown()
        finally:
            for node in self.nodes:
                node.destroy_node()
            if self.context.ok():
                rclpy.shutdown(context=self.context)


@contextlib.contextmanager
def ros_graph(executor_kind: str = 'events',
              domain_id: Optional[int] = None) -> Iterator[RosGraph]:
    """
    Yield a :class:`RosGraph` on a reserved domain id and always tear it down.

    Parameters
    ----------
    executor_kind : str
        ``'events'`` or ``'single'``.
    domain_id : int, optional
        Use this id instead of reserving one.

    Yields
    ------
    RosGraph
        The graph.

    """
    reserved = domain_id is None
    domain = reserve_domain_id() if reserved else domain_id
    graph = RosGraph(domain, executor_kind)
    try:
        yield graph
    finally:
        try:
            graph.close()
        finally:
            if reserved:
                release_domain_id(domain)


def overrides(values: dict) -> list:
    """
    Turn a parameter dict into rclpy ``parameter_overrides``.

    Parameters
    ----------
    values : dict
        Name -> value.

    Returns
    -------
    list of rclpy.parameter.Parameter
        The overrides.

    """
    from rclpy.parameter import Parameter
    return [Parameter(name, value=value) for name, value in values.items()]


def plant_beside_reference(graph: RosGraph, plant_values: dict) -> Any:
    """
    Add a reference node and a plant node with ``plant_values`` to ``graph``.

    For tests whose controller runs as its own process (``ros2 run alqg_ros controller``).

    Parameters
    ----------
    graph : RosGraph
        The graph.
    plant_values : dict
        Plant parameter overrides.

    Returns
    -------
    PlantNode
        The plant.

    """
    from alqg_ros.ros.plant_node import PlantNode
    from alqg_ros.ros.reference_node import ReferenceNode
    graph.add(ReferenceNode(context=graph.context))
    return graph.add(PlantNode(context=graph.context,
                               parameter_overrides=overrides(plant_values)))
