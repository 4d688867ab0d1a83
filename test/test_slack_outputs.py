"""The sends of a step held for the slack of the period (alqg_ros.ros.slack_outputs)."""

from alqg_ros.ros.slack_outputs import bound_send, run_sends, SlackOutputs


class RecordingPublisher:
    """A publisher's two calls that a send uses, recording what it publishes."""

    def __init__(self, subscribers=1):
        """Start with ``subscribers`` matched readers."""
        self.subscribers = subscribers
        self.published = []

    def get_subscription_count(self):
        """Return the matched readers."""
        return self.subscribers

    def publish(self, message):
        """Record a message."""
        self.published.append(message)


def test_bound_send_builds_nothing_while_nobody_subscribes():
    calls = []
    publisher = RecordingPublisher(subscribers=0)
    assert bound_send(publisher, lambda v: calls.append(v), lambda: calls.append('now')) is None
    assert calls == [] and publisher.published == []


def test_bound_send_takes_the_value_when_bound_and_builds_when_sent():
    publisher = RecordingPublisher()
    state = {'k': 3}
    built = []
    send = bound_send(publisher, lambda k: built.append(k) or f'msg {k}', lambda: state['k'])
    state['k'] = 4   # the plant moved on before the send ran
    assert built == []
    send()
    assert built == [3] and publisher.published == ['msg 3']


def test_slack_outputs_send_a_step_before_the_next_step_is_held():
    publisher = RecordingPublisher()
    slack = SlackOutputs()
    slack.hold([lambda: publisher.publish('clock 5'), lambda: publisher.publish('truth 5')])
    assert slack.pending == 2 and publisher.published == []
    slack.hold([lambda: publisher.publish('clock 6')])   # step 5's command never came
    assert publisher.published == ['clock 5', 'truth 5'] and slack.pending == 1
    slack.flush()
    slack.flush()   # nothing held: nothing sent twice
    assert publisher.published == ['clock 5', 'truth 5', 'clock 6'] and slack.pending == 0


def test_run_sends_keeps_the_order():
    publisher = RecordingPublisher()
    run_sends([lambda: publisher.publish(1), lambda: publisher.publish(2)])
    assert publisher.published == [1, 2]
