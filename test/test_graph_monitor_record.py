"""GraphMonitor's record from its StepSeries: exact values, held steps, the first gap named."""

import types

from alqg_ros.core.errors import ShapeError
from alqg_ros.core.run_record import SERIES_WIDTHS
from alqg_ros.core.step_series import StepSeries
from alqg_ros.ros.graph_monitor import GraphMonitor
import numpy as np
import pytest

NAMES = ('y', 'x_true', 'x_hat', 'r', 'u', 'theta_hat', 'theta_true')


def _monitor(steps_of):
    """Return the state build_record reads (no node: the method needs series and dt only)."""
    series = {}
    for name in NAMES:
        series[name] = StepSeries(SERIES_WIDTHS[name], chunk=4)
        for k in steps_of.get(name, range(10)):
            series[name][k] = np.full(SERIES_WIDTHS[name], k + 0.1 * NAMES.index(name))
    return types.SimpleNamespace(series=series, _dt=0.01)


def test_a_complete_monitor_gives_every_sample_bit_for_bit():
    monitor = _monitor({})
    record = GraphMonitor.build_record(monitor, 10, meta={'scenario': 's'})
    for name in NAMES:
        expected = np.arange(10)[:, None] + 0.1 * NAMES.index(name) + np.zeros(
            SERIES_WIDTHS[name])
        assert getattr(record, name).tobytes() == expected.tobytes()
    assert record.meta == {'scenario': 's'}
    assert GraphMonitor.is_complete(monitor, 10)
    assert GraphMonitor.steps_complete(monitor, 12) == 10


def test_without_hold_the_first_missing_step_is_named():
    monitor = _monitor({'u': [0, 1, 2, 4, 5, 6, 7, 8, 9], 'r': [0, 1, 2, 3, 5, 6, 7, 8, 9]})
    with pytest.raises(ShapeError, match=r'step 3 of u never arrived \(9 of 10 steps'):
        GraphMonitor.build_record(monitor, 10)
    assert GraphMonitor.missing_steps(monitor, 10) == {'u': 1, 'r': 1}
    assert GraphMonitor.steps_complete(monitor, 10) == 3
    assert not GraphMonitor.is_complete(monitor, 10)


def test_hold_repeats_the_previous_step_and_fills_leading_steps_with_the_first():
    monitor = _monitor({'u': [2, 3, 6], 'x_hat': [1, 2, 3, 4, 5, 6, 7, 8, 9]})
    record = GraphMonitor.build_record(monitor, 8, hold=True)
    u = NAMES.index('u') * 0.1
    assert record.u[:, 0].tolist() == [2 + u, 2 + u, 2 + u, 3 + u, 3 + u, 3 + u, 6 + u, 6 + u]
    assert record.x_hat[0].tolist() == record.x_hat[1].tolist()
    assert record.meta['held_samples'] == {'y': 0, 'x_true': 0, 'x_hat': 1, 'r': 0, 'u': 5,
                                           'theta_hat': 0, 'theta_true': 0}
    assert GraphMonitor.is_complete_for_hold(monitor, 8)


def test_hold_cannot_invent_a_series_that_never_arrived():
    monitor = _monitor({'theta_hat': []})
    with pytest.raises(ShapeError, match='step 0 of theta_hat never arrived'):
        GraphMonitor.build_record(monitor, 5, hold=True)
    assert not GraphMonitor.is_complete_for_hold(monitor, 5)
