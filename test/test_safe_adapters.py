"""Tests of the issue-11 adapters: noise_aware, supervised, joint_ekf, and the import graph."""

import ast
import dataclasses
import math
import pathlib

from alqg_ros.core.adapters import AdapterConfig, AdapterInput, make_adapter, ParameterBounds
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.joint_ekf_adapter import JointEkfAdapter
from alqg_ros.core.metrics import compute_metrics
from alqg_ros.core.model import NOMINAL_THETA
from alqg_ros.core.noise_aware_adapter import NoiseAwareAdapter, NoiseAwareOptions
from alqg_ros.core.plant import Plant, PlantConfig
from alqg_ros.core.simulation import run_offline
from alqg_ros.core.supervised_adapter import SupervisedAdapter
from alqg_ros.experiments.scenario_file import load_scenario, scenario_from_dict, scenario_to_dict
import numpy as np
import pytest


CORE = pathlib.Path(__file__).resolve().parents[1] / 'alqg_ros' / 'core'
WRONG_START = np.array([0.1, 2.0 * math.pi, 2.0 * math.pi])
#: The sensor noise of eq. 1.22 (std = sqrt(diag W)).
PAPER_NOISE = [math.sqrt(2e-4)] * 2 + [0.01, 0.01]
#: Ten times the sensor noise of eq. 1.22 (std = 10 sqrt(diag W)).
NOISE_10X = [10.0 * math.sqrt(2e-4)] * 2 + [0.1, 0.1]


def _drive(adapter, plant, theta, steps, hold=20, seed=0):
    """Run the adapter on measurements of ``plant`` under held random voltages."""
    rng = np.random.default_rng(seed)
    y_prev, u_prev, u = None, np.zeros(2), np.zeros(2)
    out = None
    for k in range(steps):
        y = plant.measure()
        out = adapter.update(AdapterInput(k=k, dt=plant.config.dt, theta=theta, x_hat=y, y=y,
                                          u_prev=u_prev, y_prev=y_prev))
        theta = out.theta
        if k % hold == 0:
            u = rng.uniform(-50.0, 50.0, 2)
        plant.step(u)
        y_prev, u_prev = y, u
    return out


def _variant(base, adapter_kind, noise=None, frequency=None, duration=None, options=None):
    data = scenario_to_dict(load_scenario(base))
    data['adapter'] = {'kind': adapter_kind, 'options': options or {}}
    if noise is not None:
        data['noise']['sensor_std'] = noise
    if frequency is not None:
        data['truth']['variation']['frequency'] = frequency
    if duration is not None:
        data['duration'] = duration
    return scenario_from_dict(data)


def _rms(base, kind, **changes):
    return compute_metrics(run_offline(_variant(base, kind, **changes)))['rms_tracking_error']


def test_adapter_kinds_do_not_import_the_registry():
    # The registry (adapters.py) imports the kinds; no kind may import it back (issue 11:
    # adapters.py and rls_adapter.py used to import each other).
    kinds = ('rls_adapter', 'noise_aware_adapter', 'supervised_adapter', 'joint_ekf_adapter',
             'oracle', 'basic_adapters', 'adapter_types', 'regressors')
    for module in kinds:
        tree = ast.parse((CORE / f'{module}.py').read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert 'alqg_ros.core.adapters' not in imported, module


@pytest.mark.parametrize('kind, cls', [('noise_aware', NoiseAwareAdapter),
                                       ('supervised', SupervisedAdapter),
                                       ('joint_ekf', JointEkfAdapter)])
def test_make_adapter_builds_the_new_kinds(kind, cls):
    adapter = make_adapter(AdapterConfig(kind=kind))
    assert isinstance(adapter, cls)


@pytest.mark.parametrize('kind, options', [
    ('noise_aware', {'forgetting': [0.9, 1.5]}),
    ('noise_aware', {'filter_bandwidth': [0.0, 30.0]}),
    ('noise_aware', {'dead_zone_sigmas': -1.0}),
    ('noise_aware', {'colour': 1}),
    ('supervised', {'window': 5}),
    ('supervised', {'decision_period': 50, 'window': 30}),
    ('supervised', {'margin': 1.0}),
    ('supervised', {'min_window': 1}),
    ('supervised', {'min_window': 40, 'window': 30}),
    ('supervised', {'inner': 'supervised'}),
    ('supervised', {'inner': 'none'}),
    ('joint_ekf', {'parameter_rate': [0.0, 1.0, 1.0]}),
])
def test_bad_options_are_refused_with_the_range(kind, options):
    with pytest.raises(ParameterError):
        AdapterConfig(kind=kind, options=options)


def test_an_unknown_inner_kind_is_refused_when_built():
    with pytest.raises(ParameterError, match='adapter.kind must be one of'):
        make_adapter(AdapterConfig(kind='supervised', options={'inner': 'magic'}))


def test_noise_aware_converges_from_the_papers_wrong_start_under_ten_times_the_noise():
    # 10x the sensor noise of eq. 1.22 (torque std 0.1 N m); held random voltages of +-50 V.
    # The plain RLS differences amplify that noise by sqrt(2) / dt; the noise-aware filter
    # must still end within 10 % of the truth after 1.5 s.
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0), sensor_noise_std=NOISE_10X, seed=3))
    adapter = make_adapter(AdapterConfig(kind='noise_aware'))
    adapter.reset(WRONG_START)
    out = _drive(adapter, plant, WRONG_START.copy(), 1500)
    relative = np.abs(out.theta - NOMINAL_THETA) / NOMINAL_THETA
    assert np.all(relative < 0.10), relative


def test_joint_ekf_converges_from_the_papers_wrong_start_at_the_papers_noise():
    # The EKF's random-walk tuning follows variation; at 10x the noise its k_bw estimates
    # wander by 40-55 % (docs/adapters.md), so it is held to the noise of eq. 1.22 here.
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0), seed=3,
                              sensor_noise_std=PAPER_NOISE))
    adapter = make_adapter(AdapterConfig(kind='joint_ekf'))
    adapter.reset(WRONG_START)
    out = _drive(adapter, plant, WRONG_START.copy(), 1500)
    relative = np.abs(out.theta - NOMINAL_THETA) / NOMINAL_THETA
    assert np.all(relative < 0.10), relative


def test_noise_aware_bias_compensation_uses_the_modelled_noise():
    # The compensation term is the filtered-regressor noise that the sensor variances imply:
    # a larger modelled variance must move the estimate (and zero would not be allowed).
    estimates = []
    for variance in ((2e-4, 2e-4, 1e-4, 1e-4), (2e-2, 2e-2, 1e-2, 1e-2)):
        plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0), sensor_noise_std=NOISE_10X, seed=5))
        adapter = NoiseAwareAdapter(AdapterConfig(kind='noise_aware'),
                                    sensor_variance=variance)
        adapter.reset(WRONG_START)
        estimates.append(_drive(adapter, plant, WRONG_START.copy(), 400).theta)
    assert not np.allclose(estimates[0], estimates[1])
    with pytest.raises(ParameterError):
        NoiseAwareOptions(sensor_variance=(0.0, 1.0, 1.0, 1.0))


def test_noise_aware_at_rest_neither_updates_nor_forgets():
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0)))
    adapter = make_adapter(AdapterConfig(kind='noise_aware'))
    adapter.reset(WRONG_START)
    theta = WRONG_START.copy()
    y = plant.measure()
    for k in range(300):
        out = adapter.update(AdapterInput(k=k, dt=1e-3, theta=theta, x_hat=y, y=y,
                                          u_prev=np.zeros(2), y_prev=None if k == 0 else y))
        theta = out.theta
    np.testing.assert_array_equal(theta, WRONG_START)
    assert np.all(adapter.dead_zone_skips == 299)


def test_estimates_stay_in_bounds_and_finite_under_wild_inputs():
    bounds = ParameterBounds()
    rng = np.random.default_rng(2)
    for kind in ('noise_aware', 'supervised', 'joint_ekf'):
        adapter = make_adapter(AdapterConfig(kind=kind))
        theta = WRONG_START.copy()
        adapter.reset(theta)
        y_prev = None
        for k in range(200):
            y = rng.normal(0.0, 50.0, 4)
            out = adapter.update(AdapterInput(k=k, dt=1e-3, theta=theta, x_hat=y, y=y,
                                              u_prev=rng.normal(0.0, 1e3, 2), y_prev=y_prev))
            theta = out.theta
            assert np.all(np.isfinite(theta)), kind
            assert np.all(theta >= bounds.lower) and np.all(theta <= bounds.upper), kind
            y_prev = y


class _Proposer:
    """An inner adapter that proposes a fixed model from step ``start`` on."""

    name = 'proposer'

    def __init__(self, proposal, start):
        self._proposal = np.asarray(proposal, dtype=np.float64)
        self._start = start

    def reset(self, theta0):
        pass

    def update(self, data):
        theta = self._proposal if data.k >= self._start else data.theta
        flags = np.zeros(3, dtype=bool)
        return type('Out', (), {'theta': np.array(theta), 'at_lower': flags,
                                'at_upper': flags})()


def _supervise(proposal, truth, steps=120, seed=0):
    config = AdapterConfig(kind='supervised', options={'window': 30, 'decision_period': 5})
    supervisor = SupervisedAdapter(config, _Proposer(proposal, start=40))
    supervisor.reset(WRONG_START)
    plant = Plant(PlantConfig(x0=(0.0, 0.0, 0.0, 0.0),
                              truth=dataclasses.replace(
                                  PlantConfig().truth, nominal=tuple(truth)),
                              sensor_noise_std=PAPER_NOISE, seed=seed))
    out = _drive(supervisor, plant, WRONG_START.copy(), steps)
    return supervisor, out


def test_supervisor_accepts_a_model_that_predicts_better():
    supervisor, out = _supervise(NOMINAL_THETA, NOMINAL_THETA)
    np.testing.assert_array_equal(out.theta, NOMINAL_THETA)
    assert np.all(supervisor.accepted >= 1)


def test_supervisor_refuses_a_model_that_predicts_worse():
    # The truth is the wrong start; the proposal (nominal) is wrong: it must never be used.
    supervisor, out = _supervise(NOMINAL_THETA, WRONG_START)
    np.testing.assert_array_equal(out.theta, WRONG_START)
    assert np.all(supervisor.refused >= 1)
    assert np.all(supervisor.accepted == supervisor.reverted)


def test_supervised_is_not_worse_than_no_adaptation_at_ten_times_the_noise():
    # Issue 11's case: RLS alone is worse than no adaptation at 10x noise (its k_bw settles
    # about twice too high); noise_aware and supervised (noise_aware inside) may not be. The
    # issue's 1 s run.
    none = _rms('sensor_noise', 'none', noise=NOISE_10X)
    assert _rms('sensor_noise', 'rls', noise=NOISE_10X) > 1.05 * none
    assert _rms('sensor_noise', 'noise_aware', noise=NOISE_10X) <= 1.02 * none
    assert _rms('sensor_noise', 'supervised', noise=NOISE_10X) <= 1.02 * none


def test_supervised_runs_are_deterministic():
    scenario = _variant('sensor_noise', 'supervised', duration=0.1)
    first, second = run_offline(scenario), run_offline(scenario)
    np.testing.assert_array_equal(first.theta_hat, second.theta_hat)
    assert first.meta['supervisor_accepted'] == second.meta['supervisor_accepted']
