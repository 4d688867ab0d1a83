"""
The indirect adaptive LQG controller: one call per control step.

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
"""

from dataclasses import dataclass, field, replace
import math
from typing import Optional, Tuple

from alqg_ros.core.adapters import AdapterConfig, AdapterInput, make_adapter
from alqg_ros.core.errors import InputTypeError, ParameterError, RiccatiError
from alqg_ros.core.kalman import (_ObserverDiscretiser, DISCRETISATIONS, PAPER_F, PAPER_V,
                                  PAPER_W)
from alqg_ros.core.lqr import _FeedforwardMaps, _GainFormula, PAPER_Q, PAPER_R
from alqg_ros.core.model import (_inverse_inertia, _state_matrix, _trusted_theta, C_MATRIX,
                                 check_theta, DEFAULT_CONSTANTS, INERTIA_MODELS, input_matrix,
                                 N_INPUTS, N_STATES, RobotConstants)
from alqg_ros.core.riccati import WarmCareSolver
from alqg_ros.core.validation import as_array, as_matrix, positive_scalar
import numpy as np


#: ``numpy.dot``: the products of ``@`` with half its call overhead on these small operands.
_dot = np.dot

#: How the observer is initialised at the first measurement.
INITIAL_ESTIMATES = ('measurement', 'zero')

#: The paper's initial model of the adapted experiment (section 2.3): k_f = 0.1, k_bw = 2 pi.
ADAPTED_THETA0 = (0.1, 2.0 * math.pi, 2.0 * math.pi)

#: Anti-windup schemes of the integral action under a voltage limit.
ANTI_WINDUP = ('clamp', 'back_calculation', 'none')

#: Default weight of each wheel's rate-error integral in the augmented LQR cost, (rad)^-2.
#: With the paper's rate weight 50 it sets ``sqrt(50 / 1.25e5) = 20 ms`` as the time over which
#: an integrated error costs as much as a rate error (docs/adapters.md).
DEFAULT_INTEGRAL_WEIGHT = 1.25e5


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    """
    Configuration of :class:`AdaptiveLqgController`.

    The defaults are the paper's 'adapted' experiment (section 2.3).

    Attributes
    ----------
    dt : float
        Control period in seconds (the paper: 1 ms).
    theta0 : numpy.ndarray, shape (3,)
        Initial model ``[k_f, k_bw_r, k_bw_l]``.
    constants : RobotConstants
        Known robot constants.
    q, r : numpy.ndarray
        LQR costs (eqs. 1.17-1.18).
    w : numpy.ndarray, shape (4, 4)
        Sensor noise covariance of the Kalman filter (eq. 1.22).
    process_noise : numpy.ndarray, shape (4, 4)
        ``F V F^T`` of the Kalman filter (eq. 1.21: the identity).
    adapter : AdapterConfig
        The parameter adapter.
    observer_discretisation : str
        ``'zoh'`` (exact, default) or ``'euler'``; see :mod:`alqg_ros.core.kalman`.
    initial_estimate : str
        ``'measurement'`` (``x_hat_0 = y_0``, default) or ``'zero'``.
    integral_action : bool
        Augment the LQR with the integral of the wheel-rate error (default False: the paper).
    integral_weight : tuple of float, shape (2,)
        Cost weights of the two integral states, > 0 (default
        :data:`DEFAULT_INTEGRAL_WEIGHT`); used only with ``integral_action``.
    voltage_limit : float or None
        Motor driver limit ``|u_i| <= voltage_limit`` in volts, > 0 (default None: no limit,
        the paper).
    anti_windup : str
        ``'clamp'`` (default), ``'back_calculation'`` or ``'none'``; see the module docstring.
    anti_windup_time : float
        Tracking time constant of ``'back_calculation'`` in seconds, > 0 (default 5 ms).
    design_model : str
        The inertia model the controller designs from (:data:`~alqg_ros.core.model.
        INERTIA_MODELS`): ``'paper'`` (eqs. 1.4-1.5, default) or ``'rigid_body'`` (the exact
        Lagrangian with the wheels' translational mass and yaw inertia). It replaces the
        ``inertia_model`` of ``constants``.

    """

    dt: float = 0.001
    theta0: np.ndarray = field(default_factory=lambda: np.array(ADAPTED_THETA0))
    constants: RobotConstants = DEFAULT_CONSTANTS
    q: np.ndarray = field(default_factory=lambda: PAPER_Q.copy())
    r: np.ndarray = field(default_factory=lambda: PAPER_R.copy())
    w: np.ndarray = field(default_factory=lambda: PAPER_W.copy())
    process_noise: np.ndarray = field(default_factory=lambda: PAPER_F @ PAPER_V @ PAPER_F.T)
    adapter: AdapterConfig = field(default_factory=AdapterConfig)
    observer_discretisation: str = 'zoh'
    initial_estimate: str = 'measurement'
    integral_action: bool = False
    integral_weight: Tuple[float, float] = (DEFAULT_INTEGRAL_WEIGHT, DEFAULT_INTEGRAL_WEIGHT)
    voltage_limit: Optional[float] = None
    anti_windup: str = 'clamp'
    anti_windup_time: float = 0.005
    design_model: str = 'paper'

    def __post_init__(self) -> None:
        """Check every field; matrices must be symmetric, costs definite where required."""
        positive_scalar(self.dt, 'dt')
        if self.design_model not in INERTIA_MODELS:
            raise ParameterError(f'design_model must be one of {", ".join(INERTIA_MODELS)}, '
                                 f'got {self.design_model!r}')
        if self.constants.inertia_model != self.design_model:
            object.__setattr__(self, 'constants', replace(
                self.constants, inertia_model=self.design_model))
        object.__setattr__(self, 'theta0', check_theta(self.theta0, 'theta0'))
        for name, size, definite in (('q', N_STATES, False), ('r', N_INPUTS, True),
                                     ('w', N_STATES, True), ('process_noise', N_STATES, False)):
            matrix = as_matrix(getattr(self, name), name, rows=size, cols=size)
            if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * np.abs(matrix).max()):
                raise ParameterError(f'{name} must be symmetric, got {matrix.tolist()}')
            eigenvalues = np.linalg.eigvalsh(matrix)
            if eigenvalues.min() < 0.0 or (definite and eigenvalues.min() <= 0.0):
                kind = 'positive definite' if definite else 'positive semi-definite'
                raise ParameterError(
                    f'{name} must be {kind}, got eigenvalues {eigenvalues.tolist()}')
            object.__setattr__(self, name, matrix)
        if self.observer_discretisation not in DISCRETISATIONS:
            raise ParameterError(f'observer_discretisation must be one of {DISCRETISATIONS}, '
                                 f'got {self.observer_discretisation!r}')
        if self.initial_estimate not in INITIAL_ESTIMATES:
            raise ParameterError(f'initial_estimate must be one of {INITIAL_ESTIMATES}, '
                                 f'got {self.initial_estimate!r}')
        if not isinstance(self.adapter, AdapterConfig):
            raise ParameterError(
                f'adapter must be an AdapterConfig, got {type(self.adapter).__name__}')
        if not isinstance(self.integral_action, (bool, np.bool_)):
            raise InputTypeError(f'integral_action must be a bool, '
                                 f'got {type(self.integral_action).__name__}')
        object.__setattr__(self, 'integral_action', bool(self.integral_action))
        weight = as_array(self.integral_weight, 'integral_weight', (N_INPUTS,))
        if np.any(weight <= 0.0):
            raise ParameterError(f'integral_weight must be > 0, got {weight.tolist()}')
        object.__setattr__(self, 'integral_weight', tuple(float(w) for w in weight))
        if self.voltage_limit is not None:
            object.__setattr__(self, 'voltage_limit',
                               positive_scalar(self.voltage_limit, 'voltage_limit'))
        if self.anti_windup not in ANTI_WINDUP:
            raise ParameterError(f'anti_windup must be one of {ANTI_WINDUP}, '
                                 f'got {self.anti_windup!r}')
        object.__setattr__(self, 'anti_windup_time',
                           positive_scalar(self.anti_windup_time, 'anti_windup_time'))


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


class AdaptiveLqgController:
    """
    Kalman filter, adapter and re-solved LQR of the paper, advanced one step per call.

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
        self._b = input_matrix(self.config.constants)
        self._integral_on = self.config.integral_action
        if self._integral_on:
            q_aug = np.zeros((N_STATES + N_INPUTS, N_STATES + N_INPUTS))
            q_aug[:N_STATES, :N_STATES] = self.config.q
            q_aug[N_STATES:, N_STATES:] = np.diag(self.config.integral_weight)
            self._lqr_solver = WarmCareSolver(q_aug, self.config.r)
            self._b_aug = np.vstack([self._b, np.zeros((N_INPUTS, N_INPUTS))])
        else:
            self._lqr_solver = WarmCareSolver(self.config.q, self.config.r)
        self._kalman_solver = WarmCareSolver(self.config.process_noise, self.config.w)
        # Per-step work on quantities fixed by the configuration, computed once (the same
        # operations as lqr_gain, kalman_gain, feedforward_matrices, discretise_observer).
        self._c_t = C_MATRIX.T.copy()
        self._lqr_formula = _GainFormula(
            (self._b_aug if self._integral_on else self._b).T, self.config.r, negate=True)
        self._kalman_formula = _GainFormula(C_MATRIX, self.config.w, negate=False)
        self._feedforward = _FeedforwardMaps(_inverse_inertia(self.config.constants), self._b)
        self._discretiser = _ObserverDiscretiser(self._b, C_MATRIX, self.config.dt,
                                                 self.config.observer_discretisation)
        self._adapter = make_adapter(self.config.adapter, self.config.constants)
        self._integral_gain: Optional[np.ndarray] = None
        self._z = np.zeros(N_INPUTS)
        self._x_hat: Optional[np.ndarray] = None
        self._k = 0

    @property
    def initialised(self) -> bool:
        """Return True once :meth:`reset` has run (the first :meth:`step` runs it)."""
        return self._x_hat is not None

    @property
    def k(self) -> int:
        """Return the index of the next step."""
        return self._k

    @property
    def theta(self) -> np.ndarray:
        """Return the current parameter estimates (a copy)."""
        return self._theta.copy()

    @property
    def adapter(self) -> object:
        """Return the adapter object (for diagnostics such as the RLS covariance)."""
        return self._adapter

    def set_adapter(self, config: AdapterConfig) -> None:
        """
        Replace the adapter (for example new gains or bounds at run time), keeping the estimates.

        Parameters
        ----------
        config : AdapterConfig
            The new adapter configuration.

        Raises
        ------
        ParameterError
            If ``config`` is not a valid adapter configuration; nothing is changed then.

        """
        if not isinstance(config, AdapterConfig):
            raise ParameterError(f'config must be an AdapterConfig, got {type(config).__name__}')
        adapter = make_adapter(config, self.config.constants)
        new_config = replace(self.config, adapter=config)
        if self.initialised:
            adapter.reset(self._theta.copy())
        self.config = new_config
        self._adapter = adapter

    @property
    def integral(self) -> np.ndarray:
        """Return the integral of the wheel-rate error for the next step (a copy)."""
        return self._z.copy()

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
        if self.config.initial_estimate == 'measurement':
            if y0 is None:
                raise ParameterError('reset needs y0 when initial_estimate is "measurement"')
            x_hat = as_array(y0, 'y0', (N_STATES,)).copy()
        else:
            x_hat = np.zeros(N_STATES)
        self._theta = self.config.theta0.copy()
        self._adapter.reset(self._theta.copy())
        self._lqr_solver.reset()
        self._kalman_solver.reset()
        self._update_model(self._theta)
        self._x_hat = x_hat
        self._u_prev = np.zeros(N_INPUTS)
        self._y_prev: Optional[np.ndarray] = None
        self._z = np.zeros(N_INPUTS)
        self._k = 0

    def _update_model(self, theta: np.ndarray) -> bool:
        """Rebuild A(theta), both gains and the discrete observer; return True on fallback."""
        a = _state_matrix(_trusted_theta(theta), self.config.constants)
        b = self._b
        if self._integral_on:
            a_aug = np.zeros((N_STATES + N_INPUTS, N_STATES + N_INPUTS))
            a_aug[:N_STATES, :N_STATES] = a
            a_aug[N_STATES:, :N_INPUTS] = np.eye(N_INPUTS)
            lqr = self._lqr_solver.solve(a_aug, self._b_aug)
        else:
            lqr = self._lqr_solver.solve(a, b)
        kalman = self._kalman_solver.solve(a.T, self._c_t)
        self._a = a
        self._model_theta = theta.copy()
        self._model_key = theta.tolist()
        if self._integral_on:
            gain = self._lqr_formula.gain(lqr.X)       # eq. 1.15
            self._lqr_gain = gain[:, :N_STATES]
            self._integral_gain = gain[:, N_STATES:]
        else:
            self._lqr_gain = self._lqr_formula.gain(lqr.X)  # eq. 1.15
        self._kalman_gain = self._kalman_formula.gain(kalman.X).T  # eq. 1.20
        self._observer = self._discretiser.discretise(a, self._kalman_gain)
        self._state_map, self._input_map = self._feedforward.maps(a)
        return bool(lqr.fallback or kalman.fallback)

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
        y = as_array(y, 'y', (N_STATES,))
        r = as_array(r, 'r', (N_INPUTS,))
        if theta_true is not None:
            theta_true = _trusted_theta(theta_true, 'theta_true')
        if self._x_hat is None:
            self.reset(y)
        x_hat = self._x_hat
        adapted = self._adapter.update(AdapterInput(
            k=self._k, dt=self.config.dt, theta=self._theta, x_hat=x_hat, y=y,
            u_prev=self._u_prev, y_prev=self._y_prev, theta_true=theta_true))
        self._theta = adapted.theta
        fallback = failed = False
        if self._theta.tolist() != self._model_key:  # as np.array_equal, without its cost
            try:
                fallback = self._update_model(self._theta)
            except RiccatiError:
                failed = True
        x_ref = _dot(self._state_map, r)     # eq. 1.13
        u_ref = _dot(self._input_map, r)     # eq. 1.14
        u = _dot(self._lqr_gain, x_hat - x_ref) + u_ref  # eq. 1.16 (as control_law)
        z = self._z
        if self._integral_on:
            u = u + _dot(self._integral_gain, z)
        u_unsaturated = u
        limit = self.config.voltage_limit
        if limit is not None:
            saturated = np.abs(u_unsaturated) > limit
            u = np.clip(u_unsaturated, -limit, limit)
        else:
            saturated = np.zeros(N_INPUTS, dtype=bool)
        result = ControllerStep(
            k=self._k, u=u, x_hat=x_hat, theta=self._theta.copy(), x_ref=x_ref, u_ref=u_ref,
            lqr_gain=self._lqr_gain, kalman_gain=self._kalman_gain,
            prediction_error=x_hat - y, at_lower=adapted.at_lower, at_upper=adapted.at_upper,
            riccati_fallback=fallback, riccati_failed=failed, u_unsaturated=u_unsaturated,
            saturated=saturated, integral=z.copy(), integral_gain=self._integral_gain)
        if self._integral_on:
            self._z = self._integrate(z, y[:N_INPUTS] - r, u, u_unsaturated, saturated)
        observer = self._observer  # eq. 1.19 over the period (as ObserverMatrices.propagate)
        self._x_hat = (_dot(observer.phi, x_hat) + _dot(observer.gamma_u, u)
                       + _dot(observer.gamma_y, y))
        self._u_prev = u
        self._y_prev = y
        self._k += 1
        return result

    def _integrate(self, z: np.ndarray, error: np.ndarray, u: np.ndarray,
                   u_unsaturated: np.ndarray, saturated: np.ndarray) -> np.ndarray:
        """Advance the error integral over one period with the configured anti-windup."""
        dt = self.config.dt
        scheme = self.config.anti_windup
        if not np.any(saturated) or scheme == 'none':
            return z + dt * error
        if scheme == 'clamp':
            # Integrating e_i moves u_i by K_z[i, i] e_i dt; stop where that deepens saturation.
            push = np.diag(self._integral_gain) * error * np.sign(u_unsaturated)
            frozen = saturated & (push > 0.0)
            return z + dt * np.where(frozen, 0.0, error)
        correction = np.linalg.solve(self._integral_gain, u - u_unsaturated)
        return z + dt * (error + correction / self.config.anti_windup_time)
