"""Tests of the oracle baseline (alqg_ros.core.oracle)."""

import math

from alqg_ros.core.adapters import AdapterConfig, AdapterInput, make_adapter
from alqg_ros.core.controller import AdaptiveLqgController, ControllerConfig
from alqg_ros.core.errors import ParameterError
from alqg_ros.core.model import NOMINAL_THETA
from alqg_ros.core.oracle import OracleAdapter
from alqg_ros.core.plant import PlantConfig, TruthSchedule
from alqg_ros.core.scenario import Scenario
from alqg_ros.core.simulation import run_offline
import numpy as np
import pytest


def test_make_adapter_builds_oracle():
    assert isinstance(make_adapter(AdapterConfig(kind='oracle')), OracleAdapter)


@pytest.mark.parametrize('variation', ['sine', 'step'])
def test_estimates_equal_truth_at_every_step(variation):
    truth = TruthSchedule(variation=variation, frequency=2.0, factors=(3.0, 1.0, 1.0),
                          step_time=0.1)
    scenario = Scenario(
        name='oracle', duration=0.2, plant=PlantConfig(truth=truth),
        controller=ControllerConfig(adapter=AdapterConfig(kind='oracle')))
    record = run_offline(scenario)
    np.testing.assert_array_equal(record.theta_hat, record.theta_true)
    assert record.meta['riccati_failures'] == 0


def test_oracle_on_constant_truth_equals_the_known_model():
    # With a constant truth the oracle is the fixed model started at the truth: same commands.
    y0 = np.array([2.1, 1.5, 0.0, 0.0])
    known = AdaptiveLqgController(ControllerConfig(theta0=NOMINAL_THETA,
                                                   adapter=AdapterConfig(kind='none')))
    oracle = AdaptiveLqgController(ControllerConfig(theta0=np.array([0.1, 1.0, 1.0]),
                                                    adapter=AdapterConfig(kind='oracle')))
    known.reset(y0)
    oracle.reset(y0)
    y = y0
    for k in range(50):
        a = known.step(y, np.array([2.0, 2.0]))
        b = oracle.step(y, np.array([2.0, 2.0]), theta_true=NOMINAL_THETA)
        np.testing.assert_allclose(b.u, a.u, rtol=1e-9, atol=1e-9)
        y = y + 0.001 * np.array([1.0, -1.0, 0.1, 0.1]) * math.cos(k)


def test_missing_truth_raises():
    adapter = make_adapter(AdapterConfig(kind='oracle'))
    y = np.zeros(4)
    with pytest.raises(ParameterError, match='theta_true'):
        adapter.update(AdapterInput(k=0, dt=1e-3, theta=NOMINAL_THETA, x_hat=y, y=y,
                                    u_prev=np.zeros(2)))


def test_truth_of_zero_is_used_verbatim():
    adapter = make_adapter(AdapterConfig(kind='oracle'))
    y = np.zeros(4)
    out = adapter.update(AdapterInput(k=0, dt=1e-3, theta=NOMINAL_THETA, x_hat=y, y=y,
                                      u_prev=np.zeros(2), theta_true=np.zeros(3)))
    np.testing.assert_array_equal(out.theta, np.zeros(3))
    assert not out.at_lower.any() and not out.at_upper.any()
