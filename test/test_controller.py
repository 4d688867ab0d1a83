"""Tests of the adaptive LQG controller step (the order of docs/architecture.md)."""

import math

from alqg_ros.core.adapters import AdapterConfig
from alqg_ros.core.controller import AdaptiveLqgController, ControllerConfig
from alqg_ros.core.errors import NonFiniteError, ParameterError, RiccatiError, ShapeError
from alqg_ros.core.model import NOMINAL_THETA, system_matrices
import numpy as np
import pytest
from scipy.linalg import expm


DT = 1e-3
X0 = np.array([2.1, 1.5, 0.0, 0.0])


def _exact_plant(theta):
    """Exact zero-order-hold discretisation of the true model."""
    a, b = system_matrices(theta)
    augmented = np.zeros((6, 6))
    augmented[:4, :4] = a
    augmented[:4, 4:] = b
    block = expm(augmented * DT)
    return block[:4, :4], block[:4, 4:]


def _run(config, steps, set_point=(2.0, 1.0), truth=NOMINAL_THETA):
    phi, gamma = _exact_plant(truth)
    controller = AdaptiveLqgController(config)
    x = X0.copy()
    steps_out = []
    for _ in range(steps):
        step = controller.step(x, np.array(set_point))
        steps_out.append(step)
        x = phi @ x + gamma @ step.u
    return controller, x, steps_out


def test_known_model_tracks_the_set_point_without_error():
    config = ControllerConfig(theta0=NOMINAL_THETA, adapter=AdapterConfig(kind='none'))
    _, x, steps = _run(config, 300)
    np.testing.assert_allclose(x[:2], [2.0, 1.0], atol=1e-6)
    # Torques settle at the friction-balancing value of eq. 1.13.
    np.testing.assert_allclose(x[2:], 0.0522 * np.array([2.0, 1.0]), atol=1e-6)
    np.testing.assert_array_equal(steps[-1].theta, NOMINAL_THETA)


def test_wrong_fixed_model_leaves_a_steady_state_error():
    config = ControllerConfig(theta0=np.array([0.5, 2 * math.pi, 2 * math.pi]),
                              adapter=AdapterConfig(kind='none'))
    _, x, _ = _run(config, 500)
    assert np.all(np.abs(x[:2] - [2.0, 1.0]) > 0.1)


def test_paper_adapter_moves_the_model_toward_the_truth():
    config = ControllerConfig()  # the paper's adapted experiment: k_f = 0.1, k_bw = 2 pi
    _, x, steps = _run(config, 500)
    error_before = np.abs(config.theta0 - NOMINAL_THETA)
    error_after = np.abs(steps[-1].theta - NOMINAL_THETA)
    assert np.all(error_after < error_before)
    assert np.all(np.abs(x[:2] - [2.0, 1.0]) < 0.1)


def test_step_follows_the_documented_order():
    controller = AdaptiveLqgController(ControllerConfig())
    first = controller.step(X0, np.array([2.0, 2.0]))
    # The observer starts at the first measurement, so eq. 1.23 sees no error at step 0.
    np.testing.assert_array_equal(first.x_hat, X0)
    np.testing.assert_array_equal(first.theta, controller.config.theta0)
    np.testing.assert_array_equal(first.u, first.lqr_gain @ (first.x_hat - first.x_ref)
                                  + first.u_ref)
    y1 = np.array([2.05, 1.55, 0.1, 0.1])
    second = controller.step(y1, np.array([2.0, 2.0]))
    assert second.k == 1
    np.testing.assert_array_equal(second.prediction_error, second.x_hat - y1)
    gamma = np.asarray(controller.config.adapter.gamma)
    e = second.prediction_error
    drive = np.array([0.5 * (e[0] + e[1]), e[2], e[3]])
    np.testing.assert_allclose(second.theta, first.theta * (1 + gamma * drive), rtol=1e-14)


def test_runs_are_deterministic_to_the_bit():
    _, x1, s1 = _run(ControllerConfig(), 200)
    _, x2, s2 = _run(ControllerConfig(), 200)
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(np.array([s.u for s in s1]), np.array([s.u for s in s2]))


@pytest.mark.parametrize('y, r, error', [
    ([1.0, 2.0, 3.0], [1.0, 1.0], ShapeError),
    ([1.0, float('nan'), 0.0, 0.0], [1.0, 1.0], NonFiniteError),
    ([1.0, 1.0, 0.0, 0.0], [1.0, float('inf')], NonFiniteError),
    ([1.0, 1.0, 0.0, 0.0], [1.0], ShapeError),
])
def test_bad_inputs_are_refused_and_change_nothing(y, r, error):
    controller = AdaptiveLqgController()
    controller.step(X0, np.array([2.0, 2.0]))
    theta = controller.theta
    with pytest.raises(error):
        controller.step(y, r)
    assert controller.k == 1
    np.testing.assert_array_equal(controller.theta, theta)


class _FailingSolver:
    """A Riccati solver that has no solution to offer (as for an unstabilisable model)."""

    def reset(self):
        pass

    def solve(self, a, b):
        raise RiccatiError('no stabilising solution (test)')


def test_riccati_failure_keeps_the_last_good_gains_and_is_flagged():
    controller = AdaptiveLqgController()
    first = controller.step(X0, np.array([2.0, 2.0]))
    controller.design_path.designer._lqr_solver = _FailingSolver()
    second = controller.step(X0 + 0.05, np.array([2.0, 2.0]))
    assert second.riccati_failed and not first.riccati_failed
    np.testing.assert_array_equal(second.lqr_gain, first.lqr_gain)
    assert not np.array_equal(second.theta, first.theta)  # the estimate itself moved on


@pytest.mark.parametrize('kwargs, match', [
    ({'dt': 0.0}, 'dt'),
    ({'theta0': np.array([0.1, -1.0, 1.0])}, 'theta0'),
    ({'q': np.array([[1.0, 2.0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])},
     'symmetric'),
    ({'r': np.diag([1e-4, 0.0])}, 'positive definite'),
    ({'w': np.eye(3)}, 'w'),
    ({'observer_discretisation': 'rk4'}, 'observer_discretisation'),
    ({'initial_estimate': 'guess'}, 'initial_estimate'),
    ({'adapter': 'paper'}, 'AdapterConfig'),
])
def test_bad_configurations_are_refused(kwargs, match):
    with pytest.raises((ParameterError, ShapeError), match=match):
        ControllerConfig(**kwargs)


def test_zero_initial_estimate_and_reset():
    controller = AdaptiveLqgController(ControllerConfig(initial_estimate='zero'))
    first = controller.step(X0, np.array([2.0, 2.0]))
    np.testing.assert_array_equal(first.x_hat, np.zeros(4))
    controller.reset()
    assert controller.k == 0
    measured = AdaptiveLqgController(ControllerConfig())
    with pytest.raises(ParameterError, match='y0'):
        measured.reset()


def test_set_adapter_keeps_the_estimates_and_refuses_bad_configurations():
    controller = AdaptiveLqgController()
    controller.step(X0, np.array([2.0, 2.0]))
    controller.step(X0 + 0.05, np.array([2.0, 2.0]))
    theta = controller.theta
    controller.set_adapter(AdapterConfig(gamma=(0.0, 0.0, 0.0)))
    controller.step(X0 - 0.05, np.array([2.0, 2.0]))
    np.testing.assert_array_equal(controller.theta, theta)  # zero gains freeze the estimates
    with pytest.raises(ParameterError, match='adapter.kind'):
        controller.set_adapter(AdapterConfig(kind='magic'))
    with pytest.raises(ParameterError, match='AdapterConfig'):
        controller.set_adapter({'gamma': 0.1})
    assert controller.config.adapter.gamma == (0.0, 0.0, 0.0)
