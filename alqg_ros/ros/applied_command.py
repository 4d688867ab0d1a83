"""
The command the plant applied over a step, as a stamped message (``alqg/applied_command``).

``alqg/command`` is a ``Float64MultiArray`` (the ros2_control forward-command convention): it
has no stamp, and anyone on the domain can publish on it, so an evaluation that pairs what
arrives there with the controller's steps counts commands the plant refused. The plant
therefore publishes, for every step ``k`` it integrates, the voltages it actually held over
``[t_k, t_k+1]`` (the controller's command, the held one in realtime, or 0 V of the watchdog)
as a ``sensor_msgs/JointState`` stamped ``t_k`` with the wheel joint names and
``effort = [u_r, u_l]`` in V (the voltage is the effort a DC motor drive commands). The monitor
and ``alqg report`` read ``u`` from it.
"""

from typing import Sequence, Tuple

from alqg_ros.core.errors import ShapeError
from alqg_ros.ros import cdr
from alqg_ros.ros.conversions import JOINT_NAMES
import numpy as np


class AppliedCommandEncoder:
    """
    Serialise applied commands for ``Publisher.publish(bytes)``.

    Parameters
    ----------
    names : sequence of str
        The right and left wheel joint names (the plant's ``right_wheel_names``,
        ``left_wheel_names``), in that order.

    """

    def __init__(self, names: Sequence[str] = JOINT_NAMES) -> None:
        """Precompute the joint names."""
        self._encode = cdr.JointStateEncoder(tuple(names))

    def __call__(self, stamp_ns: int, u: Sequence[float]) -> bytes:
        """
        Return the serialised JointState holding the voltages ``u`` applied from ``stamp_ns``.

        Parameters
        ----------
        stamp_ns : int
            ``t_k`` in ns (>= 0).
        u : sequence of float, shape (2,)
            ``[u_r, u_l]`` in V.

        Returns
        -------
        bytes
            The serialised ``sensor_msgs/JointState`` (effort = voltages).

        """
        return self._encode(int(stamp_ns), (), (), (float(u[0]), float(u[1])))


def applied_command_from_cdr(data: bytes,
                             name: str = 'applied_command') -> Tuple[int, np.ndarray]:
    """
    Read an applied command from its serialised JointState.

    Parameters
    ----------
    data : bytes
        Serialised ``sensor_msgs/JointState`` (little-endian CDR).
    name : str
        Topic name used in error messages.

    Returns
    -------
    stamp_ns : int
        ``t_k`` in ns.
    u : numpy.ndarray, shape (2,)
        The voltages.

    Raises
    ------
    ShapeError
        If the bytes are malformed or ``effort`` does not hold two finite values (always
        ``[u_r, u_l]``: the names are the plant's configured wheel joints, right first).

    """
    try:
        fields = cdr.read_joint_state(data)
    except cdr.UnsupportedEncoding as error:
        raise ShapeError(f'{name}: {error}') from error
    u = np.array(fields.effort, dtype=np.float64)
    if u.shape != (2,) or not np.all(np.isfinite(u)):
        raise ShapeError(f'{name}.effort must hold 2 finite values, got {list(fields.effort)}')
    return fields.stamp_ns, u
