"""Tests of the simulated plant (alqg_ros.core.plant) against scipy references."""

import math

from alqg_ros.core.errors import (InputTypeError, NonFiniteError, ParameterError, ShapeError)
from alqg_ros.core.model import NOMINAL_THETA, RobotConstants, system_matrices
from alqg_ros.core.plant import IntegratorOptions, Plant, PlantConfig, TruthSchedule
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm


def _inputs(n, seed=1):
    """Piecewise-constant test inputs: a few volts, changing every step."""
    return np.random.default_rng(seed).uniform(-5.0, 5.0, size=(n, 2))


def _reference_run(truth, x0, inputs, dt, constants=RobotConstants()):
    """Integrate the truth step by step with solve_ivp at rtol 1e-12 (the slow reference)."""
    x = np.asarray(x0, dtype=float)
    states = [x]
    for k, u in enumerate(inputs):
        def rhs(t, state, u=u):
            a, b = system_matrices(truth.theta(t), constants)
            return a @ state + b @ u
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), x, method='DOP853', rtol=1e-12,
                        atol=1e-14)
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states)


def _plant_run(config, inputs):
    plant = Plant(config)
    states = [plant.true_state]
    for u in inputs:
        states.append(plant.step(u))
    return plant, np.array(states)


def test_constant_truth_step_equals_matrix_exponential():
    dt = 0.001
    plant = Plant(PlantConfig(dt=dt))
    u = np.array([3.0, -2.0])
    a, b = system_matrices(NOMINAL_THETA)
    n = 4
    aug = np.zeros((6, 6))
    aug[:n, :n] = a
    aug[:n, n:] = b
    phi = expm(aug * dt)
    expected = phi[:n, :n] @ np.array([2.1, 1.5, 0.0, 0.0]) + phi[:n, n:] @ u
    np.testing.assert_allclose(plant.step(u), expected, rtol=1e-13, atol=1e-15)
    assert plant.k == 1
    assert plant.t == pytest.approx(dt)


@pytest.mark.parametrize('variation', ['constant', 'sine'])
def test_runge_kutta_matches_solve_ivp(variation):
    dt = 0.001
    n = 300
    truth = TruthSchedule(variation=variation)
    inputs = _inputs(n)
    config = PlantConfig(truth=truth, dt=dt, integrator=IntegratorOptions(method='rk45'))
    plant, states = _plant_run(config, inputs)
    expected = _reference_run(truth, config.x0, inputs, dt)
    # rtol 1e-10 per step; errors add up over 300 steps of a stable system: allow 1e-8 of the
    # state's scale (the torques are ~0.05 N m, the rates ~3 rad/s).
    scale = np.abs(expected).max(axis=0)
    assert np.all(np.abs(states - expected).max(axis=0) <= 1e-8 * scale)
    assert plant.rk_substeps >= n


def test_runge_kutta_matches_exact_discretisation_on_constant_truth():
    inputs = _inputs(1000, seed=3)
    _, exact = _plant_run(PlantConfig(), inputs)
    _, rk = _plant_run(PlantConfig(integrator=IntegratorOptions(method='rk45')), inputs)
    np.testing.assert_allclose(rk, exact, rtol=0.0, atol=1e-10 * np.abs(exact).max())


def test_step_change_inside_a_period_is_integrated_in_two_exact_pieces():
    dt = 0.001
    truth = TruthSchedule(variation='step', factors=(2.0, 0.5, 3.0), step_time=0.0305)
    inputs = _inputs(60, seed=4)
    _, states = _plant_run(PlantConfig(truth=truth, dt=dt), inputs)
    expected = _reference_run(truth, (2.1, 1.5, 0.0, 0.0), inputs, dt)
    np.testing.assert_allclose(states, expected, rtol=0.0, atol=1e-10)


def test_sine_schedule_matches_the_paper_definition():
    truth = TruthSchedule(variation='sine', amplitude=1.0, frequency=2.0)
    nominal = NOMINAL_THETA
    np.testing.assert_allclose(truth.theta(0.0), nominal)
    np.testing.assert_allclose(truth.theta(0.125), 2.0 * nominal)      # quarter period of 2 Hz
    np.testing.assert_allclose(truth.theta(0.375), 0.0 * nominal, atol=1e-12)
    samples = np.array([truth.theta(t) for t in np.linspace(0.0, 1.0, 1001)])
    assert samples.min() >= 0.0
    assert samples.max() <= 2.0 * nominal.max() + 1e-12


def test_step_schedule_holds_from_step_time():
    truth = TruthSchedule(variation='step', factors=(2.0, 1.0, 0.5), step_time=0.25)
    np.testing.assert_allclose(truth.theta(0.2499), NOMINAL_THETA)
    np.testing.assert_allclose(truth.theta(0.25), NOMINAL_THETA * [2.0, 1.0, 0.5])
    assert truth.breakpoints(0.2, 0.3) == (0.25,)
    assert truth.breakpoints(0.25, 0.3) == ()


def test_true_params_follow_the_schedule_at_t_k():
    truth = TruthSchedule(variation='sine', amplitude=0.5, frequency=2.0)
    plant = Plant(PlantConfig(truth=truth))
    for _ in range(125):
        plant.step([0.0, 0.0])
    np.testing.assert_allclose(plant.true_params(), truth.theta(0.125))


def test_noise_free_measurement_is_the_state():
    plant = Plant(PlantConfig())
    np.testing.assert_array_equal(plant.measure(), [2.1, 1.5, 0.0, 0.0])


def test_sensor_noise_is_seeded_repeatable_per_step_and_has_the_configured_spread():
    std = (0.1, 0.2, 0.01, 0.02)
    config = PlantConfig(sensor_noise_std=std, seed=7)
    first, second = Plant(config), Plant(config)
    errors = []
    for _ in range(4000):
        y = first.measure()
        np.testing.assert_array_equal(y, first.measure())   # same y_k within a step
        np.testing.assert_array_equal(y, second.measure())  # same seed, same draws
        errors.append(y - first.true_state)
        first.step([0.0, 0.0])
        second.step([0.0, 0.0])
    spread = np.std(errors, axis=0)
    # 4000 samples: the standard error of a standard deviation is std / sqrt(2 n) ~ 1.1 %.
    np.testing.assert_allclose(spread, std, rtol=0.06)
    other = Plant(PlantConfig(sensor_noise_std=std, seed=8))
    assert not np.array_equal(other.measure(), Plant(config).measure())


def test_sensor_noise_does_not_change_the_truth_or_the_process_noise():
    base = PlantConfig(process_noise_std=(0.5, 0.5, 0.1, 0.1), seed=3)
    noisy = PlantConfig(process_noise_std=(0.5, 0.5, 0.1, 0.1), seed=3,
                        sensor_noise_std=(1.0, 1.0, 1.0, 1.0))
    plain, other = Plant(base), Plant(noisy)
    for _ in range(20):
        plain.measure()
        other.measure()
        plain.step([1.0, 1.0])
        other.step([1.0, 1.0])
    np.testing.assert_array_equal(plain.true_state, other.true_state)


def test_process_noise_increment_scales_with_sqrt_dt():
    dt = 0.001
    std = np.array([2.0, 2.0, 0.5, 0.5])
    quiet = Plant(PlantConfig(dt=dt))
    increments = []
    for seed in range(400):
        plant = Plant(PlantConfig(dt=dt, process_noise_std=tuple(std), seed=seed))
        increments.append(plant.step([0.0, 0.0]) - quiet.config.x0)
    expected_state = Plant(PlantConfig(dt=dt)).step([0.0, 0.0]) - np.array(quiet.config.x0)
    spread = np.std(np.array(increments) - expected_state, axis=0)
    # 400 samples: the standard deviation is known to about 3.5 %; allow 15 %.
    np.testing.assert_allclose(spread, std * math.sqrt(dt), rtol=0.15)


@pytest.mark.parametrize('u, error', [
    ([1.0], ShapeError),
    ([[1.0, 2.0]], ShapeError),
    ([1.0, float('nan')], NonFiniteError),
    ([1.0, float('inf')], NonFiniteError),
    ('volts', InputTypeError),
])
def test_invalid_command_is_rejected_and_the_plant_does_not_move(u, error):
    plant = Plant(PlantConfig())
    with pytest.raises(error, match='u'):
        plant.step(u)
    assert plant.k == 0
    np.testing.assert_array_equal(plant.true_state, [2.1, 1.5, 0.0, 0.0])


@pytest.mark.parametrize('kwargs, words', [
    ({'variation': 'ramp'}, 'variation'),
    ({'amplitude': 1.5}, 'amplitude'),
    ({'amplitude': -0.1}, 'amplitude'),
    ({'frequency': 0.0}, 'frequency'),
    ({'factors': (1.0, -1.0, 1.0)}, 'factors'),
    ({'step_time': -1.0}, 'step_time'),
    ({'nominal': (0.05, -1.0, 1.0)}, 'nominal'),
])
def test_invalid_truth_schedule_is_rejected(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        TruthSchedule(**kwargs)


@pytest.mark.parametrize('kwargs, error, words', [
    ({'x0': (1.0, 2.0)}, ShapeError, 'x0'),
    ({'dt': 0.0}, ParameterError, 'dt'),
    ({'sensor_noise_std': (0.1, -0.1, 0.0, 0.0)}, ParameterError, 'sensor_noise_std'),
    ({'seed': -1}, ParameterError, 'seed'),
    ({'seed': 1.5}, ParameterError, 'seed'),
    ({'truth': 'sine'}, InputTypeError, 'truth'),
    ({'truth': TruthSchedule(variation='sine'), 'integrator': IntegratorOptions(method='exact')},
     ParameterError, 'exact'),
])
def test_invalid_plant_config_is_rejected(kwargs, error, words):
    with pytest.raises(error, match=words):
        PlantConfig(**kwargs)


@pytest.mark.parametrize('kwargs, words', [
    ({'method': 'euler'}, 'method'),
    ({'rtol': 0.1}, 'rtol'),
    ({'atol': 0.0}, 'atol'),
    ({'max_substeps': 0}, 'max_substeps'),
])
def test_invalid_integrator_options_are_rejected(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        IntegratorOptions(**kwargs)


def test_substep_guard_raises_instead_of_looping():
    config = PlantConfig(truth=TruthSchedule(variation='sine'),
                         integrator=IntegratorOptions(rtol=1e-14, atol=1e-300, max_substeps=1))
    plant = Plant(config)
    with pytest.raises(ParameterError, match='max_substeps'):
        plant.step([100.0, -100.0])
