"""
The ``cpu_affinity`` parameter: pin a node's process (all its threads) to a set of CPUs.

On a 2-core machine the three node processes of a lockstep run share the cores; the kernel
wakes each process where the one that woke it ran, so the controller's core step and the
plant's callback keep evicting each other's caches (a step of the core took 150 us with the
controller pinned, 190-210 us without, measured beside each other: docs/ros_graph.md, issue 14).
``cpu_affinity`` (as ros2_control's controller manager has one) is a comma-separated list of
CPU ids, empty (the default) leaves the process where the kernel puts it. It applies to every
thread the process has (rclpy's and Fast DDS's, created before the node reads its parameters)
and, inherited, to every thread it starts later (the realtime design worker). A process with
several nodes takes the set of the last node built. Linux only (``os.sched_setaffinity``);
elsewhere a non-empty value is refused.
"""

import os
from typing import Tuple

from alqg_ros.core.errors import ParameterError

#: Name of the parameter.
PARAMETER = 'cpu_affinity'


def _refuse(text: str, reason: str) -> ParameterError:
    """Return the error of a refused value, naming the parameter."""
    error = ParameterError(f'parameter {PARAMETER!r}: {text!r} refused: {reason}')
    error.parameter = PARAMETER
    return error


def parse_cpu_affinity(text: str, cpu_count: int) -> Tuple[int, ...]:
    """
    Parse a ``cpu_affinity`` value.

    Parameters
    ----------
    text : str
        Comma-separated CPU ids (``'0'``, ``'0,1'``), or empty for no pinning.
    cpu_count : int
        The number of CPUs (ids must be below it).

    Returns
    -------
    tuple of int
        The distinct CPU ids in increasing order (empty: no pinning).

    Raises
    ------
    ParameterError
        If an entry is not a non-negative integer below ``cpu_count``.

    """
    if not text.strip():
        return ()
    cpus = set()
    for entry in text.split(','):
        entry = entry.strip()
        if not entry.isdigit() or not entry.isascii():
            raise _refuse(text, f'{entry!r} is not a CPU id (comma-separated integers >= 0)')
        if int(entry) >= cpu_count:
            raise _refuse(text, f'CPU {int(entry)} does not exist (this machine has CPUs 0 to '
                                f'{cpu_count - 1})')
        cpus.add(int(entry))
    return tuple(sorted(cpus))


def apply_cpu_affinity(text: str) -> Tuple[int, ...]:
    """
    Pin every thread of this process to the CPUs of ``text`` (nothing for an empty value).

    Parameters
    ----------
    text : str
        The ``cpu_affinity`` value.

    Returns
    -------
    tuple of int
        The CPUs the process may run on afterwards (empty when ``text`` is empty).

    Raises
    ------
    ParameterError
        If the value is refused (see :func:`parse_cpu_affinity`), or pinning is not
        available on this system or not allowed.

    """
    cpus = parse_cpu_affinity(text, os.cpu_count() or 1)
    if not cpus:
        return ()
    if not hasattr(os, 'sched_setaffinity'):
        raise _refuse(text, 'this system has no os.sched_setaffinity')
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        threads = [0]
    try:
        for tid in threads:
            try:
                os.sched_setaffinity(tid, cpus)
            except ProcessLookupError:
                pass  # the thread ended meanwhile
    except OSError as error:
        raise _refuse(text, f'the kernel refused it: {error}') from error
    return tuple(sorted(os.sched_getaffinity(0)))
