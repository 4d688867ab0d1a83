"""
The path figure of ``alqg report``: both poses in the plane, and the slip over time.

Left: the path dead-reckoned from the measured wheel rates (``alqg/odom``) and the plant's true
path (``alqg/ground_truth/odom``: the MuJoCo chassis; for the model plant the rolling
kinematics, so the two coincide up to the measurement). Right: the body slip speed, odometry
forward speed minus true forward speed (m/s), and the yaw-rate difference (rad/s).
"""

from pathlib import Path
from typing import Mapping, Union

from alqg_ros.experiments.plots import _save, FIGSIZE
from matplotlib.figure import Figure
import numpy as np


#: File name of the figure in a scenario's output directory.
PATH_PNG = 'path.png'


def plot_path(odometry: Mapping[str, np.ndarray], path: Union[str, Path],
              title: str = 'path') -> Path:
    """
    Draw the path of both poses and the slip.

    Parameters
    ----------
    odometry : mapping
        :func:`alqg_ros.bag.odometry_reader.read_odometry` output.
    path : str or pathlib.Path
        PNG file to write.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.

    """
    t, odom, truth = odometry['t'], odometry['odom'], odometry['truth']
    figure = Figure(figsize=(FIGSIZE[0] * 1.4, FIGSIZE[1]))
    left, right = figure.subplots(1, 2)
    left.plot(truth[:, 0], truth[:, 1], label='true (ground_truth/odom)')
    left.plot(odom[:, 0], odom[:, 1], '--', label='wheel odometry (odom)')
    left.set_xlabel('x [m]')
    left.set_ylabel('y [m]')
    left.set_aspect('equal', adjustable='datalim')
    left.legend(loc='best', fontsize='small')
    left.set_title('path')
    right.plot(t, odom[:, 3] - truth[:, 3], label='forward slip: v_odom - v_true [m/s]')
    right.plot(t, odom[:, 4] - truth[:, 4], label='yaw-rate difference [rad/s]')
    right.set_xlabel('t [s]')
    right.legend(loc='best', fontsize='small')
    right.set_title('slip')
    figure.suptitle(title)
    figure.tight_layout()
    return _save(figure, path)
