"""Message <-> array conversions: exact round trips and the rejection of bad input."""

import math

from alqg_ros.core.errors import InputTypeError, NonFiniteError, ParameterError, ShapeError
from alqg_ros.ros import conversions
from diagnostic_msgs.msg import DiagnosticStatus
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=50, deadline=None)
@given(st.integers(min_value=0, max_value=2 ** 62), st.lists(finite, min_size=4, max_size=4))
def test_state_round_trip_is_exact(stamp_ns, x):
    msg = conversions.state_message(stamp_ns, x, [0.5, -0.25])
    stamp, back = conversions.state_from_joint_state(msg)
    assert stamp == stamp_ns
    assert back.tolist() == [float(v) for v in x]
    assert list(msg.name) == list(conversions.JOINT_NAMES)
    assert list(msg.position) == [0.5, -0.25]


@settings(max_examples=50, deadline=None)
@given(st.lists(finite, min_size=2, max_size=2))
def test_command_round_trip_is_exact(u):
    msg = conversions.array_message(u)
    assert conversions.command_from_message(msg, math.inf).tolist() == u


def test_stamp_splits_seconds_and_nanoseconds():
    stamp = conversions.stamp_from_ns(3 * 10 ** 9 + 7)
    assert (stamp.sec, stamp.nanosec) == (3, 7)
    assert conversions.ns_from_stamp(stamp) == 3 * 10 ** 9 + 7


@pytest.mark.parametrize('bad', [-1, 1.5, True, 'x'])
def test_stamp_rejects_non_integers_and_negatives(bad):
    with pytest.raises((InputTypeError, ParameterError)):
        conversions.stamp_from_ns(bad)


@pytest.mark.parametrize('data, error', [
    ([1.0], ShapeError),
    ([1.0, 2.0, 3.0], ShapeError),
    ([], ShapeError),
    ([math.nan, 0.0], NonFiniteError),
    ([0.0, math.inf], NonFiniteError),
    ([0.0, -math.inf], NonFiniteError),
    ([2e6, 0.0], ParameterError),
])
def test_bad_commands_are_refused_with_a_reason(data, error):
    msg = Float64MultiArray(data=data)
    with pytest.raises(error) as info:
        conversions.command_from_message(msg, 1e6)
    assert 'command' in str(info.value)


def test_bad_measurements_are_refused():
    good = conversions.state_message(0, [1.0, 2.0, 3.0, 4.0])
    cases = []
    short = JointState(name=list(conversions.JOINT_NAMES), velocity=[1.0], effort=[1.0, 2.0])
    cases.append((short, ShapeError))
    nan = JointState(name=list(conversions.JOINT_NAMES), velocity=[math.nan, 1.0],
                     effort=[1.0, 2.0])
    cases.append((nan, NonFiniteError))
    names = JointState(name=['a', 'b'], velocity=[1.0, 1.0], effort=[1.0, 2.0])
    cases.append((names, ShapeError))
    absurd = JointState(name=list(conversions.JOINT_NAMES), velocity=[1e9, 1.0],
                        effort=[1.0, 2.0])
    cases.append((absurd, ParameterError))
    for msg, error in cases:
        with pytest.raises(error):
            conversions.state_from_joint_state(msg, rate_limit=1e4, torque_limit=1e4)
    assert conversions.state_from_joint_state(good, rate_limit=1e4)[1].tolist() == [
        1.0, 2.0, 3.0, 4.0]


def test_unnamed_joint_states_are_accepted_in_order():
    msg = JointState(velocity=[1.0, 2.0], effort=[3.0, 4.0])
    assert conversions.state_from_joint_state(msg)[1].tolist() == [1.0, 2.0, 3.0, 4.0]


def test_setpoint_reads_velocity_only():
    msg = conversions.joint_state_message(5, [2.0, 1.0], ())
    stamp, r = conversions.setpoint_from_joint_state(msg)
    assert stamp == 5 and r.tolist() == [2.0, 1.0]
    assert list(msg.effort) == []


def test_twist_round_trip_and_limits():
    msg = conversions.twist_message(0, 0.3, -1.25)
    assert conversions.twist_from_message(msg) == (0.3, -1.25)
    msg.twist.linear.x = math.nan
    with pytest.raises(NonFiniteError):
        conversions.twist_from_message(msg)
    msg.twist.linear.x = 100.0
    with pytest.raises(ParameterError):
        conversions.twist_from_message(msg, linear_limit=10.0)


def test_diagnostic_values_are_exact_reprs():
    k_f = 0.1 + 1e-17 * 3
    value = 2.0 * math.pi
    status = conversions.diagnostic_status('alqg/controller', conversions.LEVEL_WARN, 'm',
                                           {'k_f': k_f, 'k_bw_r': value, 'n': 3, 'ok': True})
    array = conversions.diagnostic_array(1000, [status])
    values = conversions.diagnostic_values(array, 'alqg/controller')
    assert float(values['k_f']) == k_f
    assert float(values['k_bw_r']) == value
    assert values['n'] == '3' and values['ok'] == 'true'
    assert conversions.diagnostic_level(array.status[0]) == conversions.LEVEL_WARN
    assert array.status[0].level == DiagnosticStatus.WARN


def test_diagnostic_level_must_be_known():
    with pytest.raises(ParameterError):
        conversions.diagnostic_status('x', 7, 'm', {})


def test_levels_match_the_message_constants():
    assert [conversions.LEVEL_OK, conversions.LEVEL_WARN, conversions.LEVEL_ERROR] == [
        DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0]]


def test_array_message_copies_values_unchanged():
    values = np.array([0.1, 1.0 / 3.0, -2.5e-300])
    assert conversions.array_from_message(conversions.array_message(values), 3, 'x').tolist() \
        == values.tolist()


@given(st.integers(0, 10 ** 12), st.lists(st.floats(allow_nan=False), min_size=4, max_size=4),
       st.one_of(st.none(), st.lists(st.floats(allow_nan=False), min_size=2, max_size=2)))
@settings(max_examples=100, deadline=None)
def test_encoders_serialise_what_the_message_builders_build(stamp_ns, x, position):
    state = conversions.StateEncoder()(stamp_ns, x, position)
    assert deserialize_message(state, JointState) == conversions.state_message(
        stamp_ns, x, position)
    _same_bytes_as_rclpy(state, conversions.state_message(stamp_ns, x, position))
    setpoint = conversions.SetpointEncoder()(stamp_ns, x[:2])
    assert deserialize_message(setpoint, JointState) == conversions.joint_state_message(
        stamp_ns, x[:2], ())
    _same_bytes_as_rclpy(setpoint, conversions.joint_state_message(stamp_ns, x[:2], ()))
    array = conversions.encode_array(x[1:])
    assert deserialize_message(array, Float64MultiArray) == conversions.array_message(x[1:])
    _same_bytes_as_rclpy(array, conversions.array_message(x[1:]))
    clock = conversions.encode_clock(stamp_ns)
    assert deserialize_message(clock, Clock) == conversions.clock_message(stamp_ns)
    assert clock == serialize_message(conversions.clock_message(stamp_ns))


def _same_bytes_as_rclpy(ours, msg):
    """Equal to rclpy's bytes except its padding (rclpy leaves stale bytes there, we zeros)."""
    theirs = serialize_message(msg)
    assert len(theirs) - 12 <= len(ours) <= len(theirs)
    differ = [i for i in range(len(ours)) if ours[i] != theirs[i]]
    assert all(ours[i] == 0 for i in differ), differ
