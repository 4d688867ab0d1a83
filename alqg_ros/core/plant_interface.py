"""
The interface every plant kind satisfies, so the runner and the nodes never branch on the kind.

A plant is the true robot behind the controller: it measures ``y_k``, integrates one control
period with ``u_k`` held, and exposes the truth for evaluation. The model plant
(:class:`alqg_ros.core.plant.Plant`, eqs. 1.2-1.11) and the MuJoCo rigid-body plant
(:class:`alqg_ros.plants.mujoco_plant.MujocoPlant`) both satisfy :class:`PlantInterface`;
:func:`alqg_ros.core.plant_kinds.make_plant` builds the one a configuration names.
"""

from typing import Any, Dict, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class PlantInterface(Protocol):
    """
    What the offline runner and the plant node use of a plant.

    Attributes
    ----------
    config : PlantConfig
        The plant definition (``kind``, options, effects, truth, constants, ``dt``).
    k : int
        Index of the current step (0 after construction).
    t : float
        ``step_time(k, dt)``.
    true_state : numpy.ndarray, shape (4,)
        ``[omega_r, omega_l, tau_r, tau_l]`` at ``t_k`` (a copy).

    """

    config: Any
    k: int
    t: float
    true_state: np.ndarray

    def true_params(self) -> np.ndarray:
        """Return the true ``[k_f, k_bw_r, k_bw_l]`` at ``t_k``."""

    def measure(self) -> np.ndarray:
        """Return ``y_k`` (shape (4,)); the same array for repeated calls within a step."""

    def step(self, u: Any) -> np.ndarray:
        """Integrate ``[t_k, t_k+1]`` with ``u = [u_r, u_l]`` V held; return ``x(t_k+1)``."""

    def wheel_angles(self) -> np.ndarray:
        """Return the true wheel angles ``[phi_r, phi_l]`` in rad at ``t_k``."""

    def true_pose(self) -> np.ndarray:
        """Return the true body pose ``[x, y, yaw]`` (m, m, rad) at ``t_k``."""

    def true_twist(self) -> np.ndarray:
        """Return the true body twist ``[forward speed, yaw rate]`` (m/s, rad/s) at ``t_k``."""

    def slip(self) -> np.ndarray:
        """Return each wheel's slip speed ``r omega - v_contact`` in m/s at ``t_k``."""

    def counters(self) -> Dict[str, int]:
        """Return the plant's counters for the run record (integrator, effects, slip)."""
