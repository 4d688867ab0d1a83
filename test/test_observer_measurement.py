"""Tests of observer_measurement (issue 11): eq. 1.19 with y held or y(t) = x(t)."""

import dataclasses
import json

from alqg_ros.cli.main import main
from alqg_ros.core.adapters import AdapterConfig
from alqg_ros.core.controller_config import ControllerConfig
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.metrics import compute_metrics
from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments import paths
from alqg_ros.experiments.scenario_file import load_scenario
import numpy as np
import pytest


def _known(measurement, kind='none', duration=0.3):
    scenario = load_scenario('known')
    controller = dataclasses.replace(scenario.controller, observer_measurement=measurement,
                                     adapter=AdapterConfig(kind=kind))
    return dataclasses.replace(scenario, controller=controller, duration=duration)


def test_held_is_the_default():
    assert ControllerConfig().observer_measurement == 'held'


def test_unknown_reading_is_refused():
    with pytest.raises(ParameterError, match='observer_measurement'):
        ControllerConfig(observer_measurement='sampled')


def test_continuous_reading_with_the_true_model_estimates_exactly():
    # With the true model and no noise the model's continuation of y_k is the plant's own
    # state, so eq. 1.19 with y(t) = x(t) keeps x_hat = x; held y_k leaves an error of ~1e-2.
    held = compute_metrics(run_offline(_known('held')))
    continuous = compute_metrics(run_offline(_known('continuous')))
    assert continuous['rms_estimation_error_rates'] < 1e-12
    assert held['rms_estimation_error_rates'] > 1e-3
    assert continuous['overshoot'] < held['overshoot']


def test_continuous_reading_keeps_the_papers_adapter_at_the_truth():
    record = run_offline(_known('continuous', kind='paper'))
    np.testing.assert_allclose(record.theta_hat[-1], record.theta_true[-1], rtol=1e-12)
    held = run_offline(_known('held', kind='paper'))
    assert abs(held.theta_hat[-1, 0] / held.theta_true[-1, 0] - 1.0) > 1e-4


def test_sim_runs_the_papers_table_under_the_continuous_reading(tmp_path):
    out = tmp_path / 'continuous'
    assert main(['sim', '--scenario', 'known', '--out', str(out), '--no-plots',
                 '--observer-measurement', 'continuous']) == 0
    metrics = json.loads((out / paths.METRICS_JSON).read_text())['known']
    assert metrics['rms_estimation_error_rates'] < 1e-12
