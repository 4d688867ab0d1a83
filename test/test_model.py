"""Tests of the wheel and motor model (eqs. 1.2-1.11)."""

import math

from alqg_ros.core.errors import InputTypeError, NonFiniteError, ParameterError, ShapeError
from alqg_ros.core.model import (body_twist, DEFAULT_CONSTANTS, input_matrix, NOMINAL_THETA,
                                 RobotConstants, system_matrices, wheel_rates_from_twist)
import numpy as np
import pytest


def test_inertia_terms_follow_eqs_1_4_to_1_7():
    c = DEFAULT_CONSTANTS
    i_b = 2.5 * 0.25 ** 2 / 8.0
    i_w = 0.05 * 0.05 ** 2 / 2.0
    assert c.body_inertia == pytest.approx(i_b)
    assert c.wheel_inertia == pytest.approx(i_w)
    assert c.d1 == pytest.approx(2.5 * 0.05 ** 2 / 4 + i_b * 0.05 ** 2 / 0.25 ** 2 + i_w)
    assert c.d2 == pytest.approx(2.5 * 0.05 ** 2 / 4 - i_b * 0.05 ** 2 / 0.25 ** 2)


def test_system_matrices_have_the_block_structure_of_eq_1_9():
    a, b = system_matrices(NOMINAL_THETA)
    l_matrix = DEFAULT_CONSTANTS.inertia_matrix
    # L times the wheel rows gives [-k_f I, I] (eq. 1.2-1.3 solved for the accelerations).
    np.testing.assert_allclose(l_matrix @ a[:2, :2], -0.0522 * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(l_matrix @ a[:2, 2:], np.eye(2), atol=1e-12)
    np.testing.assert_array_equal(a[2:, :2], np.zeros((2, 2)))
    np.testing.assert_allclose(np.diag(a[2:, 2:]), [-20 * math.pi, -20 * math.pi])
    np.testing.assert_array_equal(b, input_matrix())
    np.testing.assert_array_equal(b[2:, :], 0.5 * np.eye(2))
    # Stable open loop for positive parameters.
    assert np.all(np.linalg.eigvals(a).real < 0)


def test_bandwidth_sign_of_the_text_of_eq_1_8_is_available():
    a, _ = system_matrices(NOMINAL_THETA, RobotConstants(bandwidth_sign=1.0))
    np.testing.assert_allclose(np.diag(a[2:, 2:]), [20 * math.pi, 20 * math.pi])


@pytest.mark.parametrize('theta, error', [
    ([0.05, 1.0], ShapeError),
    ([[0.05, 1.0, 1.0]], ShapeError),
    ([float('nan'), 1.0, 1.0], NonFiniteError),
    ([0.05, -1.0, 1.0], ParameterError),
    ('abc', InputTypeError),
])
def test_system_matrices_reject_bad_parameters(theta, error):
    with pytest.raises(error) as info:
        system_matrices(theta)
    assert 'theta' in str(info.value)


def test_constants_are_checked():
    with pytest.raises(ParameterError, match='m_b'):
        RobotConstants(m_b=-1.0)
    with pytest.raises(ParameterError, match='bandwidth_sign'):
        RobotConstants(bandwidth_sign=0.5)


def test_body_twist_round_trip():
    rates = wheel_rates_from_twist(0.3, -0.7)
    linear, angular = body_twist(rates)
    assert linear == pytest.approx(0.3)
    assert angular == pytest.approx(-0.7)
    # Equal wheel rates drive straight ahead at r * omega.
    assert body_twist([2.0, 2.0]) == pytest.approx((0.1, 0.0))
