"""
Picking a ROS domain id that no other graph of this machine uses, as launch_testing does.

Probing the network for other DDS participants in a domain is slow and unreliable, so the
method is cooperative and shared with the ROS 2 tools: ``domain_coordinator`` (the package
launch_testing and ros2's own tests use) reserves id ``d`` by binding a TCP socket to port
``32768 + d``; whoever holds the bound socket owns the id, and the operating system frees it
when the socket is closed or the process dies, even after a crash. No file is created, so
nothing can be planted in a shared directory. Ids are 1..100, as domain_coordinator hands them
out: 0 is the ROS default that people's own graphs sit on, and above 101 the DDS ports
(``7400 + 250 d`` and up) would reach Linux's ephemeral range (32768 and up). The search starts
at a hash of the process id, so concurrent processes rarely contend, and later searches of
the same process start after the id it reserved last: a process that starts graph after graph
(a test suite) does not get back the id it has just released, whose ports may still be busy
(Jazzy's ros2cli binds its daemon's port ``11511 + d`` without ``SO_REUSEADDR``, so for about
60 s after ``ros2 daemon stop`` no daemon can start on that domain; fixed upstream after Jazzy,
ros2/ros2cli#947) or whose participants other processes may still hold. Graphs of tools that do
not use domain_coordinator are not detected: set ``ROS_DOMAIN_ID`` or ``--domain-id`` to
choose explicitly.
"""

import contextlib
import os
from typing import Callable, Dict, Optional

from alqg_ros.core.errors import ParameterError
import domain_coordinator
from domain_coordinator.impl import PORT_BASE


#: Domain ids this module hands out (domain_coordinator's range).
FIRST_ID = 1
LAST_ID = 100
#: Id ``d`` is held by the socket bound to this port plus ``d`` (domain_coordinator's base).
RESERVATION_PORT_BASE = PORT_BASE

_held: Dict[int, contextlib.AbstractContextManager] = {}
#: The id this process reserved last; the next search without a seed starts after it.
_last_reserved: Optional[int] = None


def _selector(start: int) -> Callable[[], int]:
    """Return a domain_coordinator selector that walks ``FIRST_ID..LAST_ID`` from ``start``."""
    span = LAST_ID - FIRST_ID + 1
    state = {'offset': 0}

    def select() -> int:
        domain = FIRST_ID + (start + state['offset']) % span
        state['offset'] += 1
        return domain
    return select


def reserve_domain_id(seed: Optional[int] = None) -> int:
    """
    Reserve a free domain id for this process.

    Parameters
    ----------
    seed : int, optional
        Where the search starts (default: after the id this process reserved last, or at a
        hash of the process id for its first reservation).

    Returns
    -------
    int
        A domain id in ``[FIRST_ID, LAST_ID]`` that this process now holds (its port
        ``RESERVATION_PORT_BASE + id`` is bound) until :func:`release_domain_id`.

    Raises
    ------
    ParameterError
        If every id is taken.

    """
    global _last_reserved
    span = LAST_ID - FIRST_ID + 1
    if seed is None and _last_reserved is not None:
        start = (_last_reserved - FIRST_ID + 1) % span
    else:
        start = (os.getpid() if seed is None else seed) * 7919 % span
    reservation = domain_coordinator.domain_id(_selector(start))
    try:
        domain = reservation.__enter__()
    except RuntimeError as error:
        raise ParameterError(
            f'every ROS domain id {FIRST_ID}..{LAST_ID} is reserved (ports '
            f'{RESERVATION_PORT_BASE + FIRST_ID}..{RESERVATION_PORT_BASE + LAST_ID} are bound by '
            f'domain_coordinator users); set ROS_DOMAIN_ID or --domain-id') from error
    _held[domain] = reservation
    _last_reserved = domain
    return domain


def release_domain_id(domain: int) -> None:
    """
    Release a domain id reserved by :func:`reserve_domain_id`.

    Parameters
    ----------
    domain : int
        The id (ignored if this process does not hold it).

    """
    reservation = _held.pop(domain, None)
    if reservation is not None:
        reservation.__exit__(None, None, None)
