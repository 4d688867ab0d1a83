"""
When the plant publishes again the measurement that its pending step waits for.

A lockstep plant publishes ``y_k`` once and waits for its command. A controller that starts
(or restarts) while the plant waits never saw ``y_k`` (the topic is volatile), so without help
the plant stalls until ``lockstep_timeout`` and applies 0 V. :class:`MeasurementResend`
decides, from wall-clock times and the graph's match counts alone, when to publish ``y_k``
again: once the step has waited ``period`` seconds, at once when a command publisher or a
``joint_states`` subscriber has matched since the last look, and every ``period`` seconds
otherwise (a controller whose reader matched just after a re-publication gets the next one).

Re-publishing never changes a run: a controller that already processed ``y_k`` drops the copy
as not newer than its last measurement (counted ``stale_measurements``), stamped series of the
monitor and of bags are keyed by stamp, and nothing is re-published while commands arrive
within ``period``. Pure: no ROS.
"""

from typing import Sequence, Tuple


class MeasurementResend:
    """
    The re-publication schedule of the pending measurement.

    Parameters
    ----------
    period : float
        Wall-clock seconds a step waits before its measurement is re-published, and between
        two re-publications without a graph change; 0 disables re-publication.

    """

    def __init__(self, period: float) -> None:
        """Start with nothing pending."""
        self.period = float(period)
        self._published_at = 0.0
        self._sent_at = 0.0
        self._counts: Tuple[int, ...] = ()
        #: Number of re-publications so far.
        self.resent = 0

    def published(self, now: float) -> None:
        """
        Note that a new step's measurement was published at ``now``.

        Parameters
        ----------
        now : float
            Wall-clock time (``time.monotonic()``).

        """
        self._published_at = self._sent_at = now

    def due(self, now: float, counts: Sequence[int]) -> bool:
        """
        Return whether to re-publish the pending measurement now (and note it if so).

        Parameters
        ----------
        now : float
            Wall-clock time (``time.monotonic()``).
        counts : sequence of int
            Matched command publishers and ``joint_states`` subscribers now. Compared with
            those of the previous call (a controller that went and came back is new); call it
            periodically, also while nothing is pending.

        Returns
        -------
        bool
            True when the measurement should be published again.

        """
        counts = tuple(int(c) for c in counts)
        grew = any(c > p for c, p in zip(counts, self._counts))
        self._counts = counts
        if self.period <= 0 or now - self._published_at < self.period:
            return False
        if grew or now - self._sent_at >= self.period:
            self._sent_at = float(now)
            self.resent += 1
            return True
        return False
