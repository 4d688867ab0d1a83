"""
Tests of the offline runner (alqg_ros.core.simulation) and the paper-level behaviour.

The regression checks on the five experiments are relations and bands with a reason, not
copied digits:

- exact quantities (a fixed model's parameter error, 0 for the known model) are computed here
  from the configuration;
- the known model has zero steady-state error by construction (the feedforward of eqs.
  1.13-1.14 is an equilibrium of the true plant, and the closed loop settles in a few tens of
  ms of the 125 ms half-period), so it must be below 1e-3 rad/s (0.1 % of the unit step),
  while a wrong model leaves an error of the order of the step (> 0.1 rad/s);
- the paper's chapter 3 claims are checked as the inequalities they state (overshoot reduced
  by at least 10x by adaptation; a steady-state error appears; adaptation makes the
  time-varying case worse). docs/reproduction.md gives the numbers.
"""

from alqg_ros.core.errors import InputTypeError
from alqg_ros.core.metrics import compute_metrics
from alqg_ros.core.plant import Plant
from alqg_ros.core.run_record import SERIES_WIDTHS
from alqg_ros.core.scenario import Scenario, scenario_config
from alqg_ros.core.simulation import run_offline
from alqg_ros.core.timebase import step_time
from alqg_ros.experiments.scenario_file import (load_scenario, PAPER_SCENARIOS,
                                                scenario_from_dict, scenario_to_dict)
import numpy as np
import pytest


@pytest.fixture(scope='module')
def paper_runs():
    """Run the paper's five experiments once for every test of this module."""
    scenarios = {name: load_scenario(name) for name in PAPER_SCENARIOS}
    records = {name: run_offline(s) for name, s in scenarios.items()}
    metrics = {name: compute_metrics(r) for name, r in records.items()}
    return scenarios, records, metrics


def _noisy(name='adapted', seed=5, duration=0.2):
    data = scenario_to_dict(load_scenario(name))
    data['duration'] = duration
    data['noise'] = {'sensor_std': [0.01, 0.01, 0.002, 0.002],
                     'process_std': [0.05, 0.05, 0.01, 0.01], 'seed': seed}
    return scenario_from_dict(data)


def test_two_runs_are_equal_bit_for_bit():
    first, second = run_offline(_noisy()), run_offline(_noisy())
    for name in ('t',) + tuple(SERIES_WIDTHS):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    other = run_offline(_noisy(seed=6))
    assert not np.array_equal(first.y, other.y)


def test_record_layout_follows_the_step_contract(paper_runs):
    scenarios, records, _ = paper_runs
    scenario, record = scenarios['adapted'], records['adapted']
    assert record.n_steps == 1000
    assert record.dt == scenario.dt
    assert record.t.tolist() == [step_time(k, scenario.dt) for k in range(1000)]
    np.testing.assert_array_equal(record.x_true[0], scenario.plant.x0)
    np.testing.assert_array_equal(record.x_hat[0], record.y[0])   # initial_estimate: measurement
    np.testing.assert_array_equal(record.r[0], scenario.reference.high)
    np.testing.assert_array_equal(record.r[125], scenario.reference.low)
    meta = record.meta
    assert meta['scenario'] == 'adapted' and meta['adapter'] == 'paper'
    assert meta['config'] == scenario_config(scenario)
    assert meta['n_steps'] == 1000


def test_recorded_truth_is_the_plant_driven_by_the_recorded_commands(paper_runs):
    scenarios, records, _ = paper_runs
    for name in ('adapted', 'time_varying_adapted'):
        record = records[name]
        plant = Plant(scenarios[name].plant)
        for k in range(record.n_steps - 1):
            plant.step(record.u[k])
            assert np.array_equal(plant.true_state, record.x_true[k + 1]), (name, k)
        np.testing.assert_array_equal(record.theta_true[-1], plant.true_params())


def test_fixed_models_keep_their_parameters(paper_runs):
    scenarios, records, metrics = paper_runs
    for name in ('known', 'uncertain', 'time_varying'):
        theta0 = scenarios[name].controller.theta0
        assert np.all(records[name].theta_hat == theta0)
    truth = scenarios['uncertain'].plant.truth.theta(0.0)
    model = scenarios['uncertain'].controller.theta0
    expected = np.abs(model - truth) / truth
    names = ('k_f', 'k_bw_r', 'k_bw_l')
    got = [metrics['uncertain'][f'final_parameter_error_{n}'] for n in names]
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    for key in ('final_parameter_error_k_f', 'mean_parameter_error_k_bw_l'):
        assert metrics['known'][key] == 0.0


def test_known_model_tracks_without_steady_state_error(paper_runs):
    _, _, metrics = paper_runs
    assert metrics['known']['steady_state_error'] < 1e-3
    assert metrics['known']['settled_fraction'] == 1.0
    assert metrics['uncertain']['steady_state_error'] > 0.1


def test_adaptation_moves_every_estimate_toward_the_truth(paper_runs):
    scenarios, records, _ = paper_runs
    record = records['adapted']
    initial = np.abs(record.theta_hat[0] - record.theta_true[0]) / record.theta_true[0]
    final = np.abs(record.theta_hat[-1] - record.theta_true[-1]) / record.theta_true[-1]
    assert np.all(final < initial)
    bounds = scenarios['adapted'].controller.adapter.bounds
    assert np.all(record.theta_hat >= bounds.lower) and np.all(record.theta_hat <= bounds.upper)


def test_paper_claim_overshoot_reduced_by_an_order_of_magnitude(paper_runs):
    _, _, metrics = paper_runs
    assert metrics['adapted']['overshoot'] * 10.0 <= metrics['uncertain']['overshoot']


def test_paper_claim_adaptation_leaves_a_steady_state_error(paper_runs):
    _, _, metrics = paper_runs
    adapted = metrics['adapted']['steady_state_error']
    assert adapted > 10.0 * max(metrics['known']['steady_state_error'], 1e-4)


def test_paper_claim_adaptation_degrades_the_time_varying_case(paper_runs):
    _, _, metrics = paper_runs
    fixed, adapted = metrics['time_varying'], metrics['time_varying_adapted']
    assert adapted['rms_tracking_error'] > fixed['rms_tracking_error']
    assert adapted['overshoot'] > fixed['overshoot']


def test_no_riccati_failures_in_the_paper_runs(paper_runs):
    _, records, _ = paper_runs
    for record in records.values():
        assert record.meta['riccati_failures'] == 0
        assert np.all(np.isfinite(record.u))


def test_progress_callback_sees_every_step():
    seen = []
    scenario = _noisy(duration=0.05)
    run_offline(scenario, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(k + 1, 50) for k in range(50)]


def test_run_offline_refuses_what_is_not_a_scenario():
    with pytest.raises(InputTypeError, match='Scenario'):
        run_offline({'name': 'known'})
    assert isinstance(load_scenario('known'), Scenario)


def test_plant_integrator_follows_the_truth_schedule(paper_runs):
    _, records, _ = paper_runs
    for name in ('known', 'uncertain', 'adapted'):
        assert records[name].meta['rk_substeps'] == 0          # exact expm steps
    for name in ('time_varying', 'time_varying_adapted'):
        assert records[name].meta['rk_substeps'] >= 1000       # at least one per step
