"""Tests of LQR reference tracking (eqs. 1.12-1.18) with closed-form and independent oracles."""

import math

from alqg_ros.core.errors import ParameterError, ShapeError
from alqg_ros.core.lqr import control_law, lqr_gain, PAPER_Q, PAPER_R, tracking_feedforward
from alqg_ros.core.model import input_matrix, NOMINAL_THETA, system_matrices
from alqg_ros.core.riccati import solve_care
import control
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest


def test_scalar_lqr_matches_the_closed_form():
    # x' = a x + b u, cost q x^2 + r u^2: m = r (a + sqrt(a^2 + b^2 q / r)) / b^2, k = -b m / r.
    a, b, q, r = -2.0, 0.5, 3.0, 0.1
    m = solve_care(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]])).X
    m_exact = r * (a + math.sqrt(a * a + b * b * q / r)) / (b * b)
    assert m[0, 0] == pytest.approx(m_exact, rel=1e-12)
    k = lqr_gain(m, np.array([[b]]), np.array([[r]]))
    assert k[0, 0] == pytest.approx(-b * m_exact / r, rel=1e-12)
    # The closed loop a + b k is -sqrt(a^2 + b^2 q / r).
    assert a + b * k[0, 0] == pytest.approx(-math.sqrt(a * a + b * b * q / r), rel=1e-12)


@pytest.mark.parametrize('theta', [NOMINAL_THETA, [0.1, 2 * math.pi, 2 * math.pi],
                                   [0.5, 2 * math.pi, 3 * math.pi]])
def test_paper_gain_matches_python_control(theta):
    a, b = system_matrices(theta)
    m = solve_care(a, b, PAPER_Q, PAPER_R).X
    ours = lqr_gain(m, b, PAPER_R)
    theirs, _, _ = control.lqr(a, b, PAPER_Q, PAPER_R)
    # python-control returns K for u = -K x; the paper's K carries the minus sign (eq. 1.15).
    np.testing.assert_allclose(ours, -np.asarray(theirs), rtol=1e-8, atol=1e-8)
    assert np.all(np.linalg.eigvals(a + b @ ours).real < 0)


@settings(max_examples=40, deadline=None)
@given(k_f=st.floats(1e-4, 5.0), k_bw_r=st.floats(0.1, 2000.0), k_bw_l=st.floats(0.1, 2000.0),
       r_right=st.floats(-5.0, 5.0), r_left=st.floats(-5.0, 5.0))
def test_feedforward_is_the_closed_form_equilibrium(k_f, k_bw_r, k_bw_l, r_right, r_left):
    a, b = system_matrices([k_f, k_bw_r, k_bw_l])
    r = np.array([r_right, r_left])
    x_ref, u_ref = tracking_feedforward(a, b, r)
    # Eq. 1.13 gives the torques that balance friction, eq. 1.14 the voltage that holds them.
    np.testing.assert_allclose(x_ref[2:], k_f * r, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(u_ref, np.array([k_bw_r, k_bw_l]) * k_f * r / 0.5,
                               rtol=1e-9, atol=1e-9)
    # It is an equilibrium of the model.
    np.testing.assert_allclose(a @ x_ref + b @ u_ref, 0.0, atol=1e-9 * (1 + np.abs(u_ref).max()))


def test_control_law_is_eq_1_16():
    k = np.arange(8.0).reshape(2, 4)
    x_hat = np.array([1.0, 2.0, 3.0, 4.0])
    x_ref = np.array([0.5, 0.5, 0.5, 0.5])
    u_ref = np.array([10.0, -10.0])
    np.testing.assert_allclose(control_law(k, x_hat, x_ref, u_ref),
                               k @ (x_hat - x_ref) + u_ref)


def test_feedforward_rejects_bad_inputs():
    a, b = system_matrices(NOMINAL_THETA)
    with pytest.raises(ShapeError, match='x1_ref'):
        tracking_feedforward(a, b, [1.0, 2.0, 3.0])
    coupled = a.copy()
    coupled[2, 0] = 1.0
    with pytest.raises(ParameterError, match='A21'):
        tracking_feedforward(coupled, b, [1.0, 1.0])
    with pytest.raises(ShapeError, match='B'):
        tracking_feedforward(a, input_matrix()[:3], [1.0, 1.0])


def test_gain_rejects_mismatched_shapes():
    with pytest.raises(ShapeError, match='R'):
        lqr_gain(np.eye(4), input_matrix(), np.eye(3))
    with pytest.raises(ShapeError, match='B'):
        lqr_gain(np.eye(4), np.ones((3, 2)), np.eye(2))
