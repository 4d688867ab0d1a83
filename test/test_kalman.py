"""Tests of the Kalman filter (eqs. 1.19-1.22) and its discretisation."""

import math

from alqg_ros.core.errors import ParameterError, ShapeError
from alqg_ros.core.kalman import discretise_observer, kalman_gain, PAPER_W
from alqg_ros.core.model import C_MATRIX, NOMINAL_THETA, system_matrices
from alqg_ros.core.riccati import solve_care
import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp


def _filter_gain(a, q, w):
    p = solve_care(a.T, C_MATRIX.T, q, w).X
    return p, kalman_gain(p, C_MATRIX, w)


def test_scalar_kalman_matches_the_closed_form():
    # x' = a x + v, y = x + e: p = w (a + sqrt(a^2 + q / w)), g = p / w, pole -sqrt(a^2 + q / w).
    a, q, w = -3.0, 1.0, 2e-4
    p = solve_care(np.array([[a]]), np.array([[1.0]]), np.array([[q]]), np.array([[w]])).X
    p_exact = w * (a + math.sqrt(a * a + q / w))
    assert p[0, 0] == pytest.approx(p_exact, rel=1e-10)
    g = kalman_gain(p, np.array([[1.0]]), np.array([[w]]))
    assert g[0, 0] == pytest.approx(p_exact / w, rel=1e-10)
    assert a - g[0, 0] == pytest.approx(-math.sqrt(a * a + q / w), rel=1e-10)


@pytest.mark.parametrize('theta', [NOMINAL_THETA, [0.1, 2 * math.pi, 2 * math.pi]])
def test_paper_kalman_gain_matches_python_control(theta):
    a, b = system_matrices(theta)
    _, g = _filter_gain(a, np.eye(4), PAPER_W)
    theirs, _, _ = control.lqe(a, np.eye(4), C_MATRIX, np.eye(4), PAPER_W)
    np.testing.assert_allclose(g, np.asarray(theirs), rtol=1e-8, atol=1e-8)
    assert np.all(np.linalg.eigvals(a - g @ C_MATRIX).real < 0)


def test_zoh_observer_equals_the_integrated_ode_with_held_inputs():
    a, b = system_matrices([0.1, 2 * math.pi, 3 * math.pi])
    _, g = _filter_gain(a, np.eye(4), PAPER_W)
    dt = 1e-3
    x0 = np.array([2.1, 1.5, 0.01, -0.02])
    u = np.array([12.0, -3.0])
    y = np.array([2.0, 1.6, 0.03, 0.0])
    matrices = discretise_observer(a, b, g, C_MATRIX, dt, 'zoh')

    def rhs(_, x):
        return a @ x + b @ u - g @ (C_MATRIX @ x - y)  # eq. 1.19

    exact = solve_ivp(rhs, (0.0, dt), x0, rtol=1e-12, atol=1e-14).y[:, -1]
    np.testing.assert_allclose(matrices.propagate(x0, u, y), exact, rtol=1e-9, atol=1e-12)


def test_euler_observer_is_one_forward_step():
    a, b = system_matrices(NOMINAL_THETA)
    g = np.eye(4) * 50.0
    dt = 1e-3
    x0, u, y = np.ones(4), np.array([1.0, 2.0]), np.zeros(4)
    matrices = discretise_observer(a, b, g, C_MATRIX, dt, 'euler')
    expected = x0 + dt * (a @ x0 + b @ u - g @ (x0 - y))
    np.testing.assert_allclose(matrices.propagate(x0, u, y), expected, rtol=1e-14)


def test_discretisation_rejects_bad_inputs():
    a, b = system_matrices(NOMINAL_THETA)
    with pytest.raises(ParameterError, match='discretisation'):
        discretise_observer(a, b, np.eye(4), C_MATRIX, 1e-3, 'tustin')
    with pytest.raises(ParameterError, match='dt'):
        discretise_observer(a, b, np.eye(4), C_MATRIX, -1e-3)
    with pytest.raises(ShapeError, match='G'):
        discretise_observer(a, b, np.eye(3), C_MATRIX, 1e-3)
    with pytest.raises(ShapeError, match='W'):
        kalman_gain(np.eye(4), C_MATRIX, np.eye(2))
