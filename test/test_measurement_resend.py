"""MeasurementResend: copies only for a new controller, after the period, then every period."""

from alqg_ros.ros.measurement_resend import MeasurementResend


def _resend(period=0.5, always=False):
    resend = MeasurementResend(period, always)
    resend.known_publishers({'a'})
    resend.published(0.0)
    return resend


def test_no_copy_without_a_new_command_publisher_however_long_the_wait():
    resend = _resend()
    assert not any(resend.due(0.1 * i, {'a'}, 1 + i // 20) for i in range(100))
    assert resend.resent == 0


def test_a_new_controller_gets_copies_at_once_then_every_period():
    resend = _resend()
    assert not resend.waited_enough(0.4)
    assert resend.waited_enough(0.6)
    assert not resend.due(0.6, {'a'}, 2)
    assert not resend.due(0.7, set(), 1)         # the old controller went away
    assert resend.due(0.8, {'b'}, 1)             # a new command publisher: at once
    assert resend.due(0.81, {'b'}, 2)            # its joint_states reader, matched later
    assert not resend.due(0.9, {'b'}, 2)
    assert resend.due(1.31, {'b'}, 2)            # every period until the command comes
    assert resend.resent == 3
    resend.published(1.4)                        # the next step: no new controller in its wait
    assert not resend.due(2.5, {'b'}, 2)


def test_a_controller_replaced_between_two_looks_is_new():
    resend = _resend()
    assert resend.due(0.5, {'c'}, 1)             # 'a' gone and 'c' there: same count, new id
    resend.published(1.0)
    assert not resend.due(1.6, {'c'}, 1)


def test_always_copies_every_period_and_zero_never():
    always = _resend(always=True)
    assert [always.due(t, {'a'}, 1) for t in (0.2, 0.5, 0.7, 1.0)] == [False, True, False, True]
    never = _resend(period=0.0, always=True)
    assert not any(never.due(t, {t}, t) for t in range(1, 10))
    assert not never.waited_enough(100.0)
