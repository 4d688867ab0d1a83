"""
The indirect adaptive LQG controller: one call per control step.

A step is two paths: the slow one (adapter update and gain design, :mod:`alqg_ros.core.design`)
and the fast one (:class:`ControlPath`: feedforward, control law and observer update on an
immutable :class:`~alqg_ros.core.design.ControllerDesign`). :class:`AdaptiveLqgController`
composes them per step as the paper does; :class:`alqg_ros.core.realtime_controller.
RealtimeController` runs the slow path beside the fast one.

Order of one step ``k`` (docs/architecture.md), identical offline and in the controller node:

1. the adapter (eq. 1.23 or another kind) updates ``theta`` from the observer's prediction
   ``x_hat_k`` (made before ``y_k`` was seen) and the measurement ``y_k``;
2. the model ``A(theta)`` is rebuilt and both gains recomputed from it, as the paper does at
   every step: the LQR gain (eq. 1.15, Riccati with Q, R of eqs. 1.17-1.18) and the Kalman gain
   (eq. 1.20, filter Riccati with eqs. 1.21-1.22), warm-started from the previous step;
3. the feedforward (eqs. 1.13-1.14) and the command ``u_k = K (x_hat_k - x_ref) + u_ref``
   (eq. 1.16);
4. the observer (eq. 1.19) is integrated over the period with ``u_k`` and ``y_k`` held.

Beyond the paper (issue 5; both off by default, so the paper's runs are unchanged to the bit):

- integral action (``integral_action=True``): the state is augmented with
  ``z = integral of (omega_measured - r) dt`` and the LQR of eq. 1.15 is solved for the
  augmented model ``[[A, 0], [C_1, 0]], [[B], [0]]`` with the cost ``blkdiag(Q,
  diag(integral_weight))`` and the same ``R``; ``u = K_x (x_hat - x_ref) + K_z z + u_ref``.
  The integrator runs on the measured wheel rates ``y_k`` (what sets the steady-state error of
  the real wheel), forward Euler over the period: ``z_k+1 = z_k + dt (y_k - r_k)``.
- voltage limit (``voltage_limit=V``): the motor driver's limit, ``|u_i| <= V``, configured
  explicitly and reported per step (``saturated``, ``u_unsaturated``), never silent. The
  observer and the regressors see the applied (limited) command. Anti-windup of the
  integrator: ``'clamp'`` (conditional integration: a wheel's integrator stops when its
  command is saturated and the error would drive it further into saturation) or
  ``'back_calculation'`` (``z' = e + K_z^-1 (u - u_unsat) / anti_windup_time``), or ``'none'``.

If a Riccati equation has no verifiable stabilising solution at the new estimates, the last good
model and gains are kept and the step is flagged (``riccati_failed``).

``design_delay = d`` (default 0) lets the gains designed at step ``k`` act from step ``k + d``
on (steps 1-2 of step ``k`` as above, steps 3-4 with the newest design of step ``k - d`` or
before), the offline model of a design that runs beside the control law.
"""

from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Tuple

from alqg_ros.core.adapters import AdapterConfig
from alqg_ros.core.controller_config import (ADAPTED_THETA0, ANTI_WINDUP,  # noqa: F401
                                             ControllerConfig, DEFAULT_INTEGRAL_WEIGHT,
                                             INITIAL_ESTIMATES)
from alqg_ros.core.design import ControllerDesign, DesignPath
from alqg_ros.core.errors import ParameterError, RiccatiError
from alqg_ros.core.model import _trusted_theta, N_INPUTS, N_STATES
from alqg_ros.core.validation import as_array
import numpy as np


#: ``numpy.dot``: the products of ``@`` with half its call overhead on these small operands.
_dot = np.dot


@dataclass(frozen=True, eq=False)
class ControllerStep:
    """
    Everything one control step produced.

    Attributes
    ----------
    k : int
        Step index.
    u : numpy.ndarray, shape (2,)
        Command for ``[t_k, t_k+1]`` in volts.
    x_hat : numpy.ndarray, shape (4,)
        State estimate used for ``u`` (the prediction at ``t_k``).
    theta : numpy.ndarray, shape (3,)
        Parameter estimates after this step's adaptation.
    x_ref : numpy.ndarray, shape (4,)
        Steady state that holds the set-point (eq. 1.13).
    u_ref : numpy.ndarray, shape (2,)
        Feedforward command (eq. 1.14).
    lqr_gain : numpy.ndarray, shape (2, 4)
        ``K`` of eq. 1.15 used for ``u``.
    kalman_gain : numpy.ndarray, shape (4, 4)
        ``G`` of eq. 1.20 used for the observer update.
    prediction_error : numpy.ndarray, shape (4,)
        ``x_hat_k - y_k``, the error that drives eq. 1.23.
    at_lower, at_upper : numpy.ndarray of bool, shape (3,)
        Estimates that the adapter projected onto a bound at this step.
    riccati_fallback : bool
        A Riccati equation needed a slower fallback method at this step.
    riccati_failed : bool
        No stabilising solution was found: the last good model and gains were kept.
    u_unsaturated : numpy.ndarray, shape (2,)
        Command before the voltage limit (equals ``u`` without a limit).
    saturated : numpy.ndarray of bool, shape (2,)
        Wheels whose command was limited at this step.
    integral : numpy.ndarray, shape (2,)
        Integral of the wheel-rate error used for ``u`` (zeros without integral action).
    integral_gain : numpy.ndarray, shape (2, 2), or None
        ``K_z`` of the augmented LQR (None without integral action).
    design_step : int or None
        Step whose estimates the gains used for ``u`` were designed from
        (:data:`~alqg_ros.core.design.INITIAL_DESIGN_STEP` for ``theta0``): ``k`` with the
        per-step design, ``k - d`` or older with a design delay or in realtime.

    """

    k: int
    u: np.ndarray
    x_hat: np.ndarray
    theta: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    lqr_gain: np.ndarray
    kalman_gain: np.ndarray
    prediction_error: np.ndarray
    at_lower: np.ndarray
    at_upper: np.ndarray
    riccati_fallback: bool
    riccati_failed: bool
    u_unsaturated: Optional[np.ndarray] = None
    saturated: Optional[np.ndarray] = None
    integral: Optional[np.ndarray] = None
    integral_gain: Optional[np.ndarray] = None
    design_step: Optional[int] = None


class ControlPath:
    """
    The fast path of a step: feedforward, command, integral and observer update on a design.

    It holds the observer's estimate, the error integral, the previous command and
    measurement and the step index; the gains come with each call, in a
    :class:`~alqg_ros.core.design.ControllerDesign`, so the caller decides which design acts.

    Parameters
    ----------
    config : ControllerConfig
        The controller's configuration (period, voltage limit, integral action, anti-windup).

    """

    def __init__(self, config: ControllerConfig) -> None:
        if not isinstance(config, ControllerConfig):
            raise ParameterError(
                f'config must be a ControllerConfig, got {type(config).__name__}')
        self.config = config
        self._integral_on = config.integral_action
        self._z = np.zeros(N_INPUTS)
        self._x_hat: Optional[np.ndarray] = None
        self._u_prev = np.zeros(N_INPUTS)
        self._y_prev: Optional[np.ndarray] = None
        self._k = 0

    @property
    def initialised(self) -> bool:
        """Return True once :meth:`reset` has run."""
        return self._x_hat is not None

    @property
    def k(self) -> int:
        """Return the index of the next step."""
        return self._k

    @property
    def x_hat(self) -> Optional[np.ndarray]:
        """Return the observer's prediction for the next step (not a copy: never mutated)."""
        return self._x_hat

    @property
    def u_prev(self) -> np.ndarray:
        """Return the command of the previous step (zeros before step 1)."""
        return self._u_prev

    @property
    def y_prev(self) -> Optional[np.ndarray]:
        """Return the measurement of the previous step (None before step 1)."""
        return self._y_prev

    @property
    def integral(self) -> np.ndarray:
        """Return the integral of the wheel-rate error for the next step (a copy)."""
        return self._z.copy()

    def initial_estimate(self, y0: Optional[np.ndarray]) -> np.ndarray:
        """
        Return the observer's initial estimate from ``y0`` as configured.

        Parameters
        ----------
        y0 : numpy.ndarray, shape (4,), optional
            First measurement; required when ``initial_estimate`` is ``'measurement'``.

        Returns
        -------
        numpy.ndarray, shape (4,)
            ``y0`` (a copy) or zeros.

        Raises
        ------
        ParameterError
            If ``y0`` is needed and missing.

        """
        if self.config.initial_estimate == 'measurement':
            if y0 is None:
                raise ParameterError('reset needs y0 when initial_estimate is "measurement"')
            return as_array(y0, 'y0', (N_STATES,)).copy()
        return np.zeros(N_STATES)

    def reset(self, x_hat: np.ndarray) -> None:
        """
        Start again at step 0 from the estimate ``x_hat``.

        Parameters
        ----------
        x_hat : numpy.ndarray, shape (4,)
            Initial estimate (see :meth:`initial_estimate`).

        """
        self._x_hat = as_array(x_hat, 'x_hat', (N_STATES,))
        self._u_prev = np.zeros(N_INPUTS)
        self._y_prev = None
        self._z = np.zeros(N_INPUTS)
        self._k = 0

    def act(self, design: ControllerDesign, y: np.ndarray, r: np.ndarray, theta: np.ndarray,
            at_lower: np.ndarray, at_upper: np.ndarray, fallback: bool = False,
            failed: bool = False) -> ControllerStep:
        """
        Command of the step with ``design``'s gains, then the observer over the period.

        Parameters
        ----------
        design : ControllerDesign
            Gains, feedforward and discrete observer to use.
        y : numpy.ndarray, shape (4,)
            Measurement at ``t_k`` (checked by the caller).
        r : numpy.ndarray, shape (2,)
            Set-points at ``t_k`` in rad/s (checked by the caller).
        theta, at_lower, at_upper : numpy.ndarray
            Newest estimates and bound flags, reported in the result.
        fallback, failed : bool
            Riccati flags of the design made for this step, reported in the result.

        Returns
        -------
        ControllerStep
            The command and everything behind it; the step index advances.

        """
        x_hat = self._x_hat
        x_ref = _dot(design.state_map, r)     # eq. 1.13
        u_ref = _dot(design.input_map, r)     # eq. 1.14
        u = _dot(design.lqr_gain, x_hat - x_ref) + u_ref  # eq. 1.16 (as control_law)
        z = self._z
        if self._integral_on:
            u = u + _dot(design.integral_gain, z)
        u_unsaturated = u
        limit = self.config.voltage_limit
        if limit is not None:
            saturated = np.abs(u_unsaturated) > limit
            u = np.clip(u_unsaturated, -limit, limit)
        else:
            saturated = np.zeros(N_INPUTS, dtype=bool)
        result = ControllerStep(
            k=self._k, u=u, x_hat=x_hat, theta=theta.copy(), x_ref=x_ref, u_ref=u_ref,
            lqr_gain=design.lqr_gain, kalman_gain=design.kalman_gain,
            prediction_error=x_hat - y, at_lower=at_lower, at_upper=at_upper,
            riccati_fallback=fallback, riccati_failed=failed, u_unsaturated=u_unsaturated,
            saturated=saturated, integral=z.copy(), integral_gain=design.integral_gain,
            design_step=design.source_step)
        if self._integral_on:
            self._z = self._integrate(design.integral_gain, z, y[:N_INPUTS] - r, u,
                                      u_unsaturated, saturated)
        observer = design.observer  # eq. 1.19 over the period (as ObserverMatrices.propagate)
        self._x_hat = (_dot(observer.phi, x_hat) + _dot(observer.gamma_u, u)
                       + _dot(observer.gamma_y, y))
        self._u_prev = u
        self._y_prev = y
        self._k += 1
        return result

    def _integrate(self, integral_gain: np.ndarray, z: np.ndarray, error: np.ndarray,
                   u: np.ndarray, u_unsaturated: np.ndarray,
                   saturated: np.ndarray) -> np.ndarray:
        """Advance the error integral over one period with the configured anti-windup."""
        dt = self.config.dt
        scheme = self.config.anti_windup
        if not np.any(saturated) or scheme == 'none':
            return z + dt * error
        if scheme == 'clamp':
            # Integrating e_i moves u_i by K_z[i, i] e_i dt; stop where that deepens saturation.
            push = np.diag(integral_gain) * error * np.sign(u_unsaturated)
            frozen = saturated & (push > 0.0)
            return z + dt * np.where(frozen, 0.0, error)
        correction = np.linalg.solve(integral_gain, u - u_unsaturated)
        return z + dt * (error + correction / self.config.anti_windup_time)


def check_step_inputs(y: np.ndarray, r: np.ndarray,
                      theta_true: Optional[np.ndarray]) -> Tuple[np.ndarray, np.ndarray,
                                                                 Optional[np.ndarray]]:
    """
    Check the inputs of one controller step.

    Parameters
    ----------
    y : numpy.ndarray, shape (4,)
        Measurement.
    r : numpy.ndarray, shape (2,)
        Set-points.
    theta_true : numpy.ndarray, shape (3,), optional
        True parameters (oracle adapter only).

    Returns
    -------
    tuple
        ``(y, r, theta_true)`` as float64 arrays.

    Raises
    ------
    ShapeError, NonFiniteError, InputTypeError
        If an input has the wrong shape or is not finite.

    """
    y = as_array(y, 'y', (N_STATES,))
    r = as_array(r, 'r', (N_INPUTS,))
    if theta_true is not None:
        theta_true = _trusted_theta(theta_true, 'theta_true')
    return y, r, theta_true


class ControllerPaths:
    """
    What both controllers share: a design path, a control path and the design that acts.

    :class:`AdaptiveLqgController` composes the paths per step;
    :class:`alqg_ros.core.realtime_controller.RealtimeController` runs the design path in a
    worker thread.

    Parameters
    ----------
    config : ControllerConfig
        The configuration (checked on construction).

    """

    def __init__(self, config: Optional[ControllerConfig] = None) -> None:
        self.config = config if config is not None else ControllerConfig()
        if not isinstance(self.config, ControllerConfig):
            raise ParameterError(
                f'config must be a ControllerConfig, got {type(self.config).__name__}')
        self.design_path = DesignPath(self.config)
        self.control_path = ControlPath(self.config)
        self._design: Optional[ControllerDesign] = None
        self._model_key: Optional[list] = None

    @property
    def initialised(self) -> bool:
        """Return True once ``reset`` has run (the first ``step`` runs it)."""
        return self.control_path.initialised

    @property
    def k(self) -> int:
        """Return the index of the next step."""
        return self.control_path.k

    @property
    def design(self) -> Optional[ControllerDesign]:
        """Return the design the next command uses (None before ``reset``)."""
        return self._design

    @property
    def adapter(self) -> object:
        """Return the adapter object (for diagnostics such as the RLS covariance)."""
        return self.design_path.adapter

    @property
    def integral(self) -> np.ndarray:
        """Return the integral of the wheel-rate error for the next step (a copy)."""
        return self.control_path.integral


class AdaptiveLqgController(ControllerPaths):
    """
    Kalman filter, adapter and re-solved LQR of the paper, advanced one step per call.

    Each step adapts, designs the gains for the new estimates when they changed (the slow
    path, :class:`~alqg_ros.core.design.DesignPath`) and acts with them (the fast path,
    :class:`ControlPath`), in the paper's order; with ``config.design_delay = d`` a design
    acts from ``d`` steps after the estimates it was made from.

    Parameters
    ----------
    config : ControllerConfig
        The configuration (checked on construction).

    """

    def __init__(self, config: Optional[ControllerConfig] = None) -> None:
        super().__init__(config)
        self._delay = self.config.design_delay
        self._pending: Deque[Tuple[int, ControllerDesign]] = deque()

    @property
    def theta(self) -> np.ndarray:
        """Return the current parameter estimates (a copy)."""
        return self.design_path.theta

    def set_adapter(self, config: AdapterConfig) -> None:
        """
        Replace the adapter, keeping the estimates (:meth:`DesignPath.set_adapter`).

        Parameters
        ----------
        config : AdapterConfig
            The new adapter configuration (a bad one raises ParameterError, changing nothing).

        """
        self.design_path.set_adapter(config)
        self.config = self.design_path.config

    def reset(self, y0: Optional[np.ndarray] = None) -> None:
        """
        Start again: model ``theta0``, observer from ``y0`` (or zero), step 0.

        Parameters
        ----------
        y0 : numpy.ndarray, shape (4,), optional
            First measurement; required when ``initial_estimate`` is ``'measurement'``.

        Raises
        ------
        ParameterError
            If ``y0`` is needed and missing.
        RiccatiError
            If the initial model has no stabilising Riccati solution.

        """
        x_hat = self.control_path.initial_estimate(y0)
        design = self.design_path.reset()
        self._design = design
        self._model_key = design.theta.tolist()
        self._pending.clear()
        self.control_path.reset(x_hat)

    def step(self, y: np.ndarray, r: np.ndarray,
             theta_true: Optional[np.ndarray] = None) -> ControllerStep:
        """
        Run one control step.

        Parameters
        ----------
        y : numpy.ndarray, shape (4,)
            Measurement at ``t_k`` (wheel rates, torques).
        r : numpy.ndarray, shape (2,)
            Wheel-rate set-points at ``t_k`` in rad/s.
        theta_true : numpy.ndarray, shape (3,), optional
            True parameters; only the oracle adapter uses them.

        Returns
        -------
        ControllerStep
            The command and everything behind it.

        Raises
        ------
        ShapeError, NonFiniteError, InputTypeError
            If an input has the wrong shape or is not finite (nothing is changed then).

        """
        y, r, theta_true = check_step_inputs(y, r, theta_true)
        control = self.control_path
        if not control.initialised:
            self.reset(y)
        k = control.k
        adapted = self.design_path.adapt(k, control.x_hat, y, control.u_prev, control.y_prev,
                                         theta_true)
        theta = adapted.theta
        fallback = failed = False
        if theta.tolist() != self._model_key:  # as np.array_equal, without its cost
            try:
                design = self.design_path.design(k)
            except RiccatiError:
                failed = True
            else:
                fallback = design.fallback
                self._model_key = design.theta.tolist()
                if self._delay:
                    self._pending.append((k + self._delay, design))
                else:
                    self._design = design
        pending = self._pending
        while pending and pending[0][0] <= k:
            self._design = pending.popleft()[1]
        return control.act(self._design, y, r, theta, adapted.at_lower, adapted.at_upper,
                           fallback, failed)
