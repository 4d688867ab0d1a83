"""
Parameter adapters: the paper's eq. 1.23 and the interface other adapters implement.

An adapter turns, at every step ``k``, the current estimates ``theta = [k_f, k_bw_r, k_bw_l]``
and what the controller knows at ``t_k`` (the observer's prediction ``x_hat_k`` made before it
saw ``y_k``, the measurement ``y_k``, the previous command and measurement) into new estimates,
projected onto documented physical bounds so that no estimate is ever non-positive or
non-finite. Every projection is reported (``at_lower``/``at_upper``), never silent.
"""

from dataclasses import dataclass, field
from typing import Mapping, Optional, Protocol, Tuple

from alqg_ros.core.errors import ParameterError
from alqg_ros.core.model import N_PARAMS, PARAM_NAMES
from alqg_ros.core.validation import as_array
import numpy as np


#: Ways in which the two wheel-rate errors drive the shared friction estimate (eq. 1.23).
FRICTION_ERRORS = ('mean', 'sum', 'right', 'left')


@dataclass(frozen=True, eq=False)
class ParameterBounds:
    """
    Physical bounds of the estimates, inclusive.

    The defaults keep every estimate strictly positive and within about two orders of
    magnitude of the paper's nominal values (k_f = 0.0522 N m s/rad, k_bw = 20 pi rad/s):
    ``k_f`` in [1e-4, 5], ``k_bw`` in [0.1, 2000] rad/s (0.016 Hz to 320 Hz motor bandwidth).

    Attributes
    ----------
    lower : numpy.ndarray, shape (3,)
        Lower bounds, > 0.
    upper : numpy.ndarray, shape (3,)
        Upper bounds, > lower.

    """

    lower: np.ndarray = field(default_factory=lambda: np.array([1e-4, 0.1, 0.1]))
    upper: np.ndarray = field(default_factory=lambda: np.array([5.0, 2000.0, 2000.0]))

    def __post_init__(self) -> None:
        """Check that the bounds are positive, finite and ordered."""
        lower = as_array(self.lower, 'bounds.lower', (N_PARAMS,))
        upper = as_array(self.upper, 'bounds.upper', (N_PARAMS,))
        if np.any(lower <= 0.0) or np.any(upper <= lower):
            raise ParameterError(
                f'bounds must satisfy 0 < lower < upper for {PARAM_NAMES}, '
                f'got lower={lower.tolist()}, upper={upper.tolist()}')
        object.__setattr__(self, 'lower', lower)
        object.__setattr__(self, 'upper', upper)

    def project(self, theta: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Project ``theta`` onto the bounds.

        Parameters
        ----------
        theta : numpy.ndarray, shape (3,)
            Unprojected estimates (may be non-finite after a wild update).

        Returns
        -------
        theta : numpy.ndarray, shape (3,)
            Projected estimates (a NaN entry goes to the lower bound and is flagged).
        at_lower, at_upper : numpy.ndarray of bool, shape (3,)
            Which entries were put on a bound.

        """
        at_lower = ~(theta > self.lower)  # also True for NaN
        at_upper = theta > self.upper
        projected = np.where(at_lower, self.lower, np.where(at_upper, self.upper, theta))
        return projected, at_lower, at_upper


@dataclass(frozen=True, eq=False)
class AdapterConfig:
    """
    Configuration of the parameter adapter.

    Attributes
    ----------
    kind : str
        ``'none'`` (fixed model), ``'paper'`` (eq. 1.23), ``'rls'`` (recursive least squares,
        :mod:`alqg_ros.core.rls_adapter`) or ``'oracle'`` (the truth,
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
        Options of other adapter kinds; for ``'rls'`` the fields of
        :class:`alqg_ros.core.rls_adapter.RlsOptions`, checked here.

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
        if self.kind == 'rls':
            from alqg_ros.core.rls_adapter import RlsOptions
            RlsOptions.from_mapping(self.options)


@dataclass(frozen=True, eq=False)
class AdapterInput:
    """
    What an adapter may use at step ``k``.

    Attributes
    ----------
    k : int
        Step index.
    dt : float
        Control period in seconds.
    theta : numpy.ndarray, shape (3,)
        Current estimates (used for the command of step ``k - 1``).
    x_hat : numpy.ndarray, shape (4,)
        Observer prediction at ``t_k``, made before ``y_k`` was seen.
    y : numpy.ndarray, shape (4,)
        Measurement at ``t_k``.
    u_prev : numpy.ndarray, shape (2,)
        Command held over ``[t_k-1, t_k]`` (zeros at ``k = 0``).
    y_prev : numpy.ndarray or None
        Measurement at ``t_k-1`` (None at ``k = 0``).
    theta_true : numpy.ndarray or None
        True parameters, when the caller knows them (oracle baseline only).

    """

    k: int
    dt: float
    theta: np.ndarray
    x_hat: np.ndarray
    y: np.ndarray
    u_prev: np.ndarray
    y_prev: Optional[np.ndarray] = None
    theta_true: Optional[np.ndarray] = None


@dataclass(frozen=True, eq=False)
class AdapterOutput:
    """
    New estimates and which of them sit on a bound.

    Attributes
    ----------
    theta : numpy.ndarray, shape (3,)
        New estimates, within the bounds.
    at_lower, at_upper : numpy.ndarray of bool, shape (3,)
        Entries that were projected onto a bound at this step.

    """

    theta: np.ndarray
    at_lower: np.ndarray
    at_upper: np.ndarray


class Adapter(Protocol):
    """Interface of a parameter adapter."""

    name: str

    def reset(self, theta0: np.ndarray) -> None:
        """Forget the past; start again from the estimates ``theta0``."""

    def update(self, data: AdapterInput) -> AdapterOutput:
        """Return the estimates to use at step ``data.k``."""


class NoAdapter:
    """The fixed model: estimates never change (the paper's non-adaptive experiments)."""

    name = 'none'

    def __init__(self, config: AdapterConfig) -> None:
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

    def __init__(self, config: AdapterConfig) -> None:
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


#: Adapter kinds by name. Other modules may add to it before a controller is built.
ADAPTER_KINDS = {
    'none': NoAdapter,
    'paper': PaperAdapter,
}

#: Kinds defined in other core modules, registered on first use (they import this module).
_LAZY_KINDS = {
    'rls': ('alqg_ros.core.rls_adapter', 'RlsAdapter'),
    'oracle': ('alqg_ros.core.oracle', 'OracleAdapter'),
}


def _register_lazy_kinds() -> None:
    """Import the adapters of :data:`_LAZY_KINDS` into :data:`ADAPTER_KINDS`."""
    import importlib
    for kind, (module, name) in _LAZY_KINDS.items():
        if kind not in ADAPTER_KINDS:
            ADAPTER_KINDS[kind] = getattr(importlib.import_module(module), name)


def adapter_kinds() -> Tuple[str, ...]:
    """
    Return the names of every adapter kind, sorted.

    Returns
    -------
    tuple of str
        The kinds :func:`make_adapter` accepts.

    """
    _register_lazy_kinds()
    return tuple(sorted(ADAPTER_KINDS))


def make_adapter(config: AdapterConfig, constants: Optional[object] = None) -> Adapter:
    """
    Build the adapter that ``config.kind`` names.

    Parameters
    ----------
    config : AdapterConfig
        The configuration.
    constants : RobotConstants, optional
        Robot constants, passed to adapters whose regressors need them (``'rls'``);
        default: the paper's robot.

    Returns
    -------
    Adapter
        A fresh adapter.

    Raises
    ------
    ParameterError
        If the kind is unknown.

    """
    _register_lazy_kinds()
    try:
        factory = ADAPTER_KINDS[config.kind]
    except KeyError:
        raise ParameterError(f'adapter.kind must be one of {sorted(ADAPTER_KINDS)}, '
                             f'got {config.kind!r}') from None
    if getattr(factory, 'needs_constants', False):
        return factory(config, constants)
    return factory(config)
