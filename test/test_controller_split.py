"""Tests of the split step: slow path (adapter, design), fast path (control law, observer)."""

import dataclasses

from alqg_ros.core.controller import (AdaptiveLqgController, check_step_inputs,
                                      ControllerConfig, ControlPath)
from alqg_ros.core.design import DesignPath, INITIAL_DESIGN_STEP
from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments.scenario_file import load_scenario
import numpy as np
import pytest


X0 = np.array([2.1, 1.5, 0.0, 0.0])


def _measurements(n, seed=3):
    """Return measurements around X0, deterministic (the controller runs open loop on them)."""
    rng = np.random.default_rng(seed)
    return [X0 + 0.05 * rng.standard_normal(4) for _ in range(n)]


def _set_point(k):
    return np.array([2.0, 2.0]) if (k // 50) % 2 == 0 else np.array([1.0, 1.0])


def test_paths_composed_by_hand_equal_the_controller_to_the_bit():
    config = ControllerConfig()
    controller = AdaptiveLqgController(config)
    path = DesignPath(config)
    control = ControlPath(config)
    ys = _measurements(200)
    design = None
    for k, y in enumerate(ys):
        if k == 0:
            design = path.reset()
            control.reset(control.initial_estimate(y))
        adapted = path.adapt(control.k, control.x_hat, y, control.u_prev, control.y_prev)
        if not np.array_equal(adapted.theta, design.theta):  # x_hat_0 = y_0: no change at 0
            design = path.design(control.k)
        mine = control.act(design, y, _set_point(k), adapted.theta, adapted.at_lower,
                           adapted.at_upper, design.fallback)
        theirs = controller.step(y, _set_point(k))
        assert theirs.design_step == (k if k else INITIAL_DESIGN_STEP)
        for name in ('u', 'x_hat', 'theta', 'lqr_gain', 'kalman_gain'):
            np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), name)


def test_a_design_is_immutable_and_carries_its_estimates():
    controller = AdaptiveLqgController()
    controller.step(X0, np.array([2.0, 2.0]))
    step = controller.step(X0 + 0.1, np.array([2.0, 2.0]))
    design = controller.design
    assert design.source_step == step.k == 1
    np.testing.assert_array_equal(design.theta, step.theta)
    with pytest.raises(AttributeError):
        design.lqr_gain = np.zeros((2, 4))
    for array in (design.theta, design.a, design.lqr_gain, design.kalman_gain,
                  design.observer.phi, design.observer.gamma_u, design.observer.gamma_y,
                  design.state_map, design.input_map):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_design_delay_acts_with_the_design_of_d_steps_before():
    delay = 4
    controller = AdaptiveLqgController(ControllerConfig(design_delay=delay))
    steps = [controller.step(y, _set_point(k)) for k, y in enumerate(_measurements(60))]
    for step in steps:
        # step 0 leaves theta0 unchanged (x_hat_0 = y_0), so the first new design is step 1's
        expected = step.k - delay if step.k > delay else INITIAL_DESIGN_STEP
        assert step.design_step == expected
    # the first d commands use the gains of theta0, then those of the adapted estimates
    reference = DesignPath(ControllerConfig()).reset()
    np.testing.assert_array_equal(steps[delay].lqr_gain, reference.lqr_gain)
    assert not np.array_equal(steps[delay + 1].lqr_gain, reference.lqr_gain)


def test_design_delay_changes_the_run_and_zero_is_the_per_step_design():
    scenario = load_scenario('adapted')
    short = dataclasses.replace(scenario, duration=0.05)
    base = run_offline(short)
    zero = run_offline(dataclasses.replace(short, controller=dataclasses.replace(
        short.controller, design_delay=0)))
    delayed = run_offline(dataclasses.replace(short, controller=dataclasses.replace(
        short.controller, design_delay=5)))
    np.testing.assert_array_equal(base.u, zero.u)
    assert not np.array_equal(base.u, delayed.u)


@pytest.mark.parametrize('value, error', [(-1, ParameterError), (1.5, InputTypeError),
                                          (True, InputTypeError)])
def test_bad_design_delays_are_refused(value, error):
    with pytest.raises(error, match='design_delay'):
        ControllerConfig(design_delay=value)


def test_step_inputs_are_checked_by_one_function():
    y, r, truth = check_step_inputs([1, 2, 3, 4], [1, 2], None)
    assert y.dtype == np.float64 and r.shape == (2,) and truth is None
    with pytest.raises(ValueError, match='y'):
        check_step_inputs(np.zeros(3), np.zeros(2), None)
