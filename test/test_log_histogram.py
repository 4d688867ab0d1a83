"""LogHistogram: quantiles within the bin accuracy, fixed memory, exact counts and extremes."""

import math

from alqg_ros.core.errors import NonFiniteError, ParameterError
from alqg_ros.core.log_histogram import LogHistogram
import numpy as np
import pytest


def _bound(resolution):
    return math.sqrt(1.0 + resolution) - 1.0


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('resolution', [0.01, 0.1])
def test_quantiles_are_within_the_bin_accuracy_of_the_exact_ones(seed, resolution):
    rng = np.random.default_rng(seed)
    values = rng.lognormal(mean=math.log(4e-4), sigma=1.0, size=5000)
    histogram = LogHistogram(resolution=resolution)
    for value in values:
        histogram.add(value)
    for q in (0.0, 0.01, 0.25, 0.5, 0.9, 0.99, 0.999, 1.0):
        exact = float(np.quantile(values, q, method='inverted_cdf'))
        estimate = histogram.quantile(q)
        assert abs(estimate - exact) <= _bound(resolution) * exact * (1 + 1e-12), (q, exact)
    assert histogram.count == values.size
    assert histogram.minimum == values.min()
    assert histogram.maximum == values.max()
    assert histogram.mean == pytest.approx(values.mean(), rel=1e-12)


def test_memory_is_fixed_whatever_the_number_of_values():
    histogram = LogHistogram()
    size = histogram.nbytes
    rng = np.random.default_rng(3)
    for value in rng.exponential(1e-3, size=20000):
        histogram.add(value)
    assert histogram.nbytes == size
    assert histogram.count == 20000


def test_values_outside_the_range_give_the_exact_extremes():
    histogram = LogHistogram(low=1e-3, high=1.0)
    for value in (0.0, -1.0, 5e-4, 2.0, 7.0):
        histogram.add(value)
    assert histogram.quantile(0.0) == -1.0
    assert histogram.quantile(0.5) == -1.0   # the lowest bin: the smallest value seen
    assert histogram.quantile(1.0) == 7.0
    assert histogram.quantile(0.8) == 7.0


def test_empty_histogram_gives_nan_and_bad_input_is_refused():
    histogram = LogHistogram()
    assert math.isnan(histogram.quantile(0.5))
    assert histogram.summary()['n'] == 0 and math.isnan(histogram.summary()['p99'])
    assert math.isnan(histogram.minimum) and math.isnan(histogram.mean)
    with pytest.raises(NonFiniteError, match='finite'):
        histogram.add(math.nan)
    with pytest.raises(NonFiniteError):
        histogram.add(math.inf)
    assert histogram.count == 0
    with pytest.raises(ParameterError, match=r'q must be a number in \[0, 1\], got 1.5'):
        histogram.quantile(1.5)
    with pytest.raises(ParameterError, match='high must be > low'):
        LogHistogram(low=1.0, high=0.5)
    with pytest.raises(ParameterError, match='resolution'):
        LogHistogram(resolution=2.0)
    with pytest.raises(ParameterError, match='low must be a finite number > 0'):
        LogHistogram(low=0.0)


def test_summary_matches_the_quantiles():
    histogram = LogHistogram()
    for value in np.linspace(1e-4, 1e-2, 1001):
        histogram.add(value)
    summary = histogram.summary()
    assert summary == {'p50': histogram.quantile(0.5), 'p99': histogram.quantile(0.99),
                       'n': 1001}
    assert abs(summary['p50'] - 5.05e-3) <= _bound(0.01) * 5.05e-3
