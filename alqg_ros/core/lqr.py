"""
LQR reference tracking of the paper (eqs. 1.12-1.18).

The model is partitioned as in eq. 1.12 with ``x1 = [omega_r, omega_l]`` (the tracked wheel
rates) and ``x2 = [tau_r, tau_l]`` (motor torques). The steady state that holds the wheel rates
at ``x1_ref`` is given by eqs. 1.13-1.14, and the feedback of eq. 1.15 acts on the deviation
from it (eq. 1.16).

Sign convention: the paper writes ``K = -R^-1 B^T M`` (eq. 1.15) and ``u = K (x_hat - x_ref) +
u_ref`` (eq. 1.16); :func:`lqr_gain` returns that ``K`` (with the minus sign inside), so the
closed loop is ``A + B K``.
"""

from typing import Tuple

from alqg_ros.core.errors import ParameterError
from alqg_ros.core.validation import ArrayLike, as_array, as_matrix
import numpy as np


#: State cost of eq. 1.17.
PAPER_Q = np.diag([50.0, 50.0, 1.0, 1.0])
#: Input cost of eq. 1.18.
PAPER_R = np.diag([1e-4, 1e-3])


def tracking_feedforward(a: ArrayLike, b: ArrayLike,
                         x1_ref: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """
    Steady state and input that hold the wheel rates at ``x1_ref`` (eqs. 1.13-1.14).

    Parameters
    ----------
    a : array_like, shape (4, 4)
        System matrix with the block structure of eq. 1.9 (``A21 = 0``).
    b : array_like, shape (4, 2)
        Input matrix with ``B1 = 0`` and ``B2`` invertible.
    x1_ref : array_like, shape (2,)
        Wheel-rate set-points in rad/s.

    Returns
    -------
    x_ref : numpy.ndarray, shape (4,)
        ``[x1_ref, x2_ref]`` with ``x2_ref = -A12^-1 A11 x1_ref`` (eq. 1.13).
    u_ref : numpy.ndarray, shape (2,)
        ``u_ref = -B2^-1 A22 x2_ref`` (eq. 1.14).

    Raises
    ------
    ParameterError
        If ``A21`` or ``B1`` is not zero (eqs. 1.13-1.14 do not hold then) or a block is
        singular.

    """
    x1 = as_array(x1_ref, 'x1_ref', (2,))
    state_map, input_map = feedforward_matrices(a, b)
    return state_map @ x1, input_map @ x1


def feedforward_matrices(a: ArrayLike, b: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """
    Linear maps from the set-point to the steady state and input of eqs. 1.13-1.14.

    ``x_ref = S_x x1_ref`` and ``u_ref = S_u x1_ref``; the controller computes them once per
    model, then applies them to every set-point.

    Parameters
    ----------
    a : array_like, shape (4, 4)
        System matrix with the block structure of eq. 1.9 (``A21 = 0``).
    b : array_like, shape (4, 2)
        Input matrix with ``B1 = 0`` and ``B2`` invertible.

    Returns
    -------
    state_map : numpy.ndarray, shape (4, 2)
        ``[I; -A12^-1 A11]`` (eq. 1.13).
    input_map : numpy.ndarray, shape (2, 2)
        ``B2^-1 A22 A12^-1 A11`` (eq. 1.14 applied to eq. 1.13).

    Raises
    ------
    ParameterError
        If ``A21`` or ``B1`` is not zero or a block is singular.

    """
    a = as_array(a, 'A', (4, 4))
    b = as_array(b, 'B', (4, 2))
    if (a[2:, :2] != 0.0).any() or (b[:2, :] != 0.0).any():
        raise ParameterError('eqs. 1.13-1.14 need A21 = 0 and B1 = 0, got '
                             f'A21 = {a[2:, :2].tolist()}, B1 = {b[:2, :].tolist()}')
    torque_map = -_inverse_2x2(a[:2, 2:], 'A12') @ a[:2, :2]             # eq. 1.13
    input_map = -_inverse_2x2(b[2:, :], 'B2') @ (a[2:, 2:] @ torque_map)  # eq. 1.14
    return np.vstack([np.eye(2), torque_map]), input_map


class _FeedforwardMaps:
    """
    :func:`feedforward_matrices` for models whose ``A12`` and ``B`` are fixed (the controller).

    ``A12 = L^-1`` and ``B`` do not depend on ``theta`` (eq. 1.9), so their inverses are
    computed once; :meth:`maps` then costs three 2x2 products and gives exactly the arrays of
    :func:`feedforward_matrices` (the same operations on the same operands). The models must
    be built by :func:`alqg_ros.core.model.system_matrices` (or its private core) with the
    constants whose ``L^-1`` is ``a12``: then ``A21 = 0`` and ``A12 = a12`` by construction,
    which :meth:`maps` does not re-check (the controller's per-step path).
    """

    def __init__(self, a12: np.ndarray, b: np.ndarray) -> None:
        b = as_array(b, 'B', (4, 2))
        if (b[:2, :] != 0.0).any():
            raise ParameterError(f'eqs. 1.13-1.14 need B1 = 0, got B1 = {b[:2, :].tolist()}')
        self._a12 = as_array(a12, 'A12', (2, 2)).copy()
        self._neg_inv_a12 = -_inverse_2x2(self._a12, 'A12')
        self._neg_inv_b2 = -_inverse_2x2(b[2:, :], 'B2')

    def maps(self, a: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(state_map, input_map)`` for a model ``a`` with the fixed ``A12``."""
        torque_map = np.dot(self._neg_inv_a12, a[:2, :2])                    # eq. 1.13
        input_map = np.dot(self._neg_inv_b2, np.dot(a[2:, 2:], torque_map))  # eq. 1.14
        state_map = np.empty((4, 2))
        state_map[:2] = _EYE2
        state_map[2:] = torque_map
        return state_map, input_map


_EYE2 = np.eye(2)


def _inverse_2x2(m: np.ndarray, name: str) -> np.ndarray:
    """Invert a 2x2 block in closed form (a tenth of the cost of LAPACK at this size)."""
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    scale = np.abs(m).max()
    if not det or abs(det) <= 1e-14 * scale * scale:
        raise ParameterError(f'{name} is singular: {m.tolist()}')
    return np.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det


def lqr_gain(m: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """
    LQR feedback gain ``K = -R^-1 B^T M`` of eq. 1.15.

    Parameters
    ----------
    m : numpy.ndarray, shape (n, n)
        Stabilising solution of the control Riccati equation.
    b : numpy.ndarray, shape (n, m)
        Input matrix.
    r : numpy.ndarray, shape (m, m)
        Input cost, symmetric positive definite.

    Returns
    -------
    numpy.ndarray, shape (m, n)
        The gain, paper sign (the closed loop is ``A + B K``).

    """
    m = as_matrix(m, 'M')
    b = as_matrix(b, 'B', rows=m.shape[0])
    r = as_matrix(r, 'R', rows=b.shape[1], cols=b.shape[1])
    return -np.linalg.solve(r, b.T @ m)


class _GainFormula:
    """
    ``K = -R^-1 B^T M`` (eq. 1.15) or ``G = P C^T W^-1`` (eq. 1.20) for fixed ``B, R``.

    With a diagonal weight the solve is a product with the reciprocals of its diagonal, which
    is what LAPACK's ``gesv`` computes for a diagonal matrix (the triangular solve multiplies
    by the inverted pivots), so the gains equal :func:`lqr_gain` and
    :func:`alqg_ros.core.kalman.kalman_gain` (bit for bit with this numpy's OpenBLAS; to a
    rounding otherwise). A non-diagonal weight is solved as they do.
    """

    def __init__(self, left: np.ndarray, weight: np.ndarray, negate: bool) -> None:
        self._left = None if np.array_equal(left, np.eye(*left.shape)) else left.copy()
        self._weight = weight.copy()
        diagonal = np.diag(weight)
        self._reciprocal = (1.0 / diagonal)[:, None] if np.array_equal(
            weight, np.diag(diagonal)) else None
        self._negate = negate

    def gain(self, x: np.ndarray) -> np.ndarray:
        """Return ``-W^-1 left x`` (negate) or ``W^-1 left x``, shape (rows of left, n)."""
        rhs = x if self._left is None else np.dot(self._left, x)
        if self._reciprocal is not None:
            out = rhs * self._reciprocal
        else:
            out = np.linalg.solve(self._weight, rhs)
        return -out if self._negate else out


def control_law(k: np.ndarray, x_hat: np.ndarray, x_ref: np.ndarray,
                u_ref: np.ndarray) -> np.ndarray:
    """
    Tracking control ``u = K (x_hat - x_ref) + u_ref`` of eq. 1.16.

    Parameters
    ----------
    k : numpy.ndarray, shape (2, 4)
        Gain of :func:`lqr_gain`.
    x_hat : numpy.ndarray, shape (4,)
        State estimate.
    x_ref : numpy.ndarray, shape (4,)
        Steady state of :func:`tracking_feedforward`.
    u_ref : numpy.ndarray, shape (2,)
        Feedforward input of :func:`tracking_feedforward`.

    Returns
    -------
    numpy.ndarray, shape (2,)
        Motor voltages in volts.

    """
    return k @ (x_hat - x_ref) + u_ref
