"""Tests of the paper's adapter (eq. 1.23), the fixed model and the bounds."""

from alqg_ros.core.adapters import (AdapterConfig, AdapterInput, make_adapter, NoAdapter,
                                    PaperAdapter, ParameterBounds)
from alqg_ros.core.errors import ParameterError, ShapeError
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest


def _input(theta, x_hat, y):
    return AdapterInput(k=1, dt=1e-3, theta=np.asarray(theta, float),
                        x_hat=np.asarray(x_hat, float), y=np.asarray(y, float),
                        u_prev=np.zeros(2))


def test_paper_update_is_eq_1_23():
    adapter = PaperAdapter(AdapterConfig(gamma=(0.01, 0.02, 0.03)))
    theta = np.array([0.1, 6.0, 7.0])
    x_hat = np.array([2.0, 1.0, 0.5, 0.2])
    y = np.array([1.9, 1.2, 0.4, 0.3])
    out = adapter.update(_input(theta, x_hat, y))
    e_f = 0.5 * ((2.0 - 1.9) + (1.0 - 1.2))
    expected = theta + np.array([0.01 * e_f, 0.02 * 0.1, 0.03 * -0.1]) * theta
    np.testing.assert_allclose(out.theta, expected, rtol=1e-15)
    assert not out.at_lower.any() and not out.at_upper.any()


@pytest.mark.parametrize('mode, error', [('sum', 0.1 - 0.2), ('right', 0.1), ('left', -0.2)])
def test_friction_error_choices(mode, error):
    adapter = PaperAdapter(AdapterConfig(friction_error=mode))
    out = adapter.update(_input([0.1, 6.0, 6.0], [2.0, 1.0, 0, 0], [1.9, 1.2, 0, 0]))
    assert out.theta[0] == pytest.approx(0.1 + 0.01 * error * 0.1, rel=1e-14)


def test_update_that_would_go_negative_stops_on_the_lower_bound_and_says_so():
    bounds = ParameterBounds()
    adapter = PaperAdapter(AdapterConfig(gamma=(10.0, 10.0, 10.0)))
    # gamma * e = -20 would flip the sign of every estimate.
    out = adapter.update(_input([0.1, 6.0, 6.0], [0, 0, 0, 0], [2.0, 2.0, 2.0, 2.0]))
    np.testing.assert_array_equal(out.theta, bounds.lower)
    assert out.at_lower.all() and not out.at_upper.any()


def test_projection_flags_the_upper_bound_and_non_finite_values():
    bounds = ParameterBounds()
    theta, at_lower, at_upper = bounds.project(np.array([np.nan, 1e9, 3.0]))
    np.testing.assert_array_equal(theta, [bounds.lower[0], bounds.upper[1], 3.0])
    np.testing.assert_array_equal(at_lower, [True, False, False])
    np.testing.assert_array_equal(at_upper, [False, True, False])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=8, max_size=8),
       st.lists(st.floats(1e-4, 5.0), min_size=1, max_size=1))
def test_paper_estimates_never_leave_the_bounds(errors, k_f):
    bounds = ParameterBounds()
    adapter = PaperAdapter(AdapterConfig())
    theta = np.array([k_f[0], 60.0, 60.0])
    out = adapter.update(_input(theta, errors[:4], errors[4:]))
    assert np.all(np.isfinite(out.theta))
    assert np.all(out.theta >= bounds.lower) and np.all(out.theta <= bounds.upper)


def test_no_adapter_keeps_the_model():
    adapter = make_adapter(AdapterConfig(kind='none'))
    assert isinstance(adapter, NoAdapter)
    theta = np.array([0.5, 6.0, 6.0])
    out = adapter.update(_input(theta, [1, 1, 1, 1], [0, 0, 0, 0]))
    np.testing.assert_array_equal(out.theta, theta)


@pytest.mark.parametrize('kwargs, match', [
    ({'kind': 'magic'}, 'adapter.kind'),
    ({'gamma': (0.01, -0.01, 0.01)}, 'adapter.gamma'),
    ({'gamma': (0.01, 0.01)}, 'adapter.gamma'),
    ({'friction_error': 'max'}, 'friction_error'),
])
def test_bad_adapter_configurations_are_refused(kwargs, match):
    with pytest.raises((ParameterError, ShapeError), match=match):
        make_adapter(AdapterConfig(**kwargs))


@pytest.mark.parametrize('lower, upper', [
    ([0.0, 0.1, 0.1], [5.0, 2000.0, 2000.0]),
    ([1e-4, 0.1, 0.1], [5.0, 0.05, 2000.0]),
])
def test_bad_bounds_are_refused(lower, upper):
    with pytest.raises(ParameterError, match='lower < upper'):
        ParameterBounds(lower=np.array(lower), upper=np.array(upper))
