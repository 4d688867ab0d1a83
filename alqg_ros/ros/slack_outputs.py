"""
Outputs of a step that nothing in the loop waits for, sent in the slack of the period.

A realtime period has one deadline: the command for ``y_k`` must reach the plant before the
next tick. What else the plant publishes for step ``k`` (``/clock``, ground truth, body twist,
odometry, ``/diagnostics``) has none, but sent right after ``y_k`` it sits on that path: in one
process the executor runs its callbacks, and those of the readers it wakes (ten set-points of
the reference for each ``/clock`` tick, about 0.5 ms here), before the controller's command; across
processes they take a core when the controller needs one. Measured in the in-process 1 kHz
loop (docs/ros_graph.md, "Realtime mode"): the periods whose command came late were the ones
in which ``/clock``, the set-points and the plant's ``/diagnostics`` (0.3 ms) came first.

The plant binds the values of step ``k`` when it publishes ``y_k`` (:func:`bound_send`) and
sends the rest when the command for ``y_k`` has arrived, or right after ``y_k+1`` when it
comes late (:class:`SlackOutputs`), in the order they were bound, so nothing is lost,
duplicated or reordered within a topic. ros2_control keeps its update loop off the
middleware in the same spirit: its controllers publish state through realtime_tools'
``RealtimePublisher``, which hands the message to another thread.
"""

from typing import Any, Callable, Iterable, List, Optional

#: A send: publishes one message (or does one output's work) when called.
Send = Callable[[], Any]


def bound_send(publisher: Any, build: Callable[..., Any],
               value_now: Optional[Callable[[], Any]] = None) -> Optional[Send]:
    """
    Return a send of ``build(...)`` on ``publisher``, or None while nobody subscribes.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
        The publisher (anything with ``get_subscription_count`` and ``publish``).
    build : callable
        Builds the message when the send runs: ``build()``, or ``build(value)`` with
        ``value_now``.
    value_now : callable, optional
        Evaluated now, so that a send that runs after the plant moved on carries the value of
        the step that bound it.

    Returns
    -------
    callable or None
        The send; None when ``publisher`` has no matched subscription (nothing is evaluated,
        nothing built, as :func:`alqg_ros.ros.node_common.publish_if_subscribed`).

    """
    if publisher.get_subscription_count() == 0:
        return None
    if value_now is None:
        return lambda: publisher.publish(build())
    value = value_now()
    return lambda: publisher.publish(build(value))


def run_sends(sends: Iterable[Send]) -> None:
    """
    Run ``sends`` in order.

    Parameters
    ----------
    sends : iterable of callable
        The sends.

    """
    for send in sends:
        send()


class SlackOutputs:
    """The sends of the newest step, held until the period's command is in."""

    def __init__(self) -> None:
        """Hold nothing."""
        self._sends: List[Send] = []

    @property
    def pending(self) -> int:
        """Return how many sends are held."""
        return len(self._sends)

    def hold(self, sends: Iterable[Send]) -> None:
        """
        Hold the sends of a new step, after sending those of the step before.

        Parameters
        ----------
        sends : iterable of callable
            The sends of the step, in the order they are to go out.

        """
        self.flush()
        self._sends = list(sends)

    def flush(self) -> None:
        """Run the held sends in order and hold nothing."""
        sends, self._sends = self._sends, []
        run_sends(sends)
