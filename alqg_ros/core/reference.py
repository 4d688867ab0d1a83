"""
Wheel-rate set-points: the paper's 4 Hz square wave (chapter 2).

The paper tracks "a 4 Hz square wave" of wheel rates but gives no levels. The defaults chosen
here, 2.0 rad/s high and 1.0 rad/s low on both wheels and starting high, bracket the initial
wheel rates 2.1 and 1.5 rad/s of chapter 2, so the first edge is a step of the same size as every
later one. ``docs/scenarios.md`` records the choice; every value is configurable.

The value at step ``k`` is computed from integers only: the number of elapsed half-periods is
``(k * dt_ns) // half_period_ns``, so the offline runner and the ROS reference node, which both
call :meth:`SquareWave.value`, switch at exactly the same step and produce identical floats.
"""

from dataclasses import dataclass
from typing import Tuple

from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.timebase import NANOSECONDS_PER_SECOND, period_ns
from alqg_ros.core.validation import as_array, positive_scalar
import numpy as np


def _levels(value: object, name: str) -> Tuple[float, float]:
    """Check a per-wheel level pair and return it as a tuple of two floats."""
    array = as_array(value, name, (2,))
    return (float(array[0]), float(array[1]))


@dataclass(frozen=True)
class SquareWave:
    """
    Square wave of wheel-rate set-points ``[omega_r_ref, omega_l_ref]`` in rad/s.

    Parameters
    ----------
    frequency : float
        Frequency in Hz (the paper: 4 Hz); each level lasts half a period.
    high : tuple of float, shape (2,)
        Set-points of the high half-period, per wheel (right, left), rad/s.
    low : tuple of float, shape (2,)
        Set-points of the low half-period, per wheel, rad/s.
    start_high : bool
        Whether the wave starts with the high level at ``k = 0``.

    Raises
    ------
    ParameterError
        If ``frequency`` is not finite and positive, or if its half-period rounds to less than
        one nanosecond.
    ShapeError, NonFiniteError, InputTypeError
        If a level is not a finite pair of numbers.

    """

    frequency: float = 4.0
    high: Tuple[float, float] = (2.0, 2.0)
    low: Tuple[float, float] = (1.0, 1.0)
    start_high: bool = True

    def __post_init__(self) -> None:
        """Check and normalise the fields (levels become tuples of floats)."""
        frequency = positive_scalar(self.frequency, 'frequency')
        if not isinstance(self.start_high, (bool, np.bool_)):
            raise InputTypeError(
                f'start_high must be a bool, got {type(self.start_high).__name__}')
        object.__setattr__(self, 'frequency', frequency)
        object.__setattr__(self, 'high', _levels(self.high, 'high'))
        object.__setattr__(self, 'low', _levels(self.low, 'low'))
        object.__setattr__(self, 'start_high', bool(self.start_high))
        if self.half_period_ns < 1:
            raise ParameterError(
                f'frequency = {frequency} Hz gives a half-period below 1 ns; expected a '
                f'frequency below {NANOSECONDS_PER_SECOND / 2.0:g} Hz')

    @property
    def half_period_ns(self) -> int:
        """Half-period in integer nanoseconds, ``round(1e9 / (2 frequency))``."""
        return int(round(NANOSECONDS_PER_SECOND / (2.0 * self.frequency)))

    def half_period_index(self, k: int, dt: float) -> int:
        """
        Return the number of whole half-periods elapsed at step ``k``.

        Parameters
        ----------
        k : int
            Step index, ``k >= 0``.
        dt : float
            Control period in seconds.

        Returns
        -------
        int
            ``(k * period_ns(dt)) // half_period_ns``.

        Raises
        ------
        InputTypeError
            If ``k`` is not an integer.
        ParameterError
            If ``k`` is negative, ``dt`` is not positive or rounds to 0 ns.

        """
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            raise InputTypeError(f'k must be an integer step index, got {type(k).__name__}')
        if k < 0:
            raise ParameterError(f'k must be >= 0, got {k}')
        dt = positive_scalar(dt, 'dt')
        dt_ns = period_ns(dt)
        if dt_ns < 1:
            raise ParameterError(f'dt = {dt} s rounds to 0 ns; expected dt >= 1e-9 s')
        return (int(k) * dt_ns) // self.half_period_ns

    def is_high(self, k: int, dt: float) -> bool:
        """
        Return whether step ``k`` lies in a high half-period.

        Parameters
        ----------
        k : int
            Step index.
        dt : float
            Control period in seconds.

        Returns
        -------
        bool
            True in the high half-periods.

        """
        even = self.half_period_index(k, dt) % 2 == 0
        return even == self.start_high

    def value(self, k: int, dt: float) -> np.ndarray:
        """
        Return the set-point ``r_k = [omega_r_ref, omega_l_ref]`` of step ``k``.

        Parameters
        ----------
        k : int
            Step index (``t_k = k dt``).
        dt : float
            Control period in seconds.

        Returns
        -------
        numpy.ndarray, shape (2,)
            The set-points in rad/s (a new array).

        """
        return np.array(self.high if self.is_high(k, dt) else self.low, dtype=np.float64)
