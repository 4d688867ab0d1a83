"""Tests of the RLS adapter (alqg_ros.core.rls_adapter): convergence, bounds, no excitation."""

import math

from alqg_ros.core.adapters import AdapterConfig, AdapterInput, make_adapter, ParameterBounds
from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import NOMINAL_THETA
from alqg_ros.core.plant import Plant, PlantConfig
from alqg_ros.core.rls_adapter import RlsAdapter, RlsOptions
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest


#: Sensor noise at the covariances of eq. 1.22 (std = sqrt(diag W)).
PAPER_NOISE = (math.sqrt(2e-4), math.sqrt(2e-4), 1e-2, 1e-2)
WRONG_START = np.array([0.1, 2.0 * math.pi, 2.0 * math.pi])


def _drive(adapter, plant, theta, inputs, hold=20, seed=0):
    """Run the adapter on measurements of ``plant`` under a held random input; yield outputs."""
    rng = np.random.default_rng(seed)
    y_prev, u_prev, u = None, np.zeros(2), np.zeros(2)
    for k in range(inputs):
        y = plant.measure()
        out = adapter.update(AdapterInput(k=k, dt=plant.config.dt, theta=theta, x_hat=y, y=y,
                                          u_prev=u_prev, y_prev=y_prev))
        theta = out.theta
        yield k, out
        if k % hold == 0:
            u = rng.uniform(-50.0, 50.0, 2)
        plant.step(u)
        y_prev, u_prev = y, u


def _rls(**options):
    return RlsAdapter(AdapterConfig(kind='rls', options=options))


def test_make_adapter_builds_rls():
    adapter = make_adapter(AdapterConfig(kind='rls'))
    assert isinstance(adapter, RlsAdapter)
    assert adapter.name == 'rls'


def test_converges_on_excited_plant_from_the_papers_wrong_start():
    # Held random voltages of +-50 V (the closed loop's edges ask for hundreds) excite both
    # equations. The trapezoidal regressors are biased by about k_bw dt / 6 = 1 % at most,
    # so after 600 steps every estimate must be within 2 % of the truth.
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0)))
    adapter = _rls()
    adapter.reset(WRONG_START)
    theta = None
    for k, out in _drive(adapter, plant, WRONG_START.copy(), 600):
        theta = out.theta
    relative = np.abs(theta - NOMINAL_THETA) / NOMINAL_THETA
    assert np.all(relative < 0.02), relative
    assert np.all(adapter.updates > 0)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_bounds_never_left_and_finite_under_heavy_noise(seed):
    # Ten times the noise of eq. 1.22: regressors are mostly noise, estimates must still stay
    # finite and inside the bounds at every step, and the covariance below its upper bound.
    bounds = ParameterBounds()
    noise = tuple(10.0 * s for s in PAPER_NOISE)
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0), sensor_noise_std=noise, seed=seed))
    adapter = _rls()
    adapter.reset(WRONG_START)
    max_var = np.square(adapter.options.max_std)
    for k, out in _drive(adapter, plant, WRONG_START.copy(), 1500, seed=seed):
        assert np.all(np.isfinite(out.theta))
        assert np.all(out.theta >= bounds.lower) and np.all(out.theta <= bounds.upper)
        assert np.all(adapter.covariance <= max_var * (1.0 + 1e-12))


_FINITE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(y=st.lists(_FINITE, min_size=4, max_size=4),
       y_prev=st.lists(_FINITE, min_size=4, max_size=4),
       u=st.lists(_FINITE, min_size=2, max_size=2),
       theta=st.tuples(st.floats(1e-4, 5.0), st.floats(0.1, 2000.0), st.floats(0.1, 2000.0)))
def test_any_finite_input_gives_estimates_in_bounds(y, y_prev, u, theta):
    bounds = ParameterBounds()
    adapter = _rls()
    out = adapter.update(AdapterInput(k=1, dt=1e-3, theta=np.array(theta), x_hat=np.zeros(4),
                                      y=np.array(y), u_prev=np.array(u),
                                      y_prev=np.array(y_prev)))
    assert np.all(np.isfinite(out.theta))
    assert np.all(out.theta >= bounds.lower) and np.all(out.theta <= bounds.upper)
    assert np.all(np.isfinite(adapter.covariance))


def test_projection_is_reported():
    # A torque that grows with no command is explained by a negative bandwidth: the update
    # leaves the bounds and must be projected onto the lower bound and flagged.
    adapter = _rls()
    theta = NOMINAL_THETA.copy()
    y_prev = np.array([1.0, 1.0, 0.1, 0.1])
    y = np.array([1.0, 1.0, 0.5, 0.5])
    out = adapter.update(AdapterInput(k=1, dt=1e-3, theta=theta, x_hat=y, y=y,
                                      u_prev=np.zeros(2), y_prev=y_prev))
    assert out.at_lower[1] and out.at_lower[2]
    assert out.theta[1] == ParameterBounds().lower[1]


def test_first_step_without_previous_measurement_keeps_theta():
    adapter = _rls()
    y = np.array([2.1, 1.5, 0.0, 0.0])
    out = adapter.update(AdapterInput(k=0, dt=1e-3, theta=WRONG_START, x_hat=y, y=y,
                                      u_prev=np.zeros(2), y_prev=None))
    np.testing.assert_array_equal(out.theta, WRONG_START)


def test_no_excitation_at_rest_no_drift_no_windup():
    # Robot at rest, no command: every regressor is zero, so the dead zone skips every step
    # and neither the estimates nor the information (no forgetting either) change.
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0)))
    adapter = _rls()
    adapter.reset(WRONG_START)
    p0 = adapter.covariance
    theta = WRONG_START.copy()
    y_prev = None
    for k in range(1000):
        y = plant.measure()
        out = adapter.update(AdapterInput(k=k, dt=1e-3, theta=theta, x_hat=y, y=y,
                                          u_prev=np.zeros(2), y_prev=y_prev))
        theta = out.theta
        plant.step(np.zeros(2))
        y_prev = y
    np.testing.assert_array_equal(theta, WRONG_START)
    np.testing.assert_array_equal(adapter.covariance, p0)
    assert np.all(adapter.dead_zone_skips == 999)


def test_no_excitation_at_rest_with_noise_stays_bounded():
    # At rest with the noise of eq. 1.22 a few noise samples pass the torque dead zone (2
    # standard deviations); the covariance must stay under its bound and the estimates in
    # bounds and finite.
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0), sensor_noise_std=PAPER_NOISE, seed=4))
    adapter = _rls()
    adapter.reset(NOMINAL_THETA)
    bounds = ParameterBounds()
    theta = NOMINAL_THETA.copy()
    y_prev = None
    for k in range(2000):
        y = plant.measure()
        out = adapter.update(AdapterInput(k=k, dt=1e-3, theta=theta, x_hat=y, y=y,
                                          u_prev=np.zeros(2), y_prev=y_prev))
        theta = out.theta
        assert np.all(adapter.covariance <= np.square(adapter.options.max_std) * (1 + 1e-12))
        plant.step(np.zeros(2))
        y_prev = y
    assert np.all(np.isfinite(theta))
    assert np.all((theta >= bounds.lower) & (theta <= bounds.upper))
    # the wheel-rate dead zone (0.05 rad/s, 3.5 sigma of the rate regressor) holds k_f
    assert adapter.dead_zone_skips[0] > 0.99 * 1999


def test_constant_input_steady_state_does_not_drift():
    # Constant command at equilibrium: the regressors are constant and non-zero (a scalar
    # parameter is identifiable from one equilibrium), so an estimate started at the truth
    # stays there and the covariance settles at (1 - lambda) s^2 / |phi|^2, below its bound.
    u = np.array([6.0, 4.0])
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0)))
    for _ in range(3000):  # settle: slowest pole k_f / (d1 + d2) = 16 /s
        plant.step(u)
    adapter = _rls()
    adapter.reset(NOMINAL_THETA)
    theta = NOMINAL_THETA.copy()
    y_prev = None
    history = []
    for k in range(2000):
        y = plant.measure()
        out = adapter.update(AdapterInput(k=k, dt=1e-3, theta=theta, x_hat=y, y=y,
                                          u_prev=u, y_prev=y_prev))
        theta = out.theta
        history.append(adapter.covariance)
        plant.step(u)
        y_prev = y
    assert np.all(np.abs(theta - NOMINAL_THETA) / NOMINAL_THETA < 1e-3)
    history = np.array(history)
    assert np.all(history[-1] <= np.square(adapter.options.max_std))
    np.testing.assert_allclose(history[-1], history[-100], rtol=1e-6)  # settled, not growing


@pytest.mark.parametrize('options', [
    {'forgetting': 0.0}, {'forgetting': 1.5}, {'forgetting': float('nan')},
    {'initial_std': [-1.0, 1.0, 1.0]}, {'initial_std': 0.0},
    {'max_std': [0.1, 100.0, 100.0]},          # below initial_std
    {'noise_std': [0.0, 1.0]}, {'dead_zone': [-0.1, 0.0]},
    {'forgetting_factor': 0.9},                # unknown key
])
def test_bad_options_raise_parameter_error(options):
    with pytest.raises(ParameterError):
        AdapterConfig(kind='rls', options=options)


def test_bad_option_types_raise():
    with pytest.raises(InputTypeError):
        RlsOptions(forgetting='0.9')
    with pytest.raises(InputTypeError):
        RlsOptions.from_mapping([('forgetting', 0.9)])


def test_options_of_other_kinds_are_not_checked_as_rls():
    AdapterConfig(kind='paper', options={'whatever': 1})


def test_positive_bandwidth_sign_is_refused():
    from alqg_ros.core.model import RobotConstants
    with pytest.raises(ParameterError):
        RlsAdapter(AdapterConfig(kind='rls'), RobotConstants(bandwidth_sign=1.0))
