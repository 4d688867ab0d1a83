"""MeasurementResend: after the period, at once on a new match, else every period."""

from alqg_ros.ros.measurement_resend import MeasurementResend


def test_nothing_before_the_period_then_every_period():
    resend = MeasurementResend(0.5)
    resend.published(10.0)
    assert not resend.due(10.1, (1, 1))
    assert not resend.due(10.49, (1, 1))
    assert resend.due(10.5, (1, 1))
    assert not resend.due(10.6, (1, 1))
    assert resend.due(11.0, (1, 1))
    assert resend.resent == 2
    resend.published(11.2)   # the next step: the schedule starts again
    assert not resend.due(11.3, (1, 1))


def test_a_new_match_after_the_period_resends_at_once():
    resend = MeasurementResend(0.5)
    resend.published(0.0)
    assert resend.due(0.5, (1, 2))
    assert not resend.due(0.52, (0, 1))      # the old controller went away
    assert resend.due(0.55, (1, 1))          # a new command publisher
    assert resend.due(0.56, (1, 2))          # its joint_states reader, matched later
    assert not resend.due(0.57, (1, 2))
    # a match during the first period is served by the re-publication at the period
    resend.published(1.0)
    assert not resend.due(1.1, (2, 3))
    assert resend.due(1.5, (2, 3))


def test_period_zero_never_resends():
    resend = MeasurementResend(0.0)
    resend.published(0.0)
    assert not any(resend.due(t, (t, t)) for t in range(1, 10))
    assert resend.resent == 0
