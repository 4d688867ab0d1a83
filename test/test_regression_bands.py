"""
Regression bands on the metrics of the paper's five experiments.

The reference (test/data/paper_metrics.json) is written by tools/regression_reference.py and
regenerated only for a change meant to move the results. The band is 1 % of the reference
plus an absolute floor per unit (1e-4 rad/s, 1e-4 N m, 0.05 %, 1e-4 relative, 0.5 V): the
runs are deterministic, so rounding differences between machines and BLAS builds are many
orders of magnitude smaller, while every modelling change tried moves some metric by more
(switching the observer from exact to Euler discretisation moves the estimation errors by
more than 1 %: the last test checks that the band notices).
"""

import json
import pathlib

from alqg_ros.core.metrics import compute_metrics
from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments.scenario_file import (load_scenario, PAPER_SCENARIOS,
                                                scenario_from_dict, scenario_to_dict)
import pytest

REFERENCE = json.loads((pathlib.Path(__file__).parent / 'data' / 'paper_metrics.json')
                       .read_text())['metrics']
RELATIVE_BAND = 0.01
ABSOLUTE_FLOOR = {
    'rms_tracking_error': 1e-4, 'steady_state_error': 1e-4, 'rms_estimation_error_rates': 1e-4,
    'rms_estimation_error_torques': 1e-4, 'overshoot': 0.05, 'final_parameter_error_k_f': 1e-4,
    'final_parameter_error_k_bw_r': 1e-4, 'peak_voltage': 0.5,
}


def _outside_band(metrics, reference):
    return {key: (metrics[key], value) for key, value in reference.items()
            if abs(metrics[key] - value) > RELATIVE_BAND * abs(value) + ABSOLUTE_FLOOR[key]}


@pytest.fixture(scope='module')
def paper_metrics():
    return {name: compute_metrics(run_offline(load_scenario(name))) for name in PAPER_SCENARIOS}


def test_reference_covers_the_five_experiments():
    assert sorted(REFERENCE) == sorted(PAPER_SCENARIOS)
    assert all(set(values) == set(ABSOLUTE_FLOOR) for values in REFERENCE.values())


@pytest.mark.parametrize('name', PAPER_SCENARIOS)
def test_metrics_stay_in_their_bands(paper_metrics, name):
    assert _outside_band(paper_metrics[name], REFERENCE[name]) == {}


def test_the_band_notices_a_change_of_discretisation():
    data = scenario_to_dict(load_scenario('adapted'))
    data['controller']['observer_discretisation'] = 'euler'
    metrics = compute_metrics(run_offline(scenario_from_dict(data)))
    assert _outside_band(metrics, REFERENCE['adapted']) != {}
