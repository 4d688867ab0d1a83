"""The realtime controller: commands never wait for a design; hand-over is whole and ordered."""

import dataclasses
import threading

from alqg_ros.core.controller import AdaptiveLqgController, ControllerConfig
from alqg_ros.core.design import INITIAL_DESIGN_STEP
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.plant import Plant
from alqg_ros.core.realtime_controller import bound_gil_wait, RealtimeController
from alqg_ros.experiments.scenario_file import load_scenario
import numpy as np
import pytest


#: Deadline of every wait in these tests (a hang would otherwise block the suite).
DEADLINE = 60.0


@pytest.fixture
def realtime():
    controllers = []

    def make(*args, **kwargs):
        controller = RealtimeController(*args, **kwargs)
        controllers.append(controller)
        return controller

    try:
        yield make
    finally:
        for controller in controllers:
            controller.close()


def _blocking_hook():
    """Return a design hook that blocks until released, and its entered/release events."""
    entered = threading.Event()
    release = threading.Event()

    def slow_design(design):
        entered.set()
        release.wait(DEADLINE)

    return slow_design, entered, release


def _closed_loop(controller, scenario, steps, after_step=None):
    """Run ``controller`` against the scenario's plant; return the ControllerSteps."""
    plant = Plant(scenario.plant)
    out = []
    for k in range(steps):
        y = plant.measure()
        step = controller.step(y, scenario.reference.value(k, scenario.dt))
        out.append(step)
        plant.step(step.u)
        if after_step is not None:
            after_step()
    return out


def test_a_worker_that_keeps_pace_equals_a_design_delay_of_one_step_to_the_bit(realtime):
    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.3)
    controller = realtime(scenario.controller)
    steps = _closed_loop(controller, scenario, scenario.n_steps,
                         after_step=lambda: controller.wait_idle(DEADLINE))
    delayed = AdaptiveLqgController(dataclasses.replace(scenario.controller, design_delay=1))
    expected = _closed_loop(delayed, scenario, scenario.n_steps)
    for mine, theirs in zip(steps, expected):
        assert mine.design_step == theirs.design_step
        for name in ('u', 'x_hat', 'lqr_gain', 'kalman_gain'):
            np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), name)
    assert controller.designs == scenario.n_steps - 1  # every step but 0 moved theta


def test_commands_never_wait_for_a_design_that_does_not_finish(realtime):
    slow_design, entered, release = _blocking_hook()
    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.2)
    controller = realtime(scenario.controller, design_hook=slow_design)
    done = []

    def drive():
        done.extend(_closed_loop(controller, scenario, scenario.n_steps))

    driver = threading.Thread(target=drive)
    driver.start()
    driver.join(DEADLINE)
    assert not driver.is_alive(), 'a command waited for the blocked design'
    assert entered.is_set()  # the worker did design (and is stuck in the hook)
    assert len(done) == scenario.n_steps
    # every command of the run used the only design handed over: theta0's
    assert [s.design_step for s in done] == [INITIAL_DESIGN_STEP] * scenario.n_steps
    assert all(np.isfinite(s.u).all() for s in done)
    assert controller.busy
    release.set()
    assert controller.wait_idle(DEADLINE)
    # the worker caught up with every queued sample, in order, and handed the newest over
    assert controller.design.source_step == scenario.n_steps - 1
    assert controller.pending_samples == 0 and not controller.busy
    after = controller.step(done[-1].x_hat, np.array([2.0, 2.0]))
    assert after.design_step == scenario.n_steps - 1
    np.testing.assert_array_equal(after.lqr_gain, controller.design.lqr_gain)


def test_a_reset_waits_for_the_design_in_flight_then_starts_from_theta0(realtime):
    slow_design, entered, release = _blocking_hook()
    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.02)
    controller = realtime(scenario.controller, design_hook=slow_design)
    steps = _closed_loop(controller, scenario, scenario.n_steps)
    assert entered.wait(DEADLINE)
    # a new run while the old run's design is in progress: the reset waits for it
    resetting = threading.Thread(target=controller.reset, args=(steps[0].x_hat,))
    resetting.start()
    resetting.join(0.2)
    assert resetting.is_alive()  # it cannot pass the blocked design
    controller.design_hook = None
    release.set()
    resetting.join(DEADLINE)
    assert not resetting.is_alive()
    assert controller.wait_idle(DEADLINE)
    assert controller.design.source_step == INITIAL_DESIGN_STEP
    assert controller.k == 0


def test_set_adapter_reaches_the_worker_and_keeps_the_estimates(realtime):
    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.05)
    controller = realtime(scenario.controller)
    _closed_loop(controller, scenario, scenario.n_steps,
                 after_step=lambda: controller.wait_idle(DEADLINE))
    theta = controller.theta
    new = dataclasses.replace(scenario.controller.adapter, gamma=(0.0, 0.0, 0.0))
    controller.set_adapter(new)
    assert controller.config.adapter.gamma == (0.0, 0.0, 0.0)
    _closed_loop(controller, scenario, 5, after_step=lambda: controller.wait_idle(DEADLINE))
    np.testing.assert_array_equal(controller.theta, theta)


def test_a_simulated_design_delay_is_refused_and_a_closed_controller_does_not_restart():
    with pytest.raises(ParameterError, match='design_delay'):
        RealtimeController(ControllerConfig(design_delay=2))
    controller = RealtimeController()
    controller.close()
    with pytest.raises(ParameterError, match='closed'):
        controller.reset(np.zeros(4))


def test_bound_gil_wait_only_lowers_the_switch_interval():
    import sys
    before = sys.getswitchinterval()
    try:
        assert bound_gil_wait(1.0) == before
        assert bound_gil_wait(before / 2) == pytest.approx(before / 2, rel=1e-3)
        with pytest.raises(ParameterError):
            bound_gil_wait(0.0)
    finally:
        sys.setswitchinterval(before)


def test_a_step_without_notify_leaves_the_worker_asleep_until_notified(realtime):
    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.01)
    controller = realtime(scenario.controller)
    _closed_loop(controller, scenario, 3, after_step=lambda: controller.wait_idle(DEADLINE))
    before = controller.design
    controller.step(np.array([2.5, 1.0, 0.3, -0.2]), np.array([2.0, 2.0]), notify=False)
    assert not controller.wait_idle(0.2)  # the sample waits: the command goes out first
    assert controller.design is before and controller.pending_samples == 1
    controller.notify_worker()
    assert controller.wait_idle(DEADLINE)
    assert controller.design is not before and controller.pending_samples == 0


def test_the_worker_counts_an_error_and_goes_on(realtime):
    calls = []

    def failing_once(design):
        calls.append(design.source_step)
        if len(calls) == 1:
            raise RuntimeError('design hook failed (test)')

    scenario = dataclasses.replace(load_scenario('adapted'), duration=0.02)
    controller = realtime(scenario.controller, design_hook=failing_once)
    _closed_loop(controller, scenario, scenario.n_steps,
                 after_step=lambda: controller.wait_idle(DEADLINE))
    assert controller.design_errors == 1
    assert 'design hook failed' in controller.last_design_error
    assert len(calls) == scenario.n_steps - 1  # the worker designed for every later step too
    assert controller.design.source_step == scenario.n_steps - 1
