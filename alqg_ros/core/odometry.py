"""
Dead-reckoning odometry of a differential drive, as ros2_control's diff_drive_controller does it.

Each update takes the two wheels' angle increments over one period, turns them into the
distance travelled ``ds = r (dphi_r + dphi_l) / 2`` and the heading change
``dyaw = r (dphi_r - dphi_l) / d`` (the kinematics of :func:`alqg_ros.core.model.body_twist`)
and moves the pose along the arc: exactly along a circle when ``|dyaw| > 1e-6``, with the
second-order Runge-Kutta midpoint heading otherwise (diff_drive_controller's
``integrateExact`` / ``integrateRungeKutta2``). The pose never enters the control loop.
"""

import math
from typing import Tuple

from alqg_ros.core.model import DEFAULT_CONSTANTS, RobotConstants
from alqg_ros.core.validation import ArrayLike, as_array
import numpy as np


#: Heading change below which the midpoint (Runge-Kutta 2) update replaces the exact arc.
EXACT_ARC_THRESHOLD = 1e-6


def integrate_pose(pose: Tuple[float, float, float], distance: float,
                   heading_change: float) -> Tuple[float, float, float]:
    """
    Move a planar pose by a distance along an arc of the given heading change.

    Parameters
    ----------
    pose : tuple of float
        ``(x, y, yaw)`` in m, m, rad.
    distance : float
        Arc length in m (forward positive).
    heading_change : float
        Change of yaw over the arc in rad (counter-clockwise positive).

    Returns
    -------
    tuple of float
        The new ``(x, y, yaw)``.

    """
    x, y, yaw = pose
    if abs(heading_change) < EXACT_ARC_THRESHOLD:
        mid = yaw + 0.5 * heading_change
        return (x + distance * math.cos(mid), y + distance * math.sin(mid),
                yaw + heading_change)
    radius = distance / heading_change
    new_yaw = yaw + heading_change
    return (x + radius * (math.sin(new_yaw) - math.sin(yaw)),
            y - radius * (math.cos(new_yaw) - math.cos(yaw)), new_yaw)


class DiffDriveOdometry:
    """
    Pose ``[x, y, yaw]`` and twist from wheel angle increments (no slip assumed).

    Parameters
    ----------
    constants : RobotConstants
        Wheel radius ``r`` and wheel base ``d``.

    """

    def __init__(self, constants: RobotConstants = DEFAULT_CONSTANTS) -> None:
        """Start at the origin, heading along x."""
        self._r = float(constants.r)
        self._d = float(constants.d)
        self._pose = (0.0, 0.0, 0.0)

    @property
    def pose(self) -> np.ndarray:
        """Return ``[x, y, yaw]`` (m, m, rad)."""
        return np.array(self._pose)

    def reset(self) -> None:
        """Return to the origin."""
        self._pose = (0.0, 0.0, 0.0)

    def update(self, angle_increments: ArrayLike) -> np.ndarray:
        """
        Advance by one period's wheel angle increments.

        Parameters
        ----------
        angle_increments : array_like, shape (2,)
            ``[dphi_r, dphi_l]`` in rad (``rate * dt`` from velocity feedback, as
            diff_drive_controller with ``position_feedback: false``).

        Returns
        -------
        numpy.ndarray, shape (3,)
            The new pose.

        """
        right, left = as_array(angle_increments, 'angle_increments', (2,)).tolist()
        distance = self._r * (right + left) / 2.0
        heading_change = self._r * (right - left) / self._d
        self._pose = integrate_pose(self._pose, distance, heading_change)
        return self.pose
