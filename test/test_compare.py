"""
Tests of ``alqg compare`` and regression bands on the comparison metrics (issue 5 targets).

The bands are the issue's targets or physical limits, not the digits of one run: the RLS
adapter must track within the issue's ratios of the oracle, the paper's adapter must show the
shortcomings the paper reports, and a 12 V limit must bound what any adapter reaches.
"""

import argparse
import json

from alqg_ros.cli import compare as cmp
from alqg_ros.core.model import DEFAULT_CONSTANTS, NOMINAL_THETA
from alqg_ros.experiments.scenario_file import load_scenario
import numpy as np
import pytest


@pytest.fixture(scope='module')
def results():
    """Run the issue-5 experiments and two of the paper's with every adapter (no figures)."""
    names = ('adapted', 'time_varying', 'slow_variation', 'sensor_noise', 'step_change',
             'voltage_limit', 'adapted_integral')
    scenarios = [load_scenario(name) for name in names]
    out = cmp.compare(scenarios, ('none', 'paper', 'rls', 'oracle'), keep_records=False)
    return {name: {kind: entry['metrics'] for kind, entry in runs.items()}
            for name, runs in out.items()}


def test_constant_uncertainty_targets(results):
    m = results['adapted']
    # issue 5: estimates within 5 % by 0.3 s; RMS and steady-state error within 1.25x oracle
    assert m['rls']['convergence_time'] <= 0.3
    assert m['rls']['rms_vs_oracle'] <= 1.25
    # the oracle's steady-state error is ~0 (exact feedforward); allow 1e-4 rad/s absolute,
    # 1e-4 of the 1 rad/s step, far below any encoder's resolution
    assert m['rls']['steady_state_error'] <= 1.25 * m['oracle']['steady_state_error'] + 1e-4
    # the paper's conclusion: its adapter leaves a steady-state error (here >= 1 % of the step)
    assert m['paper']['steady_state_error'] > 0.01


@pytest.mark.parametrize('name', ['time_varying', 'slow_variation'])
def test_time_varying_targets(results, name):
    m = results[name]
    assert m['rls']['rms_tracking_error'] < m['none']['rms_tracking_error']
    assert m['rls']['rms_vs_oracle'] <= 1.5
    for param in ('k_f', 'k_bw_r', 'k_bw_l'):
        assert m['rls'][f'rms_parameter_error_{param}'] <= 0.2


def test_paper_adapter_degrades_the_2hz_case(results):
    # the paper's section 3: adaptation made the time-varying case worse than none
    m = results['time_varying']
    assert m['paper']['rms_tracking_error'] > m['none']['rms_tracking_error']


def test_sensor_noise_targets(results):
    m = results['sensor_noise']
    for kind in ('none', 'paper', 'rls'):
        assert m[kind]['estimates_in_bounds'] == 1.0
        assert m[kind]['estimates_finite'] == 1.0
    assert m['rls']['rms_vs_oracle'] <= 1.5


def test_step_change_is_followed(results):
    m = results['step_change']
    # the step is at 0.5 s; the estimates must be back within 5 % within 0.1 s of it
    assert 0.5 <= m['rls']['convergence_time'] <= 0.6
    assert m['rls']['rms_vs_oracle'] <= 1.25


def test_voltage_limit_bounds_every_adapter(results):
    m = results['voltage_limit']
    limit = load_scenario('voltage_limit').controller.voltage_limit
    reachable = limit * DEFAULT_CONSTANTS.k_g / (NOMINAL_THETA[0] * NOMINAL_THETA[1])
    for kind, metrics in m.items():
        assert metrics['peak_voltage'] <= limit
        assert metrics['saturated_fraction'] > 0.0
        # the high half-periods (2 rad/s) cannot get above `reachable`: at least half of
        # the steady-state samples miss by 2 - reachable
        assert metrics['steady_state_error'] >= 0.5 * (2.0 - reachable) * 0.95


def test_integral_action_removes_the_paper_adapters_steady_state_error(results):
    plain = results['adapted']['paper']['steady_state_error']
    integral = results['adapted_integral']['paper']['steady_state_error']
    assert integral < 0.25 * plain


def test_no_riccati_failures(results):
    for runs in results.values():
        for metrics in runs.values():
            assert metrics['riccati_failures'] == 0


def test_same_runs_detects_the_paper_pair():
    scenarios = [load_scenario('time_varying'), load_scenario('time_varying_adapted'),
                 load_scenario('adapted')]
    assert cmp.same_runs(scenarios) == {'time_varying_adapted': 'time_varying'}


def test_command_writes_table_json_and_figures(tmp_path):
    args = argparse.Namespace(experiments='adapted', adapters='paper,oracle',
                              out=str(tmp_path), no_plots=False)
    assert cmp.run(args) == 0
    table = (tmp_path / 'comparison.md').read_text()
    assert '| adapted | paper |' in table and '| adapted | oracle |' in table
    data = json.loads((tmp_path / 'comparison.json').read_text())
    metrics = data['experiments']['adapted']['oracle']['metrics']
    assert metrics['rms_vs_oracle'] == 1.0
    assert np.isfinite(metrics['rms_tracking_error'])
    assert (tmp_path / 'adapted.png').stat().st_size > 1000


@pytest.mark.parametrize('adapters', ['', 'paper,kalman'])
def test_bad_adapter_list_fails_cleanly(tmp_path, adapters, capsys):
    args = argparse.Namespace(experiments='adapted', adapters=adapters, out=str(tmp_path),
                              no_plots=True)
    assert cmp.run(args) == 2
    assert 'adapters' in capsys.readouterr().err
