"""StepSeries: samples keyed by step in one chunk-grown float64 array, bounded by the data."""

from alqg_ros.core.errors import ShapeError
from alqg_ros.core.step_series import StepSeries
import numpy as np
import pytest


def test_samples_come_back_bit_for_bit_by_step():
    rng = np.random.default_rng(3)
    rows = rng.standard_normal((50, 4))
    series = StepSeries(4, chunk=8)
    for k, row in enumerate(rows):
        series[k] = row
    assert len(series) == 50
    values, have = series.dense(50)
    assert have.all()
    assert values.tobytes() == rows.tobytes()
    assert series[17].tobytes() == rows[17].tobytes()
    assert series.leading(50) == 50 and series.leading(10) == 10
    assert series.first_step() == 0


def test_a_stored_sample_is_a_copy_and_a_read_sample_too():
    series = StepSeries(2)
    row = np.array([1.0, 2.0])
    series[0] = row
    row[0] = 9.0
    got = series[0]
    got[1] = 7.0
    np.testing.assert_array_equal(series[0], [1.0, 2.0])


def test_gaps_are_reported_and_a_repeated_step_is_replaced_not_counted_twice():
    series = StepSeries(3, chunk=4)
    for k in (0, 1, 3, 4):
        series[k] = np.full(3, float(k))
    series[3] = np.full(3, 30.0)
    assert len(series) == 4
    assert 2 not in series and 3 in series and 'x' not in series
    assert series.leading(5) == 2
    values, have = series.dense(6)
    assert have.tolist() == [True, True, False, True, True, False]
    np.testing.assert_array_equal(values[3], [30.0] * 3)
    np.testing.assert_array_equal(values[2], [0.0] * 3)
    with pytest.raises(KeyError):
        series[2]


def test_a_step_far_ahead_or_negative_does_not_grow_the_buffer():
    series = StepSeries(4, chunk=16)
    series[10 ** 12] = np.ones(4)
    series[-5] = np.full(4, 2.0)
    assert series._values.nbytes == 0
    assert len(series) == 2 and 10 ** 12 in series and -5 in series
    assert series.first_step() == -5
    series[0] = np.zeros(4)
    assert series._values.shape[0] == 16
    assert series.leading(3) == 1


def test_a_sparse_step_moves_into_the_buffer_when_it_grows_to_reach_it():
    series = StepSeries(1, chunk=2)
    series[0] = [0.0]
    series[40] = [40.0]
    assert 40 in series._sparse
    for k in range(1, 40):
        series[k] = [float(k)]
    assert not series._sparse
    assert len(series) == 41 and series.leading(100) == 41
    values, have = series.dense(41)
    assert have.all() and values[:, 0].tolist() == [float(k) for k in range(41)]


def test_memory_is_the_data_times_a_small_constant():
    series = StepSeries(4)
    for k in range(60_000):
        series[k] = np.zeros(4)
    data = 60_000 * 4 * 8
    assert series._values.nbytes + series._have.nbytes <= 2.5 * data


def test_a_sample_of_the_wrong_width_is_refused():
    series = StepSeries(2)
    with pytest.raises(ShapeError, match=r'shape \(2,\)'):
        series[0] = np.zeros(3)
    with pytest.raises(ShapeError):
        StepSeries(0)
    assert len(series) == 0 and series.first_step() is None and series.leading(4) == 0
