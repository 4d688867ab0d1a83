"""
Recursive least squares with forgetting on regressors that follow the model (adapter 'rls').

The regressions ``z = phi theta_p`` are those of :mod:`alqg_ros.core.regressors` (trapezoidal
rule on eqs. 1.2-1.3 and 1.8 over one period). Because no two
parameters share an equation, the information matrix of the stacked 3-parameter least-squares
problem is diagonal, so three scalar RLS estimators are exactly the joint RLS.

Per parameter (information form, scalar; Ljung and Soderstrom 1983, ch. 2; Astrom and
Wittenmark, Adaptive Control, 2nd ed., sections 2.2 and 11.2):

``R_k = lambda R_k-1 + phi^T phi / s^2``,
``theta_k = theta_k-1 + phi^T (z - phi theta_k-1) / (s^2 R_k)``,

then three protections, each reported:

- dead zone on excitation: when ``|phi|`` is below ``dead_zone`` the step is skipped, neither
  updating nor forgetting (directional forgetting in one dimension: information is only
  discounted in a direction in which new information arrives), so a stopped robot neither
  drifts nor winds up its covariance;
- covariance upper bound: ``R >= 1 / max_std^2``, i.e. ``P <= max_std^2``;
- projection onto :class:`~alqg_ros.core.adapter_types.ParameterBounds` (for a scalar parameter the
  projection in the ``P`` metric is the clip), and a finite guard that skips an update whose
  result is not finite.

The trapezoidal rule is second-order accurate; for a held command its bias on ``k_bw`` is
about ``k_bw dt / 6`` relative (1 % at ``k_bw = 20 pi``, ``dt = 1 ms``) on a step response and
``-(k_bw dt)^2 / 12`` on a free decay. With white sensor noise the equation error and the
regressor noise are uncorrelated (difference and sum of the same two samples), so the only
noise bias is the errors-in-variables attenuation ``var(noise of phi) / E[phi^2]``
(docs/adapters.md gives the figures).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

from alqg_ros.core.adapter_types import (AdapterInput, AdapterOutput, AdapterSettings,
                                         OptionsFromMapping, unchanged)
from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import DEFAULT_CONSTANTS, N_PARAMS, RobotConstants
from alqg_ros.core.regressors import Row, trapezoid_rows
from alqg_ros.core.validation import as_array
import numpy as np


def _positive_triple(value: object, name: str, size: int) -> Tuple[float, ...]:
    """Return ``value`` as a tuple of ``size`` finite floats > 0 (ParameterError otherwise)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * size
    array = as_array(value, name, (size,))
    if np.any(array <= 0.0):
        raise ParameterError(f'{name} must be > 0 in every entry, got {array.tolist()}')
    return tuple(float(v) for v in array)


@dataclass(frozen=True)
class RlsOptions(OptionsFromMapping):
    """
    Tuning of :class:`RlsAdapter` (``AdapterConfig.options`` when ``kind`` is ``'rls'``).

    Attributes
    ----------
    forgetting : float
        Forgetting factor ``lambda`` in ``(0, 1]``. The memory is about ``1 / (1 - lambda)``
        steps; the default 0.85 (about 6 ms at 1 ms) keeps the lag of an estimate of the 2 Hz
        variation near ``2 pi 2 Hz 6 ms = 0.07`` rad, at the price of noisier estimates under
        sensor noise (docs/adapters.md).
    initial_std : tuple of float, shape (3,)
        Prior standard deviation of ``[k_f, k_bw_r, k_bw_l]`` around ``theta0``
        (``P_0 = initial_std^2``); a scalar applies to all three.
    max_std : tuple of float, shape (3,) or None
        Covariance upper bound ``P <= max_std^2`` (wind-up protection); None: ``initial_std``.
    noise_std : tuple of float, shape (2,)
        Standard deviation of the equation errors ``[wheel (N m), motor (N m / s)]``. The
        defaults are what the covariances of eq. 1.22 imply at 1 ms: ``d_1 sqrt(2 * 2e-4) /
        dt`` and ``sqrt(2 * 1e-4) / dt``. Only their ratio to the prior matters.
    dead_zone : tuple of float, shape (2,)
        Smallest regressor norm that updates: ``[wheel rates (rad/s), torque (N m)]``. The
        regressor noise that eq. 1.22 implies has standard deviations 0.01 rad/s per wheel
        and 0.007 N m; the defaults (0.05 rad/s, 0.015 N m) are about 3.5 and 2 of them (a
        larger torque dead zone freezes ``k_bw`` while the friction torque is small, see
        docs/adapters.md).

    """

    KIND = 'rls'  # in the messages of from_mapping

    forgetting: float = 0.85
    initial_std: Tuple[float, float, float] = (0.5, 100.0, 100.0)
    max_std: Optional[Tuple[float, float, float]] = None
    noise_std: Tuple[float, float] = (0.05, 14.0)
    dead_zone: Tuple[float, float] = (0.05, 0.015)

    def __post_init__(self) -> None:
        """Check every option; raise ParameterError with the expected range."""
        forgetting = self.forgetting
        if isinstance(forgetting, bool) or not isinstance(forgetting, (int, float)):
            raise InputTypeError(f'rls forgetting must be a number in (0, 1], '
                                 f'got {type(forgetting).__name__}')
        if not (math.isfinite(forgetting) and 0.0 < forgetting <= 1.0):
            raise ParameterError(f'rls forgetting must be in (0, 1], got {forgetting!r}')
        object.__setattr__(self, 'forgetting', float(forgetting))
        initial = _positive_triple(self.initial_std, 'rls initial_std', N_PARAMS)
        object.__setattr__(self, 'initial_std', initial)
        maximum = initial if self.max_std is None else _positive_triple(
            self.max_std, 'rls max_std', N_PARAMS)
        if any(m < i for m, i in zip(maximum, initial)):
            raise ParameterError(f'rls max_std must be >= initial_std in every entry, '
                                 f'got max_std={list(maximum)}, initial_std={list(initial)}')
        object.__setattr__(self, 'max_std', maximum)
        object.__setattr__(self, 'noise_std', _positive_triple(self.noise_std,
                                                               'rls noise_std', 2))
        dead = as_array(self.dead_zone, 'rls dead_zone', (2,))
        if np.any(dead < 0.0):
            raise ParameterError(f'rls dead_zone must be >= 0, got {dead.tolist()}')
        object.__setattr__(self, 'dead_zone', tuple(float(v) for v in dead))


class RlsAdapter:
    """
    Three scalar RLS estimators with forgetting, dead zone, covariance bound and projection.

    Parameters
    ----------
    config : AdapterSettings
        An ``AdapterConfig``: ``bounds`` and ``options`` (see :class:`RlsOptions`) are used.
    constants : RobotConstants, optional
        Inertia matrix ``L`` and ``k_g`` (default: the paper's robot); ``bandwidth_sign``
        must be -1 (eq. 1.9).

    """

    name = 'rls'
    needs_constants = True

    def __init__(self, config: AdapterSettings,
                 constants: Optional[RobotConstants] = None) -> None:
        self._config = config
        self.options = RlsOptions.from_mapping(config.options)
        constants = DEFAULT_CONSTANTS if constants is None else constants
        if constants.bandwidth_sign != -1.0:
            raise ParameterError('the rls regressors assume eq. 1.9 (bandwidth_sign = -1), '
                                 f'got {constants.bandwidth_sign!r}')
        self._d1 = float(constants.d1)
        self._d2 = float(constants.d2)
        self._k_g = float(constants.k_g)
        opts = self.options
        self._info_floor = tuple(1.0 / m ** 2 for m in opts.max_std)
        self._noise_var = (opts.noise_std[0] ** 2, opts.noise_std[1] ** 2,
                           opts.noise_std[1] ** 2)
        self._dead_sq = (opts.dead_zone[0] ** 2, opts.dead_zone[1] ** 2, opts.dead_zone[1] ** 2)
        self._info = 1.0 / np.square(np.asarray(opts.initial_std))
        self.updates = np.zeros(N_PARAMS, dtype=int)
        self.dead_zone_skips = np.zeros(N_PARAMS, dtype=int)
        self.nonfinite_skips = 0

    @property
    def covariance(self) -> np.ndarray:
        """Return the current variances ``P`` of ``[k_f, k_bw_r, k_bw_l]`` (a copy)."""
        return 1.0 / self._info

    def reset(self, theta0: np.ndarray) -> None:
        """Forget the data: prior covariance ``initial_std^2`` and counters at zero."""
        self._info = 1.0 / np.square(np.asarray(self.options.initial_std))
        self.updates[:] = 0
        self.dead_zone_skips[:] = 0
        self.nonfinite_skips = 0

    def _rows(self, data: AdapterInput) -> Tuple[Row, Row, Row]:
        """Return ``(z, phi)`` of the three regressions as tuples of Python floats."""
        return trapezoid_rows(data.y_prev.tolist(), data.y.tolist(), data.u_prev.tolist(),
                              data.dt, self._d1, self._d2, self._k_g)

    def regressors(self, data: AdapterInput) -> Tuple[Tuple[np.ndarray, np.ndarray], ...]:
        """
        Return ``(z, phi)`` of the three regressions over ``[t_k-1, t_k]``.

        Parameters
        ----------
        data : AdapterInput
            Uses ``y_prev``, ``y``, ``u_prev`` and ``dt`` (``y_prev`` must not be None).

        Returns
        -------
        tuple of (z, phi)
            For ``k_f``: 2-vectors (one row per wheel); for ``k_bw_r``, ``k_bw_l``: 1-vectors.

        """
        return tuple((np.array(z), np.array(phi)) for z, phi in self._rows(data))

    def update(self, data: AdapterInput) -> AdapterOutput:
        """
        Run one RLS step per parameter and project onto the bounds.

        Parameters
        ----------
        data : AdapterInput
            Uses ``theta``, ``y``, ``y_prev``, ``u_prev`` and ``dt``; at ``k = 0`` (no
            ``y_prev``) the estimates are returned unchanged.

        Returns
        -------
        AdapterOutput
            The new estimates and bound flags.

        """
        if data.y_prev is None:
            return unchanged(data.theta)
        theta = [float(v) for v in data.theta]
        forgetting = self.options.forgetting
        info_all = self._info
        for p, (z, phi) in enumerate(self._rows(data)):
            phi_phi = sum(f * f for f in phi)
            if not (math.isfinite(phi_phi) and all(math.isfinite(v) for v in z)):
                self.nonfinite_skips += 1
                continue
            if phi_phi < self._dead_sq[p]:
                self.dead_zone_skips[p] += 1
                continue
            info = forgetting * info_all[p] + phi_phi / self._noise_var[p]
            info = max(info, self._info_floor[p])
            residual = sum(f * (zi - f * theta[p]) for f, zi in zip(phi, z))
            new = theta[p] + residual / (self._noise_var[p] * info)
            if not (math.isfinite(new) and math.isfinite(info)):
                self.nonfinite_skips += 1
                continue
            info_all[p] = info
            theta[p] = new
            self.updates[p] += 1
        theta = np.array(theta)
        projected, at_lower, at_upper = self._config.bounds.project(theta)
        return AdapterOutput(theta=projected, at_lower=at_lower, at_upper=at_upper)
