"""
Quantiles of a stream of positive values in fixed memory at constant cost per value.

:class:`LogHistogram` counts values in geometrically spaced bins between ``low`` and
``high``: bin ``i`` holds ``[low (1 + resolution)^i, low (1 + resolution)^(i+1))``, plus one
bin below ``low`` and one at or above ``high``. Adding a value is one logarithm and one
increment, whatever the number of values seen; a quantile is one cumulative sum over the fixed
number of bins. The plant node keeps its command latencies in one (docs/ros_graph.md).

Accuracy (a choice, against a P-square estimator, which also needs constant memory but has no
error bound): the quantile returned lies in the same bin as the exact order statistic, so its
relative error is at most ``sqrt(1 + resolution) - 1`` (0.5 % for the default 1 %) for values
in ``[low, high)``; below ``low`` the smallest value seen is returned, at or above ``high`` the
largest. ``count``, ``minimum``, ``maximum`` and ``mean`` are exact.
"""

import math
from typing import Dict

from alqg_ros.core.errors import NonFiniteError, ParameterError
import numpy as np


class LogHistogram:
    """
    Counts of values in log-spaced bins, for quantiles of an unbounded stream.

    Parameters
    ----------
    low : float
        Lower edge of the first regular bin (> 0). Default 1e-6 (1 us, for latencies in s).
    high : float
        Upper edge of the last regular bin (> ``low``). Default 100.0.
    resolution : float
        Relative width of a bin, in (0, 1]. Default 0.01.

    Raises
    ------
    ParameterError
        If the edges or the resolution are out of range.

    """

    def __init__(self, low: float = 1e-6, high: float = 100.0,
                 resolution: float = 0.01) -> None:
        """Create the empty histogram with its fixed bins."""
        for name, value in (('low', low), ('high', high), ('resolution', resolution)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f'{name} must be a finite number > 0, got {value!r}')
        if not high > low:
            raise ParameterError(f'high must be > low, got low={low!r}, high={high!r}')
        if resolution > 1.0:
            raise ParameterError(f'resolution must be in (0, 1], got {resolution!r}')
        self._low = float(low)
        self._high = float(high)
        self._log_low = math.log(self._low)
        self._log_step = math.log1p(resolution)
        self._regular = int(math.ceil((math.log(self._high) - self._log_low) / self._log_step))
        # bin 0: below low; 1 .. regular: the regular bins; regular + 1: at or above high
        self._counts = np.zeros(self._regular + 2, dtype=np.int64)
        self._count = 0
        self._sum = 0.0
        self._min = math.inf
        self._max = -math.inf

    @property
    def count(self) -> int:
        """Return the number of values added."""
        return self._count

    @property
    def minimum(self) -> float:
        """Return the smallest value added (NaN when empty)."""
        return self._min if self._count else math.nan

    @property
    def maximum(self) -> float:
        """Return the largest value added (NaN when empty)."""
        return self._max if self._count else math.nan

    @property
    def mean(self) -> float:
        """Return the mean of the values added (NaN when empty)."""
        return self._sum / self._count if self._count else math.nan

    @property
    def nbytes(self) -> int:
        """Return the size of the bin counts in bytes, fixed at construction."""
        return int(self._counts.nbytes)

    def add(self, value: float) -> None:
        """
        Count one value.

        Parameters
        ----------
        value : float
            The value; values <= ``low`` (zero and negative included) go to the lowest bin.

        Raises
        ------
        NonFiniteError
            If ``value`` is NaN or infinite (nothing is counted then).

        """
        value = float(value)
        if not math.isfinite(value):
            raise NonFiniteError(f'value must be finite, got {value!r}')
        if value < self._low:
            index = 0
        elif value >= self._high:
            index = self._regular + 1
        else:
            index = min(self._regular, 1 + int((math.log(value) - self._log_low)
                                               / self._log_step))
        self._counts[index] += 1
        self._count += 1
        self._sum += value
        if value < self._min:
            self._min = value
        if value > self._max:
            self._max = value

    def quantile(self, q: float) -> float:
        """
        Return the nearest-rank ``q`` quantile, within the bin accuracy.

        The exact value is the smallest value ``v`` added such that at least ``ceil(q n)``
        values are ``<= v`` (numpy's ``method='inverted_cdf'``); the result is the geometric
        centre of its bin, clipped to ``[minimum, maximum]``.

        Parameters
        ----------
        q : float
            The quantile, in [0, 1].

        Returns
        -------
        float
            The estimate (NaN when empty).

        Raises
        ------
        ParameterError
            If ``q`` is outside [0, 1].

        """
        if not (isinstance(q, (int, float)) and 0.0 <= q <= 1.0):
            raise ParameterError(f'q must be a number in [0, 1], got {q!r}')
        if not self._count:
            return math.nan
        rank = max(1, int(math.ceil(q * self._count - 1e-9)))
        index = int(np.searchsorted(np.cumsum(self._counts), rank))
        if index == 0:
            return self._min
        if index == self._regular + 1:
            return self._max
        centre = math.exp(self._log_low + (index - 0.5) * self._log_step)
        return min(max(centre, self._min), self._max)

    def summary(self) -> Dict[str, float]:
        """
        Return the median, the 99th percentile and the count.

        Returns
        -------
        dict
            ``{'p50': ..., 'p99': ..., 'n': ...}`` (NaN percentiles when empty).

        """
        return {'p50': self.quantile(0.5), 'p99': self.quantile(0.99), 'n': self._count}
