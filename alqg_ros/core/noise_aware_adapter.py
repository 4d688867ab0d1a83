"""
Noise-aware least squares (adapter 'noise_aware'): filtered, bias-compensated, two memories.

The regressions are the model's own equations of :mod:`alqg_ros.core.regressors`
(``z = phi theta_p`` per parameter over one period). Their regressors are noisy measurements,
which hurts the plain RLS of :mod:`alqg_ros.core.rls_adapter` in two ways (docs/adapters.md):
the differences ``(tau_k - tau_k-1) / dt`` amplify the sensor noise by ``sqrt(2) / dt`` (the
equation error is 1,000 times the torque noise at 1 ms), and the noise in ``phi`` biases a
least-squares estimate towards zero (errors in variables). This adapter answers each:

- **state-variable filter**: both sides of every regression are passed through the same
  first-order low-pass ``s_f,k = c s_f,k-1 + (1 - c) s_k`` with ``c = exp(-a dt)``, a linear
  time-invariant filter, so ``z_f = phi_f theta_p`` holds exactly for a constant parameter
  (both filters start at zero). The filtered difference ``z_f`` carries the differenced noise
  with variance ``2 sigma^2 (1 - c)^2 / ((1 + c) dt^2)`` instead of ``2 sigma^2 / dt^2``, and
  its noise stays uncorrelated with that of ``phi_f`` (the cross term telescopes to zero);
- **bias compensation** (errors in variables; Soderstrom, Automatica 2007, section 5): the
  noise variance of the filtered regressor, ``sigma^2 (1 - c) / 2`` per row with ``sigma^2``
  the sensor variance the Kalman filter models (eq. 1.22), is taken out of the information:
  ``theta = (sum z_f phi_f + R_0 theta_0) / (sum phi_f^2 - n sigma_f^2 + R_0)``, sums and
  count ``n`` discounted by the forgetting;
- **two memories, chosen by the innovation**: per parameter a fast estimator (wide filter,
  short memory: follows variation) and a slow one (narrow filter, long memory: averages
  noise) run side by side, and the estimate used is the one whose a-priori residual (the
  innovation ``z - phi theta_k-1`` on a common middle-band filtered regression, before the
  step's update) has the smaller exponentially weighted power over ``selection_window``
  steps: the forgetting adapts to what the measured innovation says;
- **dead zone sized from the modelled noise**: a parameter's step (update and forgetting) is
  skipped while its filtered regressor is below ``dead_zone_sigmas`` standard deviations of
  the regressor noise that the Kalman filter's ``W`` implies, so a robot at rest neither
  drifts nor forgets;
- projection onto the bounds and a floor on the information (covariance bound), as RLS.
"""

from dataclasses import dataclass, fields
import math
from typing import List, Optional, Sequence, Tuple

from alqg_ros.core.adapter_types import (AdapterInput, AdapterOutput, AdapterSettings,
                                         OptionsFromMapping, unchanged)
from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import DEFAULT_CONSTANTS, N_PARAMS, N_STATES, RobotConstants
from alqg_ros.core.regressors import trapezoid_rows
from alqg_ros.core.validation import as_array
import numpy as np


#: Sensor variances of eq. 1.22 (the Kalman filter's W), the default noise model.
PAPER_SENSOR_VARIANCE = (2e-4, 2e-4, 1e-4, 1e-4)


def _number(value: object, name: str, low: float, high: float, closed_high: bool) -> float:
    """Return ``value`` as a float in ``(low, high]`` or ``(low, high)`` (errors otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputTypeError(f'noise_aware {name} must be a number, got {type(value).__name__}')
    value = float(value)
    inside = low < value <= high if closed_high else low < value < high
    if not (math.isfinite(value) and inside):
        bracket = ']' if closed_high else ')'
        raise ParameterError(f'noise_aware {name} must be in ({low:g}, {high:g}{bracket}, '
                             f'got {value!r}')
    return value


def _pair(value: object, name: str, low: float, high: float,
          closed_high: bool) -> Tuple[float, float]:
    """Return ``(fast, slow)`` as two floats in the range, checked one by one."""
    array = as_array(value, f'noise_aware {name}', (2,))
    return tuple(_number(float(v), name, low, high, closed_high) for v in array)


@dataclass(frozen=True)
class NoiseAwareOptions(OptionsFromMapping):
    """
    Tuning of :class:`NoiseAwareAdapter` (``AdapterConfig.options`` for ``'noise_aware'``).

    Attributes
    ----------
    filter_bandwidth : tuple of float, shape (2,)
        Bandwidth ``a`` of the state-variable filter of the fast and of the slow estimator,
        rad/s, in ``(0, 1e5)``. Default ``(1000, 30)``: the fast one nearly unfiltered (its lag
        1 ms), the slow one with a lag of 33 ms, which divides the differenced-noise variance
        by about 2,000.
    forgetting : tuple of float, shape (2,)
        Forgetting factors of the fast and slow estimators in ``(0, 1]``. Default
        ``(0.85, 0.998)``: memories of about 7 steps (as the RLS default, which follows the
        paper's 2 Hz variation) and 500 steps.
    selection_bandwidth : float
        Bandwidth of the common filter on which the two innovations are compared, rad/s.
        Default 150 (between the two).
    selection_window : float
        Memory of the innovation powers, steps (> 1). Default 50.
    initial_std : tuple of float, shape (3,)
        Prior standard deviation of ``[k_f, k_bw_r, k_bw_l]`` around ``theta0``.
    max_std : tuple of float, shape (3,)
        Covariance bound ``P <= max_std^2`` (information floor). Default: ``initial_std``.
    dead_zone_sigmas : float
        Dead zone in standard deviations of the filtered regressor noise implied by the
        modelled sensor noise, >= 0. Default 3.
    sensor_variance : tuple of float, shape (4,)
        Sensor variances the noise model assumes (the diagonal of the Kalman filter's W);
        default eq. 1.22. The controller passes its own ``w`` when it builds the adapter.

    """

    KIND = 'noise_aware'  # in the messages of from_mapping

    filter_bandwidth: Tuple[float, float] = (1000.0, 30.0)
    forgetting: Tuple[float, float] = (0.85, 0.998)
    selection_bandwidth: float = 150.0
    selection_window: float = 50.0
    initial_std: Tuple[float, float, float] = (0.5, 100.0, 100.0)
    max_std: Optional[Tuple[float, float, float]] = None
    dead_zone_sigmas: float = 3.0
    sensor_variance: Tuple[float, float, float, float] = PAPER_SENSOR_VARIANCE

    def __post_init__(self) -> None:
        """Check every option; raise ParameterError naming the range."""
        object.__setattr__(self, 'filter_bandwidth',
                           _pair(self.filter_bandwidth, 'filter_bandwidth', 0.0, 1e5, False))
        object.__setattr__(self, 'forgetting',
                           _pair(self.forgetting, 'forgetting', 0.0, 1.0, True))
        object.__setattr__(self, 'selection_bandwidth', _number(
            self.selection_bandwidth, 'selection_bandwidth', 0.0, 1e5, False))
        object.__setattr__(self, 'selection_window', _number(
            self.selection_window, 'selection_window', 1.0, 1e9, True))
        initial = as_array(self.initial_std, 'noise_aware initial_std', (N_PARAMS,))
        if np.any(initial <= 0.0):
            raise ParameterError(f'noise_aware initial_std must be > 0, got {initial.tolist()}')
        maximum = initial if self.max_std is None else as_array(
            self.max_std, 'noise_aware max_std', (N_PARAMS,))
        if np.any(maximum < initial):
            raise ParameterError(f'noise_aware max_std must be >= initial_std in every entry, '
                                 f'got {maximum.tolist()} and {initial.tolist()}')
        object.__setattr__(self, 'initial_std', tuple(float(v) for v in initial))
        object.__setattr__(self, 'max_std', tuple(float(v) for v in maximum))
        sigmas = self.dead_zone_sigmas
        if isinstance(sigmas, bool) or not isinstance(sigmas, (int, float)) or not (
                math.isfinite(sigmas) and sigmas >= 0.0):
            raise ParameterError(f'noise_aware dead_zone_sigmas must be a number >= 0, '
                                 f'got {sigmas!r}')
        object.__setattr__(self, 'dead_zone_sigmas', float(sigmas))
        variance = as_array(self.sensor_variance, 'noise_aware sensor_variance', (N_STATES,))
        if np.any(variance <= 0.0):
            raise ParameterError(f'noise_aware sensor_variance must be > 0, '
                                 f'got {variance.tolist()}')
        object.__setattr__(self, 'sensor_variance', tuple(float(v) for v in variance))


class _Filter:
    """The first-order low-pass of every regression row at one bandwidth."""

    def __init__(self, bandwidth: float, dt: float) -> None:
        self.c = math.exp(-bandwidth * dt)
        self.dt = dt
        self.z: List[List[float]] = [[0.0, 0.0], [0.0], [0.0]]
        self.phi: List[List[float]] = [[0.0, 0.0], [0.0], [0.0]]

    def push(self, rows) -> None:
        """Filter one step of the three regressions ``(z, phi)`` in place."""
        c = self.c
        g = 1.0 - c
        for p, (z, phi) in enumerate(rows):
            zf, pf = self.z[p], self.phi[p]
            for i in range(len(z)):
                zf[i] = c * zf[i] + g * z[i]
                pf[i] = c * pf[i] + g * phi[i]


class NoiseAwareAdapter:
    """
    Filtered, bias-compensated least squares with a fast and a slow memory per parameter.

    Parameters
    ----------
    config : AdapterSettings
        An ``AdapterConfig``: ``bounds`` and ``options`` (:class:`NoiseAwareOptions`).
    constants : RobotConstants, optional
        Inertia matrix and ``k_g`` (default: the paper's robot); ``bandwidth_sign`` must be
        -1 (eq. 1.9).
    sensor_variance : sequence of float, shape (4,), optional
        The Kalman filter's sensor variances (diagonal of ``w``), replacing the option's.

    Attributes
    ----------
    updates, dead_zone_skips : numpy.ndarray of int, shape (3,)
        Steps at which each parameter was updated or skipped by the dead zone.
    slow_share : numpy.ndarray of int, shape (3,)
        Steps at which the slow memory's estimate was the one used.

    """

    name = 'noise_aware'

    def __init__(self, config: AdapterSettings, constants: Optional[RobotConstants] = None,
                 sensor_variance: Optional[Sequence[float]] = None) -> None:
        options = NoiseAwareOptions.from_mapping(config.options)
        if sensor_variance is not None:
            options = NoiseAwareOptions(**{**{f.name: getattr(options, f.name)
                                              for f in fields(options)},
                                           'sensor_variance': tuple(sensor_variance)})
        self.options = options
        self._config = config
        constants = DEFAULT_CONSTANTS if constants is None else constants
        if constants.bandwidth_sign != -1.0:
            raise ParameterError('the noise_aware regressors assume eq. 1.9 '
                                 f'(bandwidth_sign = -1), got {constants.bandwidth_sign!r}')
        self._d1 = float(constants.d1)
        self._d2 = float(constants.d2)
        self._k_g = float(constants.k_g)
        self._dt: Optional[float] = None
        self.updates = np.zeros(N_PARAMS, dtype=int)
        self.dead_zone_skips = np.zeros(N_PARAMS, dtype=int)
        self.slow_share = np.zeros(N_PARAMS, dtype=int)
        self._theta0 = None

    def reset(self, theta0: np.ndarray) -> None:
        """Forget the data: start again from ``theta0`` with the prior covariance."""
        self._theta0 = [float(v) for v in theta0]
        self._dt = None
        self.updates[:] = 0
        self.dead_zone_skips[:] = 0
        self.slow_share[:] = 0

    def _start(self, dt: float, theta: Sequence[float]) -> None:
        """Build the filters and sums for the period ``dt`` (on the first update)."""
        opts = self.options
        self._dt = dt
        if self._theta0 is None:
            self._theta0 = [float(v) for v in theta]
        self._filters = [_Filter(a, dt) for a in opts.filter_bandwidth]
        self._selection = _Filter(opts.selection_bandwidth, dt)
        var_w, var_t = opts.sensor_variance[0], opts.sensor_variance[2]
        # Noise variance of the filtered regressor phi_f, per row: sigma^2 (1 - c) / 2.
        self._phi_noise = [[var_w * (1.0 - f.c) / 2.0, var_t * (1.0 - f.c) / 2.0]
                           for f in self._filters]
        # Prior information, relative to a unit equation-error weight per filtered row.
        self._prior = [[1.0 / s ** 2 for s in opts.initial_std] for _ in self._filters]
        self._info_floor = [1.0 / s ** 2 for s in opts.max_std]
        self._sum_pz = [[0.0] * N_PARAMS for _ in self._filters]
        self._sum_pp = [[0.0] * N_PARAMS for _ in self._filters]
        self._count = [[0.0] * N_PARAMS for _ in self._filters]
        self._estimate = [list(self._theta0) for _ in self._filters]
        self._power = [[0.0] * N_PARAMS for _ in self._filters]
        self._power_weight = 1.0 / opts.selection_window
        sel_c = self._selection.c
        self._dead_sq = [opts.dead_zone_sigmas ** 2 * 2.0 * var_w * (1.0 - sel_c) / 2.0,
                         opts.dead_zone_sigmas ** 2 * var_t * (1.0 - sel_c) / 2.0,
                         opts.dead_zone_sigmas ** 2 * var_t * (1.0 - sel_c) / 2.0]
        # Equation-error variance of the filtered rows (weights the prior against the data).
        self._eq_var = []
        for f in self._filters:
            diff = 2.0 * (1.0 - f.c) ** 2 / ((1.0 + f.c) * dt ** 2)
            self._eq_var.append([(self._d1 ** 2 + self._d2 ** 2) * var_w * diff
                                 + var_t * (1.0 - f.c) / 2.0, var_t * diff, var_t * diff])
        self._used = [0] * N_PARAMS

    def update(self, data: AdapterInput) -> AdapterOutput:
        """
        Run one step of both estimators per parameter and return the chosen estimates.

        Parameters
        ----------
        data : AdapterInput
            Uses ``theta`` (only at the first step), ``y``, ``y_prev``, ``u_prev``, ``dt``.

        Returns
        -------
        AdapterOutput
            The estimates of the memory with the smaller innovation, projected.

        """
        if self._dt != data.dt:
            self._start(data.dt, data.theta)
        if data.y_prev is None:
            return unchanged(data.theta)
        rows = trapezoid_rows(data.y_prev.tolist(), data.y.tolist(), data.u_prev.tolist(),
                              data.dt, self._d1, self._d2, self._k_g)
        if not all(math.isfinite(v) for z, phi in rows for v in z + phi):
            return unchanged(data.theta)
        selection = self._selection
        selection.push(rows)
        for f in self._filters:
            f.push(rows)
        weight = self._power_weight
        chosen = [0.0] * N_PARAMS
        for p in range(N_PARAMS):
            sel_phi = selection.phi[p]
            sel_z = selection.z[p]
            if sum(v * v for v in sel_phi) < self._dead_sq[p]:
                self.dead_zone_skips[p] += 1
                chosen[p] = self._estimate[self._used[p]][p]
                continue
            self.updates[p] += 1
            kind = 0 if p == 0 else 1
            for e, f in enumerate(self._filters):
                estimate = self._estimate[e][p]
                innovation = sum((zi - fi * estimate) ** 2 for zi, fi in zip(sel_z, sel_phi))
                self._power[e][p] += weight * (innovation - self._power[e][p])
                lam = self.options.forgetting[e]
                phi_f, z_f = f.phi[p], f.z[p]
                self._sum_pz[e][p] = lam * self._sum_pz[e][p] + sum(
                    a * b for a, b in zip(phi_f, z_f))
                self._sum_pp[e][p] = lam * self._sum_pp[e][p] + sum(a * a for a in phi_f)
                self._count[e][p] = lam * self._count[e][p] + len(phi_f)
                self._prior[e][p] *= lam
                eq_var = self._eq_var[e][p]
                info = (self._sum_pp[e][p] - self._count[e][p] * self._phi_noise[e][kind]
                        + eq_var * self._prior[e][p])
                info = max(info, 0.5 * (self._sum_pp[e][p] + eq_var * self._prior[e][p]),
                           eq_var * self._info_floor[p])
                new = (self._sum_pz[e][p] + eq_var * self._prior[e][p] * self._theta0[p]) / info
                if math.isfinite(new):
                    self._estimate[e][p] = new
            used = 1 if self._power[1][p] <= self._power[0][p] else 0
            self._used[p] = used
            self.slow_share[p] += used
            chosen[p] = self._estimate[used][p]
        projected, at_lower, at_upper = self._config.bounds.project(np.array(chosen))
        return AdapterOutput(theta=projected, at_lower=at_lower, at_upper=at_upper)
