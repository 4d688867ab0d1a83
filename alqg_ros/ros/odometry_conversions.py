"""
``nav_msgs/Odometry`` of the plant node, laid out as ros2_control's diff_drive_controller does.

Pose in the ``odom`` frame (``header.frame_id``), twist in the body frame (``child_frame_id``,
``base_link``): position ``x, y``, orientation the yaw quaternion, ``twist.linear.x`` the
forward speed, ``twist.angular.z`` the yaw rate. Covariances are left zero (this package has
no estimate of them; diff_drive_controller fills only the diagonal from fixed parameters).
"""

import math
from typing import Tuple

from alqg_ros.core.errors import InputTypeError
from alqg_ros.ros.conversions import stamp_from_ns
from nav_msgs.msg import Odometry
import numpy as np


def odometry_message(stamp_ns: int, pose: np.ndarray, twist: np.ndarray,
                     frame_id: str = 'odom', child_frame_id: str = 'base_link') -> Odometry:
    """
    Build a ``nav_msgs/Odometry``.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the step.
    pose : numpy.ndarray, shape (3,)
        ``[x, y, yaw]`` in m, m, rad.
    twist : numpy.ndarray, shape (2,)
        ``[forward speed, yaw rate]`` in m/s, rad/s.
    frame_id, child_frame_id : str
        Frames of the pose and of the twist.

    Returns
    -------
    nav_msgs.msg.Odometry
        The message.

    """
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    x, y, yaw = (float(v) for v in pose)
    msg.pose.pose.position.x = x
    msg.pose.pose.position.y = y
    msg.pose.pose.orientation.z = math.sin(yaw / 2.0)
    msg.pose.pose.orientation.w = math.cos(yaw / 2.0)
    msg.twist.twist.linear.x = float(twist[0])
    msg.twist.twist.angular.z = float(twist[1])
    return msg


def pose_from_odometry(msg: Odometry) -> Tuple[float, float, float, float, float]:
    """
    Read ``(x, y, yaw, forward speed, yaw rate)`` from an ``Odometry`` (planar motion).

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        The message (from a subscriber or a bag).

    Returns
    -------
    tuple of float
        Pose and twist.

    Raises
    ------
    InputTypeError
        If ``msg`` has no pose and twist.

    """
    try:
        position = msg.pose.pose.position
        q = msg.pose.pose.orientation
        twist = msg.twist.twist
    except AttributeError as error:
        raise InputTypeError(f'expected a nav_msgs/Odometry, got {type(msg).__name__}') from error
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return (float(position.x), float(position.y), yaw, float(twist.linear.x),
            float(twist.angular.z))
