"""
The ``thread_priority`` parameter: run a node's process under SCHED_FIFO, as ros2_control does.

A 1 kHz loop across processes meets its deadline only when each wake-up on its path (the
plant's timer, the measurement at the controller, the command at the plant) gets a CPU at
once. Under the default scheduler a woken thread may wait behind the other processes' threads
(the reference's set-points, the design worker, Fast DDS's own threads) on the two cores. With
every node process at SCHED_FIFO 50 the realtime ``adapted`` loop across processes was on time
in 99.42-99.75 % of its periods, against 97.19-98.65 % without, in interleaved 10 s runs
(docs/ros_graph.md, "Realtime mode").

``thread_priority`` is the SCHED_FIFO priority (1-99) of every thread of the node's process:
those rclpy and Fast DDS started before the node read its parameters and, inherited, those it
starts later (the realtime design worker); 0 (the default) leaves the scheduler alone.
ros2_control's ``controller_manager`` has a parameter of that name (default 50) and, when the
kernel refuses (no permission: see ``ulimit -r``, or the ``realtime`` group of its docs), warns
and runs on; so does this node: :func:`apply_thread_priority` reports the refusal and the node
logs it as a warning. A process with several nodes takes the highest priority asked for.
Linux only (``os.sched_setscheduler``); elsewhere a non-zero value is reported as refused.
"""

import os
from typing import Optional, Tuple

#: Name of the parameter.
PARAMETER = 'thread_priority'

#: The priority ``alqg run --mode realtime`` asks for (ros2_control's default).
REALTIME_PRIORITY = 50


def apply_thread_priority(priority: int) -> Tuple[int, Optional[str]]:
    """
    Put every thread of this process under SCHED_FIFO at ``priority`` (0: leave them alone).

    Parameters
    ----------
    priority : int
        1-99 (the range is the parameter's, checked when it is declared); 0 does nothing.

    Returns
    -------
    tuple
        ``(applied, refusal)``: the SCHED_FIFO priority the process's threads run at
        afterwards (0: the default scheduler) and why the kernel refused, or None.

    """
    if priority <= 0:
        return 0, None
    if not hasattr(os, 'sched_setscheduler'):
        return 0, 'this system has no os.sched_setscheduler'
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        threads = [0]
    param = os.sched_param(priority)
    try:
        for tid in threads:
            try:
                current = os.sched_getscheduler(tid)
                if (current == os.SCHED_FIFO
                        and os.sched_getparam(tid).sched_priority >= priority):
                    continue  # another node of this process asked for more
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:
                pass  # the thread ended meanwhile
    except OSError as error:
        return 0, f'the kernel refused SCHED_FIFO {priority}: {error}'
    return os.sched_getparam(0).sched_priority, None


def apply_node_thread_priority(node: object, priority: int) -> int:
    """
    Apply a node's ``thread_priority`` and warn (once, at start) when the kernel refuses it.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (for its logger).
    priority : int
        The parameter's value.

    Returns
    -------
    int
        The SCHED_FIFO priority the process's threads run at (0: the default scheduler).

    """
    applied, refusal = apply_thread_priority(priority)
    if refusal is not None:
        node.get_logger().warning(f'{PARAMETER} {priority}: {refusal}; the node runs under the '
                                  'default scheduler')
    return applied
