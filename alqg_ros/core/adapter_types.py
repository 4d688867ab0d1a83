"""
The types every parameter adapter shares: bounds, the per-step input and output, the interface.

A small module of its own so that the adapter kinds (:mod:`alqg_ros.core.rls_adapter`,
:mod:`alqg_ros.core.noise_aware_adapter`, :mod:`alqg_ros.core.supervised_adapter`,
:mod:`alqg_ros.core.oracle`) and the registry that builds them (:mod:`alqg_ros.core.adapters`)
import it and not each other.
"""

from dataclasses import dataclass, field, fields
from typing import ClassVar, Mapping, Optional, Protocol, Tuple, Type, TypeVar

from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import N_PARAMS, PARAM_NAMES
from alqg_ros.core.validation import as_array
import numpy as np


_Options = TypeVar('_Options', bound='OptionsFromMapping')


class OptionsFromMapping:
    """
    Mixin of an adapter kind's frozen options dataclass: build it from YAML or ROS parameters.

    A subclass names its kind in ``KIND`` (used in the error messages).
    """

    KIND: ClassVar[str] = 'adapter'

    @classmethod
    def from_mapping(cls: Type[_Options], options: Mapping[str, object]) -> _Options:
        """
        Build the options from a mapping (YAML or ROS parameters), refusing unknown keys.

        Parameters
        ----------
        options : mapping
            Keys among the attribute names (an instance of the class is returned as it is).

        Returns
        -------
        OptionsFromMapping
            The checked options, an instance of the class it is called on.

        Raises
        ------
        InputTypeError
            If ``options`` is not a mapping.
        ParameterError
            If a key is unknown or a value out of range.

        """
        if isinstance(options, cls):
            return options
        if not isinstance(options, Mapping):
            raise InputTypeError(
                f'{cls.KIND} options must be a mapping, got {type(options).__name__}')
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ParameterError(f'unknown {cls.KIND} option(s) {unknown}; expected some of '
                                 f'{sorted(known)}')
        return cls(**dict(options))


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


class AdapterSettings(Protocol):
    """What an adapter kind reads of its configuration (an ``AdapterConfig``)."""

    kind: str
    gamma: Tuple[float, float, float]
    bounds: ParameterBounds
    friction_error: str
    options: Mapping[str, object]


def unchanged(theta: np.ndarray) -> AdapterOutput:
    """
    Return ``theta`` as an output with no bound flags (a step that changes nothing).

    Parameters
    ----------
    theta : numpy.ndarray, shape (3,)
        The estimates to keep.

    Returns
    -------
    AdapterOutput
        A float64 copy of ``theta``, every flag False.

    """
    flags = np.zeros(N_PARAMS, dtype=bool)
    return AdapterOutput(theta=np.array(theta, dtype=np.float64), at_lower=flags,
                         at_upper=flags.copy())
