"""Tests of scenario files (alqg_ros.experiments.scenario_file) and config/*.yaml."""

import copy
import math
from pathlib import Path

from alqg_ros.core.errors import ScenarioError
from alqg_ros.core.model import NOMINAL_THETA
from alqg_ros.core.scenario import Scenario
from alqg_ros.experiments.scenario_file import (
    config_dirs, find_scenario, load_scenario, PAPER_SCENARIOS, resolve_scenarios,
    scenario_from_dict, scenario_names, scenario_to_dict)
import numpy as np
import pytest
import yaml


CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _base(name='time_varying_adapted'):
    with open(CONFIG / f'{name}.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def _write(tmp_path, data, name='case.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return path


def _set(data, dotted, value):
    keys = dotted.split('.')
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


_DELETE = object()


def test_the_paper_five_load_with_the_paper_values():
    scenarios = {name: load_scenario(name) for name in PAPER_SCENARIOS}
    two_pi = 2.0 * math.pi
    expected_theta0 = {
        'known': NOMINAL_THETA, 'uncertain': [0.5, two_pi, two_pi],
        'adapted': [0.1, two_pi, two_pi], 'time_varying': NOMINAL_THETA,
        'time_varying_adapted': NOMINAL_THETA}
    for name, scenario in scenarios.items():
        assert scenario.name == name
        assert scenario.duration == 1.0 and scenario.dt == 0.001 and scenario.n_steps == 1000
        assert scenario.reference.frequency == 4.0
        assert scenario.plant.x0 == (2.1, 1.5, 0.0, 0.0)
        np.testing.assert_allclose(scenario.plant.truth.nominal, NOMINAL_THETA, rtol=1e-15)
        np.testing.assert_allclose(scenario.controller.theta0, expected_theta0[name],
                                   rtol=1e-15)
        np.testing.assert_array_equal(np.diag(scenario.controller.q), [50.0, 50.0, 1.0, 1.0])
        np.testing.assert_array_equal(np.diag(scenario.controller.r), [1e-4, 1e-3])
        np.testing.assert_array_equal(np.diag(scenario.controller.w),
                                      [2e-4, 2e-4, 1e-4, 1e-4])
        assert Path(scenario.source).name == f'{name}.yaml'
    for name in ('known', 'uncertain', 'time_varying'):
        assert scenarios[name].controller.adapter.kind == 'none'
    for name in ('adapted', 'time_varying_adapted'):
        assert scenarios[name].controller.adapter.kind == 'paper'
        assert scenarios[name].controller.adapter.gamma == (0.01, 0.01, 0.01)
    for name in ('time_varying', 'time_varying_adapted'):
        truth = scenarios[name].plant.truth
        assert (truth.variation, truth.amplitude, truth.frequency) == ('sine', 1.0, 2.0)
    for name in ('known', 'uncertain', 'adapted'):
        assert scenarios[name].plant.truth.variation == 'constant'


def test_all_means_the_paper_five_in_order():
    assert [s.name for s in resolve_scenarios('all')] == list(PAPER_SCENARIOS)
    assert scenario_names()[:5] == list(PAPER_SCENARIOS)
    assert [s.name for s in resolve_scenarios('adapted, known')] == ['adapted', 'known']


def test_source_config_is_searched_and_unknown_names_list_the_available_ones():
    assert CONFIG in config_dirs()
    assert find_scenario('known') == CONFIG / 'known.yaml'
    with pytest.raises(ScenarioError, match='no scenario named .nope.*available: known'):
        find_scenario('nope')


def test_installed_share_directory_is_a_fallback(tmp_path, monkeypatch):
    prefix = tmp_path / 'prefix'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'alqg_ros').touch()
    installed = prefix / 'share' / 'alqg_ros' / 'config'
    installed.mkdir(parents=True)
    _write(installed, _set(_base('known'), 'name', 'only_installed'), 'only_installed.yaml')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert config_dirs() == [CONFIG, installed]
    assert find_scenario('only_installed') == installed / 'only_installed.yaml'
    assert load_scenario('only_installed').name == 'only_installed'
    assert find_scenario('known') == CONFIG / 'known.yaml'   # the checkout wins


def test_resolved_configuration_round_trips_through_yaml(tmp_path):
    for scenario in resolve_scenarios('all'):
        data = scenario_to_dict(scenario)
        again = load_scenario(_write(tmp_path, data, f'{scenario.name}_copy.yaml'))
        assert scenario_to_dict(again) == data
        assert scenario_to_dict(scenario_from_dict(data)) == data


def test_name_defaults_to_the_file_stem_and_matrices_may_be_full(tmp_path):
    data = _base('known')
    del data['name']
    data['controller']['q'] = np.diag([50.0, 50.0, 1.0, 1.0]).tolist()
    scenario = load_scenario(_write(tmp_path, data, 'my_stem.yaml'))
    assert scenario.name == 'my_stem'
    np.testing.assert_array_equal(scenario.controller.q, load_scenario('known').controller.q)


def test_step_variation_and_noise_fit_the_schema(tmp_path):
    data = _base('adapted')
    data['truth']['variation'] = {'kind': 'step', 'factors': [2.0, 0.5, 0.5], 'step_time': 0.5}
    data['noise'] = {'sensor_std': [0.01, 0.01, 0.001, 0.001], 'process_std': [0.0] * 4,
                     'seed': 42}
    scenario = load_scenario(_write(tmp_path, data))
    assert isinstance(scenario, Scenario)
    np.testing.assert_allclose(scenario.plant.truth.theta(0.6), NOMINAL_THETA * [2, 0.5, 0.5])
    assert scenario.plant.seed == 42


@pytest.mark.parametrize('key, value, words', [
    # unknown keys
    ('colour', 'blue', r'unknown key\(s\) colour; allowed keys: version'),
    ('truth.variation.wobble', 1.0, r'truth\.variation\.wobble'),
    ('controller.gain_boost', 2.0, r'controller\.gain_boost.*allowed keys:.*theta0'),
    ('adapter.bounds.middle', [1.0, 1.0, 1.0], r'adapter\.bounds\.middle'),
    ('truth.variation.factors', [1.0, 1.0, 1.0], r'only used by kind step'),
    # wrong types
    ('dt', 'fast', r'dt: expected a finite number in \[1e-06, 0\.1\]'),
    ('duration', '1e-4', r'duration: .*text, not a number.*1\.0e-4'),
    ('reference.start_high', 'yes', r'reference\.start_high: expected true or false'),
    ('truth.x0', [2.1, 1.5], r'truth\.x0: expected a list of 4 numbers'),
    ('truth.theta', [0.05, True, 1.0], r'truth\.theta\[1\]: expected a finite number >= 0'),
    ('controller.q', [1.0, 2.0, 3.0], r'controller\.q: expected shape \(4, 4\)'),
    ('controller.observer_discretisation', 3, r'controller\.observer_discretisation'),
    ('noise', [1, 2], r'noise: expected a mapping'),
    ('noise.seed', 1.5, r'noise\.seed: expected an integer >= 0'),
    # out of range / not a choice
    ('truth.variation.frequency', -2.0, r'truth\.variation\.frequency: .*\(0, 500\]'),
    ('truth.variation.amplitude', 1.5, r'truth\.variation\.amplitude: .*\[0, 1\]'),
    ('truth.variation.kind', 'ramp', r'truth\.variation\.kind: expected one of constant'),
    ('reference.frequency', 600.0, r'reference\.frequency: .*\(0, 500\]'),
    ('truth.theta', [0.05, -1.0, 1.0], r'truth\.theta\[1\]: expected a finite number >= 0'),
    ('noise.sensor_std', [0.1, -0.1, 0.0, 0.0], r'noise\.sensor_std\[1\]'),
    ('constants.bandwidth_sign', 0.5, r'constants\.bandwidth_sign: expected -1\.0'),
    ('constants.m_b', 0.0, r'constants\.m_b: expected a finite number > 0'),
    ('integrator.method', 'exact', r"integrator\.method: expected 'auto' or 'rk45'"),
    ('integrator.rtol', 0.1, r'integrator\.rtol: .*\(0, 0\.001\]'),
    ('version', 2, r'version: expected 1'),
    ('adapter.kind', 'magic', r'adapter: adapter\.kind must be one of'),
    ('adapter.gamma', [0.01, -0.01, 0.01], r'adapter\.gamma must be >= 0'),
    ('controller.r', [0.0, 1.0], r'controller: r must be positive definite'),
    ('controller.initial_estimate', 'guess', r'controller: initial_estimate must be one of'),
    ('duration', 0.0005, r'duration: expected a finite number in \[0\.001, 3600\]'),
    ('truth.variation', {'kind': 'step', 'step_time': 2.0},
     r'truth\.variation\.step_time: expected a finite number in \[0, 1\]'),
    # missing required keys
    ('truth.theta', _DELETE, r'truth\.theta: required key is missing'),
    ('controller.theta0', _DELETE, r'controller\.theta0: required key is missing'),
    ('adapter.kind', _DELETE, r'adapter\.kind: required key is missing'),
    ('version', _DELETE, r'version: required key is missing'),
    ('truth', _DELETE, r'truth: required key is missing'),
])
def test_invalid_files_name_the_file_and_the_key(tmp_path, key, value, words):
    data = _set(copy.deepcopy(_base()), key, value)
    path = _write(tmp_path, data)
    with pytest.raises(ScenarioError, match=words) as caught:
        load_scenario(path)
    assert str(path) in str(caught.value)


def test_duplicate_keys_and_broken_yaml_are_refused(tmp_path):
    text = (CONFIG / 'known.yaml').read_text(encoding='utf-8') + '\ndt: 0.002\n'
    path = tmp_path / 'dup.yaml'
    path.write_text(text, encoding='utf-8')
    with pytest.raises(ScenarioError, match=r'dup\.yaml.*duplicate key .dt'):
        load_scenario(path)
    path.write_text('truth: [1, 2\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(path)
    path.write_text('- 1\n- 2\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match=r'\(top level\): expected a mapping'):
        load_scenario(path)
    with pytest.raises(ScenarioError, match='no such scenario file'):
        load_scenario(tmp_path / 'missing.yaml')
