"""
The fixed model (adapter 'none') and the paper's adapter of eq. 1.23 (adapter 'paper').

Both take, at every step ``k``, the current estimates ``theta = [k_f, k_bw_r, k_bw_l]`` and what
the controller knows at ``t_k`` (:class:`~alqg_ros.core.adapter_types.AdapterInput`), and
return new estimates projected onto the physical bounds; every projection is reported
(``at_lower``/``at_upper``), never silent.
"""

from alqg_ros.core.adapter_types import AdapterInput, AdapterOutput, AdapterSettings
from alqg_ros.core.model import N_PARAMS
import numpy as np


class NoAdapter:
    """The fixed model: estimates never change (the paper's non-adaptive experiments)."""

    name = 'none'

    def __init__(self, config: AdapterSettings) -> None:
        self._config = config

    def reset(self, theta0: np.ndarray) -> None:
        """Nothing to forget."""

    def update(self, data: AdapterInput) -> AdapterOutput:
        """
        Return the current estimates unchanged.

        Parameters
        ----------
        data : AdapterInput
            Ignored but for ``theta``.

        Returns
        -------
        AdapterOutput
            ``data.theta`` with no bound flags.

        """
        flags = np.zeros(N_PARAMS, dtype=bool)
        return AdapterOutput(theta=data.theta.copy(), at_lower=flags, at_upper=flags.copy())


class PaperAdapter:
    """
    The adapter of eq. 1.23: ``k_p(n+1) = gamma_p (x_hat_p - y_p) k_p(n) + k_p(n)``.

    ``x_hat_p - y_p`` is the error of the state in whose equation the parameter appears: the
    wheel rates (eqs. 1.2-1.3) for ``k_f``, combined by ``config.friction_error`` because k_f
    is shared; the torque of the same wheel (eq. 1.8) for ``k_bw_r`` and ``k_bw_l``. The error
    is the observer's one-step prediction error (the estimate at ``t_k`` made before ``y_k``
    was seen), the only estimate-minus-measurement difference that carries new information.
    The update is multiplicative, as in the paper, then projected onto the bounds.
    """

    name = 'paper'

    def __init__(self, config: AdapterSettings) -> None:
        self._config = config
        self._gamma = np.asarray(config.gamma)

    def reset(self, theta0: np.ndarray) -> None:
        """Nothing to forget: eq. 1.23 has no memory beyond ``theta``."""

    def update(self, data: AdapterInput) -> AdapterOutput:
        """
        Apply eq. 1.23 once and project onto the bounds.

        Parameters
        ----------
        data : AdapterInput
            Uses ``theta``, ``x_hat`` and ``y``.

        Returns
        -------
        AdapterOutput
            The new estimates and bound flags.

        """
        error = (data.x_hat - data.y).tolist()
        combine = self._config.friction_error
        if combine == 'mean':
            rate_error = 0.5 * (error[0] + error[1])
        elif combine == 'sum':
            rate_error = error[0] + error[1]
        else:
            rate_error = error[0] if combine == 'right' else error[1]
        drive = np.array([rate_error, error[2], error[3]])
        raw = data.theta + self._gamma * drive * data.theta
        theta, at_lower, at_upper = self._config.bounds.project(raw)
        return AdapterOutput(theta=theta, at_lower=at_lower, at_upper=at_upper)
