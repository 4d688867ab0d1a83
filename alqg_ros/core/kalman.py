"""
Kalman filter of the paper (eqs. 1.19-1.22) and its discretisation at the control period.

The paper's filter is the continuous-time observer of eq. 1.19,
``d x_hat/dt = A x_hat + B u - G (C x_hat - y)``, with the steady-state gain
``G = P C^T W^-1`` (eq. 1.20), ``P`` the stabilising solution of the filter Riccati equation
``A P + P A^T - P C^T W^-1 C P + F V F^T = 0`` and the covariances of eqs. 1.21-1.22.

Discretisation (a choice; the paper integrated everything with ode45): between two samples the
command ``u_k`` and the measurement ``y_k`` are held, and eq. 1.19 is integrated exactly over the
period (``'zoh'``, the default), which is what ode45 on a held-input observer computes to its
tolerance. ``'euler'`` (one forward-Euler step) is available for comparison.
"""

from dataclasses import dataclass
import functools
from typing import Tuple

from alqg_ros.core.errors import ParameterError
from alqg_ros.core.validation import as_matrix, positive_scalar
import numpy as np
from scipy.linalg import expm

try:  # the compiled steps of scipy.linalg.expm (scipy >= 1.9), see _expm
    from scipy.linalg._matfuncs_expm import pade_UV_calc, pick_pade_structure
except ImportError:  # pragma: no cover - other scipy versions use expm itself
    pade_UV_calc = pick_pade_structure = None


#: Sensor noise covariance of eq. 1.22.
PAPER_W = np.diag([2e-4, 2e-4, 1e-4, 1e-4])
#: Process noise input matrix of eq. 1.21.
PAPER_F = np.eye(4)
#: Process noise covariance of eq. 1.21.
PAPER_V = np.eye(4)

#: Discretisations of eq. 1.19 that :func:`discretise_observer` knows.
DISCRETISATIONS = ('zoh', 'euler')

#: Readings of the measurement inside a period: ``y_k`` held, or ``y(t) = x(t)`` continued.
OBSERVER_MEASUREMENTS = ('held', 'continuous')


def kalman_gain(p: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray:
    """
    Kalman gain ``G = P C^T W^-1`` of eq. 1.20.

    Parameters
    ----------
    p : numpy.ndarray, shape (n, n)
        Stabilising solution of the filter Riccati equation.
    c : numpy.ndarray, shape (p, n)
        Output matrix.
    w : numpy.ndarray, shape (p, p)
        Sensor noise covariance, symmetric positive definite.

    Returns
    -------
    numpy.ndarray, shape (n, p)
        The gain.

    """
    p = as_matrix(p, 'P', cols=np.shape(p)[0] if np.ndim(p) else None)
    c = as_matrix(c, 'C', cols=p.shape[0])
    w = as_matrix(w, 'W', rows=c.shape[0], cols=c.shape[0])
    # G = P C^T W^-1  <=>  W G^T = C P  (W and P symmetric)
    return np.linalg.solve(w, c @ p).T


@dataclass(frozen=True, eq=False)
class ObserverMatrices:
    """
    Discrete observer ``x_hat+ = phi x_hat + gamma_u u + gamma_y y`` over one period.

    Attributes
    ----------
    phi : numpy.ndarray, shape (n, n)
        State transition of ``A - G C`` over the period.
    gamma_u : numpy.ndarray, shape (n, m)
        Effect of the held command.
    gamma_y : numpy.ndarray, shape (n, p)
        Effect of the held measurement.

    """

    phi: np.ndarray
    gamma_u: np.ndarray
    gamma_y: np.ndarray

    def propagate(self, x_hat: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """
        Advance the estimate by one period (eq. 1.19 with ``u`` and ``y`` held).

        Parameters
        ----------
        x_hat : numpy.ndarray, shape (n,)
            Estimate at ``t_k``.
        u : numpy.ndarray, shape (m,)
            Command held over the period.
        y : numpy.ndarray, shape (p,)
            Measurement held over the period.

        Returns
        -------
        numpy.ndarray, shape (n,)
            Estimate at ``t_k+1``.

        """
        return self.phi @ x_hat + self.gamma_u @ u + self.gamma_y @ y


def discretise_observer(a: np.ndarray, b: np.ndarray, g: np.ndarray, c: np.ndarray,
                        dt: float, method: str = 'zoh') -> ObserverMatrices:
    """
    Discretise the observer of eq. 1.19 at the control period.

    Parameters
    ----------
    a : numpy.ndarray, shape (n, n)
        Model system matrix.
    b : numpy.ndarray, shape (n, m)
        Model input matrix.
    g : numpy.ndarray, shape (n, p)
        Kalman gain of eq. 1.20.
    c : numpy.ndarray, shape (p, n)
        Output matrix.
    dt : float
        Control period in seconds.
    method : {'zoh', 'euler'}
        ``'zoh'``: exact integration with ``u`` and ``y`` held (matrix exponential of the
        augmented system); ``'euler'``: one forward-Euler step.

    Returns
    -------
    ObserverMatrices
        The discrete observer.

    Raises
    ------
    ParameterError
        If ``method`` is unknown or ``dt`` is not positive.

    """
    dt = positive_scalar(dt, 'dt')
    if method not in DISCRETISATIONS:
        raise ParameterError(f'observer discretisation must be one of {DISCRETISATIONS}, '
                             f'got {method!r}')
    a = as_matrix(a, 'A')
    n = a.shape[0]
    a = as_matrix(a, 'A', rows=n, cols=n)
    b = as_matrix(b, 'B', rows=n)
    c = as_matrix(c, 'C', cols=n)
    g = as_matrix(g, 'G', rows=n, cols=c.shape[0])
    return _discretise_observer(a, b, g, c, dt, method)


def _expm(a: np.ndarray) -> np.ndarray:
    """
    Return ``scipy.linalg.expm(a)`` of a square float64 matrix, without its per-call overhead.

    ``expm`` wraps its compiled Pade steps (``pick_pade_structure``, ``pade_UV_calc``, then
    ``s`` squarings) in a batch decorator and input handling that cost more than the steps on
    a 10x10 matrix. For a matrix with non-zero entries both below and above the diagonal (the
    observer's augmented matrix) this runs exactly the steps of ``expm``'s generic branch, so
    the result is the same to the bit; any other matrix, or a scipy without these functions,
    goes to ``expm`` itself.
    """
    if pick_pade_structure is None or a.ndim != 2 or a.shape[0] != a.shape[1] or (
            a.dtype != np.float64):
        return expm(a)
    below, above = _triangle_indices(a.shape[0])
    flat = a.ravel()
    if not np.count_nonzero(flat[below]) or not np.count_nonzero(flat[above]):
        return expm(a)  # triangular or diagonal: expm's own branches
    work = np.empty((5,) + a.shape)
    work[0] = a
    order, squarings = pick_pade_structure(work)
    if order < 0 or pade_UV_calc(work, order) != 0:
        return expm(a)  # expm raises the matching error
    result = work[0]
    for _ in range(squarings):
        result = result @ result
    return result


@functools.lru_cache(maxsize=8)
def _triangle_indices(n: int) -> Tuple[np.ndarray, np.ndarray]:
    """Return the flat indices of the strictly lower and strictly upper triangles of n x n."""
    rows, cols = np.tril_indices(n, -1)
    return rows * n + cols, cols * n + rows


class _ObserverDiscretiser:
    """
    :func:`_discretise_observer` for a fixed ``B``, ``C`` and period (the controller's path).

    The augmented matrix of the ``'zoh'`` exponential is built in place of the ``hstack`` and
    block copies, with the same entries as :func:`_discretise_observer` (``(A - G C) dt``,
    ``B dt``, ``G dt``; ``G C`` is ``G`` itself when ``C`` is the identity), so the result is
    the same to the bit.
    """

    def __init__(self, b: np.ndarray, c: np.ndarray, dt: float, method: str,
                 measurement: str = 'held') -> None:
        self._n, self._m = b.shape
        self._continuous = measurement == 'continuous' and method == 'zoh'
        if measurement == 'continuous' and not np.array_equal(c, np.eye(*c.shape)):
            raise ParameterError('observer_measurement continuous needs every state measured '
                                 '(C = I, eq. 1.10)')
        model = np.zeros((self._n + self._m, self._n + self._m))
        model[:self._n, self._n:] = b * dt
        self._model_template = model
        self._c = None if np.array_equal(c, np.eye(*c.shape)) else c.copy()
        self._dt = dt
        self._method = method
        self._b = b.copy()
        width = self._m + c.shape[0]
        self._template = np.zeros((self._n + width, self._n + width))
        self._template[:self._n, self._n:self._n + self._m] = b * dt

    def discretise(self, a: np.ndarray, g: np.ndarray) -> ObserverMatrices:
        """Return the discrete observer of eq. 1.19 for the model ``a`` and Kalman gain ``g``."""
        n, m, dt = self._n, self._m, self._dt
        a_obs = a - (g if self._c is None else np.dot(g, self._c))
        if self._method == 'euler':
            return _discretise_observer(a, self._b, g, np.eye(n) if self._c is None else self._c,
                                        dt, 'euler')
        augmented = self._template.copy()
        augmented[:n, :n] = a_obs * dt
        augmented[:n, n + m:] = g * dt
        block = _expm(augmented)
        if self._continuous:
            return self._continuous_measurement(a, block[:n, :n])
        return ObserverMatrices(phi=block[:n, :n], gamma_u=block[:n, n:n + m],
                                gamma_y=block[:n, n + m:])

    def _continuous_measurement(self, a: np.ndarray, phi: np.ndarray) -> ObserverMatrices:
        """
        Eq. 1.19 with ``y(t) = x(t)`` inside the period, ``x`` the model's continuation of y_k.

        With ``x' = A x + B u`` from ``x(t_k) = y_k`` and ``C = I``, the error ``x_hat - x``
        obeys ``e' = (A - G) e``, so ``x_hat_k+1 = A_d y_k + B_d u_k + phi (x_hat_k - y_k)``:
        ``gamma_u = B_d`` and ``gamma_y = A_d - phi`` (``A_d, B_d``: the model's exact
        zero-order-hold discretisation). When the model is the truth and the sensor is noise
        free, ``x`` is the plant's own state and the estimate is exact.
        """
        n = self._n
        augmented = self._model_template.copy()
        augmented[:n, :n] = a * self._dt
        block = expm(augmented)
        return ObserverMatrices(phi=phi, gamma_u=block[:n, n:], gamma_y=block[:n, :n] - phi)


def _discretise_observer(a: np.ndarray, b: np.ndarray, g: np.ndarray, c: np.ndarray,
                         dt: float, method: str) -> ObserverMatrices:
    """Discretise eq. 1.19 without checking the inputs (the controller's per-step path)."""
    n = a.shape[0]
    m = b.shape[1]
    a_obs = a - g @ c
    inputs = np.hstack([b, g])
    if method == 'euler':
        phi = np.eye(n) + dt * a_obs
        gamma = dt * inputs
    else:
        width = inputs.shape[1]
        augmented = np.zeros((n + width, n + width))
        augmented[:n, :n] = a_obs
        augmented[:n, n:] = inputs
        block = expm(augmented * dt)
        phi = block[:n, :n]
        gamma = block[:n, n:]
    return ObserverMatrices(phi=phi, gamma_u=gamma[:, :m], gamma_y=gamma[:, m:])
