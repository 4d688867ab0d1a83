"""Tests of the integral action, the voltage limit and the anti-windup of the controller."""

import math

from alqg_ros.core.adapters import AdapterConfig
from alqg_ros.core.controller import AdaptiveLqgController, ControllerConfig
from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import DEFAULT_CONSTANTS, NOMINAL_THETA
from alqg_ros.core.plant import Plant, PlantConfig
import numpy as np
import pytest


WRONG_MODEL = np.array([0.5, 2.0 * math.pi, 2.0 * math.pi])   # section 2.2's uncertain model


def _run(steps, setpoint, **options):
    """Run the closed loop on the nominal plant with a constant set-point; return the steps."""
    options.setdefault('adapter', AdapterConfig(kind='none'))
    options.setdefault('theta0', WRONG_MODEL)
    controller = AdaptiveLqgController(ControllerConfig(**options))
    plant = Plant(PlantConfig())
    out = []
    for _ in range(steps):
        y = plant.measure()
        step = controller.step(y, np.asarray(setpoint, dtype=float))
        out.append((y, step))
        plant.step(step.u)
    return out


def test_defaults_are_off_and_reported_as_such():
    config = ControllerConfig()
    assert config.integral_action is False and config.voltage_limit is None
    steps = _run(20, (2.0, 2.0))
    for _, step in steps:
        np.testing.assert_array_equal(step.u, step.u_unsaturated)
        assert not step.saturated.any()
        np.testing.assert_array_equal(step.integral, np.zeros(2))
        assert step.integral_gain is None


def test_explicitly_off_options_change_nothing():
    # The paper's path must be the same to the bit whatever the inactive options say.
    base = _run(200, (2.0, 1.0), adapter=AdapterConfig(kind='paper'))
    off = _run(200, (2.0, 1.0), adapter=AdapterConfig(kind='paper'), integral_action=False,
               voltage_limit=None, anti_windup='back_calculation', integral_weight=(1.0, 2.0))
    for (_, a), (_, b) in zip(base, off):
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.theta, b.theta)


def test_integral_action_removes_steady_state_error_of_the_wrong_model():
    # With the wrong fixed model the feedforward (eqs. 1.13-1.14) is wrong and a constant
    # error remains; the integrator of a stable augmented loop can only rest where the
    # measured error is zero.
    plain = _run(1500, (2.0, 1.0))
    integral = _run(1500, (2.0, 1.0), integral_action=True)
    err_plain = np.abs(plain[-1][0][:2] - (2.0, 1.0))
    err_integral = np.abs(integral[-1][0][:2] - (2.0, 1.0))
    assert err_plain.max() > 1e-2                 # the problem exists
    assert np.all(err_integral < 1e-3 * err_plain.max())
    assert integral[-1][1].integral_gain.shape == (2, 2)


@pytest.mark.parametrize('limit', [12.0, 3.0])
def test_voltage_limit_is_respected_and_reported(limit):
    for _, step in _run(300, (2.0, 1.0), voltage_limit=limit):
        assert np.all(np.abs(step.u) <= limit)
        np.testing.assert_array_equal(step.saturated, np.abs(step.u_unsaturated) > limit)
        np.testing.assert_array_equal(step.u, np.clip(step.u_unsaturated, -limit, limit))
    assert any(step.saturated.any() for _, step in _run(5, (2.0, 1.0), voltage_limit=limit))


def test_anti_windup_limits_the_integrator():
    # 2 rad/s needs k_f k_bw omega / k_g = 13.1 V at the truth: unreachable at 12 V, so the
    # right wheel's error never vanishes. Without anti-windup its integral grows all the
    # time; with clamping it stops growing while the command is saturated.
    limit = 12.0
    reachable = limit * DEFAULT_CONSTANTS.k_g / (NOMINAL_THETA[0] * NOMINAL_THETA[1])
    assert reachable < 2.0
    options = {'theta0': NOMINAL_THETA, 'integral_action': True, 'voltage_limit': limit}
    runs = {scheme: _run(1000, (2.0, 1.0), anti_windup=scheme, **options)
            for scheme in ('none', 'clamp', 'back_calculation')}
    z = {scheme: np.array([s.integral for _, s in steps]) for scheme, steps in runs.items()}
    grow = abs(z['none'][-1, 0]) - abs(z['none'][500, 0])
    assert grow > 0.5 * 0.5 * (2.0 - reachable)   # about error x time: it winds up
    for scheme in ('clamp', 'back_calculation'):
        assert abs(z[scheme][-1, 0] - z[scheme][500, 0]) < 0.1 * grow
        assert np.max(np.abs(z[scheme][:, 0])) < 0.5 * np.max(np.abs(z['none'][:, 0]))
    # the wheel holds its reachable limit either way
    assert runs['clamp'][-1][0][0] == pytest.approx(reachable, rel=0.02)


@pytest.mark.parametrize('field, value, error', [
    ('voltage_limit', 0.0, ParameterError), ('voltage_limit', -12.0, ParameterError),
    ('voltage_limit', float('nan'), ParameterError), ('voltage_limit', '12', InputTypeError),
    ('anti_windup', 'saturate', ParameterError), ('anti_windup_time', 0.0, ParameterError),
    ('integral_weight', (1.0, -1.0), ParameterError), ('integral_action', 'yes', InputTypeError),
])
def test_bad_values_raise(field, value, error):
    with pytest.raises(error):
        ControllerConfig(**{field: value})
