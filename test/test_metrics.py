"""Tests of the metrics (alqg_ros.core.metrics) on synthetic records with known answers."""

import math

from alqg_ros.core.errors import InputTypeError, ShapeError
from alqg_ros.core.metrics import compute_metrics, edges, METRIC_DEFINITIONS, segments
from alqg_ros.core.run_record import RunRecord
import numpy as np
import pytest


DT = 0.01


def _record(r, omega=None, x_hat_offset=(0.0, 0.0, 0.0, 0.0), u=None, theta_hat=None,
            theta_true=None):
    """Build a record whose true rates are ``omega`` (default: perfect tracking)."""
    r = np.asarray(r, dtype=float)
    n = r.shape[0]
    omega = r.copy() if omega is None else np.asarray(omega, dtype=float)
    x_true = np.zeros((n, 4))
    x_true[:, :2] = omega
    x_true[:, 2:] = 0.05
    x_hat = x_true + np.asarray(x_hat_offset)
    theta_true = np.tile([1.0, 2.0, 4.0], (n, 1)) if theta_true is None else theta_true
    theta_hat = theta_true.copy() if theta_hat is None else theta_hat
    u = np.ones((n, 2)) if u is None else u
    return RunRecord(dt=DT, t=np.arange(n) * DT, x_true=x_true, y=x_true.copy(), x_hat=x_hat,
                     u=u, r=r, theta_hat=theta_hat, theta_true=theta_true)


def _square(n_half=10, halves=4, high=2.0, low=1.0):
    """Return a square wave starting low: ``halves`` segments of ``n_half`` samples each."""
    levels = [low if i % 2 == 0 else high for i in range(halves)]
    column = np.repeat(levels, n_half)
    return np.column_stack([column, column])


def test_edges_and_segments_come_from_the_recorded_set_points():
    record = _record(_square())
    assert edges(record) == [10, 20, 30]
    assert segments(record) == [(0, 10), (10, 20), (20, 30), (30, 40)]


def test_perfect_tracking_has_zero_errors_and_settles_at_once():
    metrics = compute_metrics(_record(_square()))
    assert metrics['rms_tracking_error'] == 0.0
    assert metrics['overshoot'] == 0.0
    assert metrics['steady_state_error'] == 0.0
    assert metrics['settling_time'] == 0.0
    assert metrics['settled_fraction'] == 1.0


def test_constant_lag_gives_its_size_and_never_settles():
    r = _square()
    metrics = compute_metrics(_record(r, omega=r - 0.1))
    assert metrics['rms_tracking_error'] == pytest.approx(0.1)
    assert metrics['steady_state_error'] == pytest.approx(0.1)
    assert metrics['steady_state_bias'] == pytest.approx(0.1)
    # Rising edges: 0.1 below the new set-point is no overshoot; falling edges (2 -> 1): 0.1
    # below 1 is an overshoot of 10 % of the unit step.
    assert metrics['overshoot'] == pytest.approx(10.0)
    # 0.1 is outside the 5 % band (0.05) of a unit step: no edge settles; each counts as the
    # whole 10-sample segment.
    assert metrics['settled_fraction'] == 0.0
    assert metrics['settling_time'] == pytest.approx(10 * DT)


def test_overshoot_and_settling_of_hand_made_transients():
    r = _square()
    omega = r.copy()
    omega[12, 0] = 2.3    # rising edge at 10 (1 -> 2): 30 % overshoot, outside until 12
    omega[21, 1] = 0.8    # falling edge at 20 (2 -> 1): 20 % overshoot
    omega[33, 0] = 2.04   # rising edge at 30: 4 %, inside the 5 % band: settled at once
    metrics = compute_metrics(_record(r, omega=omega))
    assert metrics['overshoot'] == pytest.approx(30.0)
    assert metrics['settling_time'] == pytest.approx(3 * DT)   # 12 is the last sample out
    assert metrics['settled_fraction'] == 1.0
    expected_rms = math.sqrt((0.3 ** 2 + 0.2 ** 2 + 0.04 ** 2) / (40 * 2))
    assert metrics['rms_tracking_error'] == pytest.approx(expected_rms)


def test_undershoot_of_a_rising_edge_is_not_overshoot():
    r = _square(halves=2)
    omega = r.copy()
    omega[10:15, :] = 1.5   # slow rise: below the new set-point of 2
    metrics = compute_metrics(_record(r, omega=omega))
    assert metrics['overshoot'] == 0.0
    assert metrics['settling_time'] == pytest.approx(5 * DT)


def test_only_the_wheel_that_steps_counts():
    r = np.column_stack([np.repeat([1.0, 2.0], 10), np.full(20, 1.5)])
    omega = r.copy()
    omega[15, 1] = 3.0     # left wheel has no step: its excursion is not an overshoot
    omega[11, 0] = 2.5     # right wheel: 50 %
    metrics = compute_metrics(_record(r, omega=omega))
    assert metrics['overshoot'] == pytest.approx(50.0)


def test_steady_state_uses_only_the_last_fifth_of_each_segment():
    r = _square()
    omega = r.copy()
    omega[0, :] += 10.0      # start of a segment: not steady state
    omega[8, 0] -= 0.5       # last 2 of the 10 samples of segment 0
    omega[9, 0] -= 0.5
    metrics = compute_metrics(_record(r, omega=omega))
    # 4 segments x 2 samples x 2 wheels = 16 values, two of them 0.5.
    assert metrics['steady_state_error'] == pytest.approx(1.0 / 16.0)
    assert metrics['steady_state_bias'] == pytest.approx(1.0 / 16.0)
    assert metrics['rms_tracking_error'] > 1.0


def test_estimation_errors_are_separated_into_rates_and_torques():
    metrics = compute_metrics(_record(_square(), x_hat_offset=(0.3, -0.3, 0.1, -0.1)))
    assert metrics['rms_estimation_error_rates'] == pytest.approx(0.3)
    assert metrics['rms_estimation_error_torques'] == pytest.approx(0.1)


def test_parameter_errors_are_relative_to_the_truth():
    n = 40
    truth = np.tile([1.0, 2.0, 4.0], (n, 1))
    estimate = truth.copy()
    estimate[:, 0] = 1.2
    estimate[-1] = [1.5, 2.0, 3.0]
    metrics = compute_metrics(_record(_square(), theta_hat=estimate, theta_true=truth))
    assert metrics['final_parameter_error_k_f'] == pytest.approx(0.5)
    assert metrics['final_parameter_error_k_bw_r'] == 0.0
    assert metrics['final_parameter_error_k_bw_l'] == pytest.approx(0.25)
    assert metrics['mean_parameter_error_k_f'] == pytest.approx((39 * 0.2 + 0.5) / 40)
    assert metrics['mean_parameter_error_k_bw_l'] == pytest.approx(1.0 / 40 / 4.0)


def test_voltage_metrics():
    u = np.full((40, 2), 3.0)
    u[5, 1] = -7.0
    metrics = compute_metrics(_record(_square(), u=u))
    assert metrics['peak_voltage'] == 7.0
    assert metrics['rms_voltage'] == pytest.approx(math.sqrt((79 * 9.0 + 49.0) / 80))


def test_constant_reference_has_undefined_step_metrics():
    metrics = compute_metrics(_record(np.ones((30, 2))))
    assert math.isnan(metrics['overshoot'])
    assert math.isnan(metrics['settling_time'])
    assert metrics['steady_state_error'] == 0.0


def test_every_metric_is_defined_and_returned_in_order():
    metrics = compute_metrics(_record(_square()))
    assert list(metrics) == list(METRIC_DEFINITIONS)
    for definition in METRIC_DEFINITIONS.values():
        assert definition.definition and definition.units


def test_invalid_records_are_rejected():
    with pytest.raises(InputTypeError, match='RunRecord'):
        compute_metrics({'r': [1.0]})
    with pytest.raises(ShapeError, match='at least one'):
        compute_metrics(_record(np.zeros((0, 2))))
