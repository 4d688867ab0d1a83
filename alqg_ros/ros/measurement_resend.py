"""
When the plant publishes again the measurement that its pending step waits for.

A lockstep plant publishes ``y_k`` once and waits for its command. A controller that starts
(or restarts) while the plant waits never saw ``y_k`` (the topic is volatile), so without help
the plant stalls until ``lockstep_timeout`` and applies 0 V. :class:`MeasurementResend`
decides, from wall-clock times and what the graph shows, when to publish ``y_k`` again: once
the step has waited ``period`` seconds and the ``command`` topic has a publisher that was not
there before (a new controller, told apart by its endpoint id, so a controller that went and
came back between two looks is new too): at once, again when a ``joint_states`` subscriber
matches (the new controller's reader may match after its writer), and every ``period``
seconds (the reader may accept the plant's writer only after a copy went out).

Copies go only to a new controller: in a run whose command publishers do not change nothing is
ever published twice, however slow a step (a copy of ``y_0`` would make a controller that
already answered it start a new run and answer again, and lockstep would apply that answer to
step 1). A controller that already processed ``y_k`` (k > 0) drops a copy as not newer than
its last measurement (``stale_measurements``); the monitor and bags key stamped series by
stamp. With ``always`` (the realtime start, before any command: nothing was answered yet)
copies go out every ``period`` without a new controller. Pure: no ROS.
"""

from typing import Collection, FrozenSet, Hashable


class MeasurementResend:
    """
    The re-publication schedule of the pending measurement.

    Parameters
    ----------
    period : float
        Wall-clock seconds a step waits before its measurement is re-published, and between
        two re-publications without a graph change; 0 disables re-publication.
    always : bool
        Re-publish every ``period`` also without a new command publisher.

    """

    def __init__(self, period: float, always: bool = False) -> None:
        """Start with nothing pending and no publisher known."""
        self.period = float(period)
        self.always = bool(always)
        self._armed = False
        self._published_at = 0.0
        self._sent_at = 0.0
        self._publishers: FrozenSet[Hashable] = frozenset()
        self._subscribers = 0
        #: Number of re-publications so far.
        self.resent = 0

    def known_publishers(self, publishers: Collection[Hashable]) -> None:
        """
        Note the command publishers that answered so far (at the start of the run).

        Parameters
        ----------
        publishers : collection of hashable
            Endpoint ids of the ``command`` publishers in the graph.

        """
        self._publishers = frozenset(publishers)

    def published(self, now: float) -> None:
        """
        Note that a new step's measurement was published at ``now``.

        Parameters
        ----------
        now : float
            Wall-clock time (``time.monotonic()``).

        """
        self._published_at = self._sent_at = now
        self._armed = False

    def waited_enough(self, now: float) -> bool:
        """
        Return whether the pending step has waited ``period`` (only then look at the graph).

        Parameters
        ----------
        now : float
            Wall-clock time (``time.monotonic()``).

        Returns
        -------
        bool
            True when re-publication is enabled and the step waited at least ``period``.

        """
        return self.period > 0 and now - self._published_at >= self.period

    def due(self, now: float, publishers: Collection[Hashable], subscribers: int) -> bool:
        """
        Return whether to re-publish the pending measurement now (and note it if so).

        Parameters
        ----------
        now : float
            Wall-clock time (``time.monotonic()``).
        publishers : collection of hashable
            Endpoint ids of the ``command`` publishers in the graph now.
        subscribers : int
            Matched ``joint_states`` subscribers now.

        Returns
        -------
        bool
            True when the measurement should be published again.

        """
        publishers = frozenset(publishers)
        new_publisher = bool(publishers - self._publishers)
        new_subscriber = subscribers > self._subscribers
        self._publishers, self._subscribers = publishers, int(subscribers)
        self._armed = self._armed or new_publisher
        if not self.waited_enough(now) or not (self._armed or self.always):
            return False
        if new_publisher or new_subscriber or now - self._sent_at >= self.period:
            self._sent_at = now
            self.resent += 1
            return True
        return False
