"""
Parameter adapters: the configuration, the registry of kinds and the factory.

An adapter turns, at every step ``k``, the current estimates ``theta = [k_f, k_bw_r, k_bw_l]``
and what the controller knows at ``t_k`` (the observer's prediction ``x_hat_k`` made before it
saw ``y_k``, the measurement ``y_k``, the previous command and measurement) into new estimates,
projected onto documented physical bounds so that no estimate is ever non-positive or
non-finite. Every projection is reported (``at_lower``/``at_upper``), never silent.

The kinds live in modules of their own (the shared types in
:mod:`alqg_ros.core.adapter_types`, which they import; this module imports them, never the
other way round): ``none`` and ``paper`` (eq. 1.23, :mod:`alqg_ros.core.basic_adapters`),
``rls``, ``noise_aware``, ``supervised`` (a wrapper around any other kind), ``joint_ekf`` and
``oracle``.
"""

from dataclasses import dataclass, field
from typing import Callable, Dict, Mapping, Optional, Tuple

from alqg_ros.core.adapter_types import (Adapter, AdapterInput, AdapterOutput,  # noqa: F401
                                         FRICTION_ERRORS, ParameterBounds, unchanged)
from alqg_ros.core.basic_adapters import NoAdapter, PaperAdapter
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.joint_ekf_adapter import JointEkfAdapter, JointEkfOptions
from alqg_ros.core.model import N_PARAMS
from alqg_ros.core.noise_aware_adapter import NoiseAwareAdapter, NoiseAwareOptions
from alqg_ros.core.oracle import OracleAdapter
from alqg_ros.core.rls_adapter import RlsAdapter, RlsOptions
from alqg_ros.core.supervised_adapter import SupervisedAdapter, SupervisorOptions
from alqg_ros.core.validation import as_array
import numpy as np


#: Options class of each kind that takes options (``AdapterConfig.options`` is checked with
#: its ``from_mapping``); other kinds ignore the options.
OPTION_TYPES = {
    'rls': RlsOptions,
    'noise_aware': NoiseAwareOptions,
    'supervised': SupervisorOptions,
    'joint_ekf': JointEkfOptions,
}


@dataclass(frozen=True, eq=False)
class AdapterConfig:
    """
    Configuration of the parameter adapter.

    Attributes
    ----------
    kind : str
        ``'none'`` (fixed model), ``'paper'`` (eq. 1.23), ``'rls'`` (recursive least squares,
        :mod:`alqg_ros.core.rls_adapter`), ``'noise_aware'`` (filtered, bias-compensated least
        squares with a memory chosen by the innovation,
        :mod:`alqg_ros.core.noise_aware_adapter`), ``'supervised'`` (another kind whose
        updates reach the design only when they predict the recent measurements better,
        :mod:`alqg_ros.core.supervised_adapter`), ``'joint_ekf'`` (extended Kalman filter on
        ``[x, theta]``, :mod:`alqg_ros.core.joint_ekf_adapter`) or ``'oracle'`` (the truth,
        :mod:`alqg_ros.core.oracle`); see :func:`make_adapter`.
    gamma : tuple of float
        Proportional error coefficients ``gamma_p`` of eq. 1.23 for ``k_f, k_bw_r, k_bw_l``
        (the paper: 0.01 each).
    bounds : ParameterBounds
        Physical bounds onto which every update is projected.
    friction_error : str
        How the shared ``k_f`` combines the two wheel-rate errors: ``'mean'`` (default; the
        paper says only that k_f is shared), ``'sum'``, ``'right'`` or ``'left'``.
    options : mapping
        Options of other adapter kinds, checked here: the fields of the kind's options class
        (:data:`OPTION_TYPES`, for example :class:`alqg_ros.core.rls_adapter.RlsOptions`).

    """

    kind: str = 'paper'
    gamma: Tuple[float, float, float] = (0.01, 0.01, 0.01)
    bounds: ParameterBounds = field(default_factory=ParameterBounds)
    friction_error: str = 'mean'
    options: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check the gains and the friction-error choice."""
        gamma = as_array(self.gamma, 'adapter.gamma', (N_PARAMS,))
        if np.any(gamma < 0.0):
            raise ParameterError(f'adapter.gamma must be >= 0, got {gamma.tolist()}')
        object.__setattr__(self, 'gamma', tuple(float(g) for g in gamma))
        if self.friction_error not in FRICTION_ERRORS:
            raise ParameterError(f'adapter.friction_error must be one of {FRICTION_ERRORS}, '
                                 f'got {self.friction_error!r}')
        options_type = OPTION_TYPES.get(self.kind)
        if options_type is not None:
            options_type.from_mapping(self.options)


def _supervised(config: AdapterConfig, constants: Optional[object],
                sensor_variance: Optional[np.ndarray]) -> SupervisedAdapter:
    """Build the supervisor and the adapter kind it supervises (``options['inner']``)."""
    options = SupervisorOptions.from_mapping(config.options)
    inner = make_adapter(AdapterConfig(kind=options.inner, gamma=config.gamma,
                                       bounds=config.bounds,
                                       friction_error=config.friction_error,
                                       options=options.inner_options), constants,
                         sensor_variance)
    return SupervisedAdapter(config, inner, constants)


#: Adapter kinds by name: ``factory(config, constants, sensor_variance) -> Adapter``.
ADAPTER_KINDS: Dict[str, Callable[..., Adapter]] = {
    'none': lambda config, constants, variance: NoAdapter(config),
    'paper': lambda config, constants, variance: PaperAdapter(config),
    'rls': lambda config, constants, variance: RlsAdapter(config, constants),
    'noise_aware': NoiseAwareAdapter,
    'supervised': _supervised,
    'joint_ekf': JointEkfAdapter,
    'oracle': lambda config, constants, variance: OracleAdapter(config),
}


def adapter_kinds() -> Tuple[str, ...]:
    """
    Return the names of every adapter kind, sorted.

    Returns
    -------
    tuple of str
        The kinds :func:`make_adapter` accepts.

    """
    return tuple(sorted(ADAPTER_KINDS))


def make_adapter(config: AdapterConfig, constants: Optional[object] = None,
                 sensor_variance: Optional[np.ndarray] = None) -> Adapter:
    """
    Build the adapter that ``config.kind`` names.

    Parameters
    ----------
    config : AdapterConfig
        The configuration.
    constants : RobotConstants, optional
        Robot constants, passed to adapters whose regressors need them (``'rls'``,
        ``'noise_aware'``, ``'supervised'``, ``'joint_ekf'``); default: the paper's robot.
    sensor_variance : numpy.ndarray, shape (4,), optional
        The sensor variances the Kalman filter models (the diagonal of its ``w``), for the
        kinds whose noise model uses them (``'noise_aware'``, ``'joint_ekf'``); default
        eq. 1.22.

    Returns
    -------
    Adapter
        A fresh adapter.

    Raises
    ------
    ParameterError
        If the kind is unknown.

    """
    try:
        factory = ADAPTER_KINDS[config.kind]
    except KeyError:
        raise ParameterError(f'adapter.kind must be one of {sorted(ADAPTER_KINDS)}, '
                             f'got {config.kind!r}') from None
    if sensor_variance is not None:
        sensor_variance = as_array(sensor_variance, 'sensor_variance', (4,))
    return factory(config, constants, sensor_variance)
