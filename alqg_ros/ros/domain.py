"""
Picking a ROS domain id that no other graph of this machine uses.

Probing the network for other DDS participants in a domain is slow and unreliable, so the
method is cooperative: every process of this project that needs a private domain takes an
exclusive, non-blocking ``flock`` on ``<tmpdir>/alqg_ros_domains/<id>.lock`` and keeps it for as
long as it uses the domain (the operating system drops it when the process exits, even after a
crash). The search starts at a hash of the process id, so concurrent processes rarely contend.
Ids 1..200 are used (0 is the ROS default that people's own graphs sit on; Fast DDS allows up
to 232). Graphs started by other tools are not detected: set ``ROS_DOMAIN_ID`` or
``--domain-id`` to choose explicitly.
"""

import fcntl
import os
import tempfile
from typing import Dict, Optional

from alqg_ros.core.errors import ParameterError


#: Domain ids this module hands out.
FIRST_ID = 1
LAST_ID = 200

_held: Dict[int, int] = {}


def _lock_dir() -> str:
    """Return (and create) the directory of the lock files."""
    path = os.path.join(tempfile.gettempdir(), 'alqg_ros_domains')
    os.makedirs(path, exist_ok=True)
    return path


def reserve_domain_id(seed: Optional[int] = None) -> int:
    """
    Reserve a free domain id for this process.

    Parameters
    ----------
    seed : int, optional
        Where the search starts (default: the process id).

    Returns
    -------
    int
        A domain id in ``[FIRST_ID, LAST_ID]`` whose lock this process now holds.

    Raises
    ------
    ParameterError
        If every id is taken.

    """
    span = LAST_ID - FIRST_ID + 1
    start = (os.getpid() if seed is None else seed) * 7919 % span
    directory = _lock_dir()
    for offset in range(span):
        domain = FIRST_ID + (start + offset) % span
        if domain in _held:
            continue
        fd = os.open(os.path.join(directory, f'{domain}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held[domain] = fd
        return domain
    raise ParameterError(f'every ROS domain id {FIRST_ID}..{LAST_ID} is reserved by another '
                         f'alqg_ros process; set ROS_DOMAIN_ID or --domain-id')


def release_domain_id(domain: int) -> None:
    """
    Release a domain id reserved by :func:`reserve_domain_id`.

    Parameters
    ----------
    domain : int
        The id (ignored if this process does not hold it).

    """
    fd = _held.pop(domain, None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
