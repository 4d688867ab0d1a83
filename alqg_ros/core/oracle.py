"""
The oracle baseline (adapter 'oracle'): the LQG given the true parameters at every step.

It bounds what any adapter can reach with this controller: the same observer, LQR, feedforward
and Riccati updates, but ``theta_k = theta_true(t_k)``, time-varying truth included. Offline the
runner passes ``plant.true_params()``; in the ROS graph the controller node takes it from
``/alqg/ground_truth/params`` (published by the plant with the same stamp as ``y_k``).

The truth is used verbatim, not projected onto the adapter bounds (a baseline must not be
altered); the bound flags are therefore always False. A truth of zero (the trough of the
paper's sine with amplitude 1) is a valid model: ``A(theta)`` stays stabilisable through
``B``.
"""

from alqg_ros.core.adapter_types import AdapterInput, AdapterOutput, AdapterSettings
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.model import check_theta, N_PARAMS
import numpy as np


class OracleAdapter:
    """
    Return the true parameters at every step.

    Parameters
    ----------
    config : AdapterSettings
        Unused but for its kind (kept for the common factory signature).

    """

    name = 'oracle'

    def __init__(self, config: AdapterSettings) -> None:
        self._config = config

    def reset(self, theta0: np.ndarray) -> None:
        """Nothing to forget."""

    def update(self, data: AdapterInput) -> AdapterOutput:
        """
        Return ``data.theta_true``.

        Parameters
        ----------
        data : AdapterInput
            Must carry ``theta_true``.

        Returns
        -------
        AdapterOutput
            The truth, no bound flags.

        Raises
        ------
        ParameterError
            If ``theta_true`` is None (the caller must pass the truth to use the oracle).

        """
        if data.theta_true is None:
            raise ParameterError(
                "adapter kind 'oracle' needs theta_true at every step (offline: "
                'plant.true_params(); ROS: /alqg/ground_truth/params), got None')
        theta = check_theta(data.theta_true, 'theta_true').copy()
        flags = np.zeros(N_PARAMS, dtype=bool)
        return AdapterOutput(theta=theta, at_lower=flags, at_upper=flags.copy())
