"""Tests of the square-wave reference (alqg_ros.core.reference)."""

from alqg_ros.core.errors import InputTypeError, NonFiniteError, ParameterError, ShapeError
from alqg_ros.core.reference import SquareWave
import numpy as np
import pytest


def test_paper_wave_switches_every_125_steps_at_1ms():
    wave = SquareWave()
    values = np.array([wave.value(k, 0.001) for k in range(1000)])
    # 4 Hz: half-period 0.125 s = 125 steps; starts high.
    changes = np.flatnonzero(np.any(np.diff(values, axis=0) != 0.0, axis=1)) + 1
    assert changes.tolist() == [125, 250, 375, 500, 625, 750, 875]
    np.testing.assert_array_equal(values[0], [2.0, 2.0])
    np.testing.assert_array_equal(values[124], [2.0, 2.0])
    np.testing.assert_array_equal(values[125], [1.0, 1.0])
    np.testing.assert_array_equal(values[250], [2.0, 2.0])


def test_start_low_and_per_wheel_levels():
    wave = SquareWave(frequency=2.0, high=(3.0, -1.0), low=(0.5, 0.25), start_high=False)
    np.testing.assert_array_equal(wave.value(0, 0.01), [0.5, 0.25])
    np.testing.assert_array_equal(wave.value(24, 0.01), [0.5, 0.25])
    np.testing.assert_array_equal(wave.value(25, 0.01), [3.0, -1.0])


def test_switch_steps_do_not_depend_on_float_time_rounding():
    # 0.1 s steps: k * 0.1 in floats is 0.30000000000000004 at k = 3; integer arithmetic is not
    # fooled: a 5/3 Hz wave has a 0.3 s half-period and must switch exactly at k = 3.
    wave = SquareWave(frequency=5.0 / 3.0)
    assert wave.is_high(2, 0.1)
    assert not wave.is_high(3, 0.1)
    assert wave.half_period_index(6, 0.1) == 2


def test_value_returns_a_fresh_array():
    wave = SquareWave()
    first = wave.value(0, 0.001)
    first[0] = 99.0
    assert wave.value(0, 0.001)[0] == 2.0


@pytest.mark.parametrize('kwargs, error, words', [
    ({'frequency': 0.0}, ParameterError, 'frequency'),
    ({'frequency': -4.0}, ParameterError, 'frequency'),
    ({'frequency': float('nan')}, ParameterError, 'frequency'),
    ({'frequency': 'fast'}, InputTypeError, 'frequency'),
    ({'high': (1.0, 2.0, 3.0)}, ShapeError, 'high'),
    ({'low': (1.0, float('inf'))}, NonFiniteError, 'low'),
    ({'start_high': 'yes'}, InputTypeError, 'start_high'),
    ({'frequency': 1e10}, ParameterError, 'half-period'),
])
def test_invalid_configuration_is_rejected_with_the_field_named(kwargs, error, words):
    with pytest.raises(error, match=words):
        SquareWave(**kwargs)


@pytest.mark.parametrize('k, dt, error', [
    (-1, 0.001, ParameterError),
    (1.0, 0.001, InputTypeError),
    (True, 0.001, InputTypeError),
    (3, 0.0, ParameterError),
    (3, 1e-12, ParameterError),
])
def test_invalid_step_is_rejected(k, dt, error):
    with pytest.raises(error):
        SquareWave().value(k, dt)
