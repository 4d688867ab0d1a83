"""Tests of the adaptation summary (issue 11): time on a bound, counters, warnings, CLI."""

import json
import math

from alqg_ros.cli.main import main
from alqg_ros.core.adapters import ParameterBounds
from alqg_ros.core.metrics import ADAPTATION_DEFINITIONS, adaptation_summary, bound_warnings
from alqg_ros.core.run_record import RunRecordBuilder
from alqg_ros.experiments import paths
from alqg_ros.experiments.scenario_file import load_scenario, scenario_to_dict
from alqg_ros.ros.conversions import supervisor_values
import numpy as np
import pytest
import yaml


BOUNDS = ParameterBounds()


def _record(theta_rows, adapter='rls', dt=1e-3):
    builder = RunRecordBuilder(dt)
    for k, theta in enumerate(theta_rows):
        builder.append(k * dt, x_true=np.zeros(4), y=np.zeros(4), x_hat=np.zeros(4),
                       u=np.zeros(2), r=np.zeros(2), theta_hat=np.asarray(theta),
                       theta_true=np.array([0.0522, 62.8, 62.8]))
    return builder.build(meta={'adapter': adapter})


def test_time_on_a_bound_counts_samples_at_either_bound():
    rows = [[0.05, 60.0, 60.0]] * 6 + [[1e-4, 60.0, 2000.0]] * 3 + [[0.05, 0.1, 60.0]]
    summary = adaptation_summary(_record(rows), BOUNDS.lower, BOUNDS.upper,
                                 {'bound_hits_lower': [3, 1, 0], 'bound_hits_upper': [0, 0, 3],
                                  'riccati_fallbacks': 2, 'supervisor_refused': [1, 2, 3]})
    assert list(summary) == list(ADAPTATION_DEFINITIONS)
    assert summary['time_on_bound_k_f'] == pytest.approx(3e-3)
    assert summary['time_on_bound_k_bw_r'] == pytest.approx(1e-3)
    assert summary['time_on_bound_k_bw_l'] == pytest.approx(3e-3)
    assert summary['bound_share'] == pytest.approx(0.3)
    assert summary['projections'] == 7.0
    assert summary['riccati_fallbacks'] == 2.0
    assert summary['riccati_failures'] == 0.0
    assert summary['supervisor_refusals'] == 6.0


def test_the_oracle_has_no_time_on_a_bound():
    summary = adaptation_summary(_record([[0.0, 0.0, 0.0]] * 4, adapter='oracle'),
                                 BOUNDS.lower, BOUNDS.upper, {})
    assert math.isnan(summary['time_on_bound_k_f']) and math.isnan(summary['bound_share'])


def test_a_warning_names_each_estimate_past_the_share():
    summary = {'time_on_bound_k_f': 0.01, 'time_on_bound_k_bw_r': 0.2,
               'time_on_bound_k_bw_l': math.nan}
    warnings = bound_warnings(summary, duration=1.0, share=0.05)
    assert len(warnings) == 1 and warnings[0].startswith('k_bw_r estimate on a bound')
    assert bound_warnings(summary, duration=1.0, share=0.5) == []


def test_supervisor_counters_become_diagnostic_values():
    class Supervised:
        accepted = np.array([4, 0, 1])
        refused = np.array([1, 2, 3])

    values = supervisor_values(Supervised())
    assert values == {'supervisor_accepts': 5, 'supervisor_refusals': 6,
                      'supervisor_refusals_k_f': 1, 'supervisor_refusals_k_bw_r': 2,
                      'supervisor_refusals_k_bw_l': 3}
    assert supervisor_values(object()) == {}


def test_sim_warns_when_rls_sits_on_a_bound_under_ten_times_the_noise(tmp_path, capsys):
    # Issue 11: RLS at 10x the noise puts k_bw on its lower bound about 130 times in 1 s (more
    # than the default 5 % share); alqg sim said nothing.
    data = scenario_to_dict(load_scenario('sensor_noise'))
    data['name'] = 'noisy_rls'
    data['noise']['sensor_std'] = [10.0 * math.sqrt(2e-4)] * 2 + [0.1, 0.1]
    data['adapter'] = {'kind': 'rls'}
    path = tmp_path / 'noisy_rls.yaml'
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / 'out'
    assert main(['sim', '--scenario', str(path), '--out', str(out), '--no-plots']) == 0
    err = capsys.readouterr().err
    assert "alqg sim: warning: scenario 'noisy_rls': k_bw" in err
    metrics = json.loads((out / paths.METRICS_JSON).read_text())['noisy_rls']
    assert metrics['projections'] > 0
    assert metrics['time_on_bound_k_bw_r'] + metrics['time_on_bound_k_bw_l'] > 0.0
    assert main(['sim', '--scenario', str(path), '--out', str(out), '--no-plots',
                 '--bound-warning', '1.0']) == 0
    assert 'warning' not in capsys.readouterr().err


def test_bound_warning_share_outside_zero_one_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(['sim', '--scenario', 'known', '--out', str(tmp_path), '--bound-warning', '2'])
    assert 'expected a number in [0, 1]' in capsys.readouterr().err
