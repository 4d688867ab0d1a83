"""
Which measurement stamps a controller accepts: the next step, never a forged jump.

A JointState's stamp says which step ``k`` it measures; anyone on the domain can publish one.
In lockstep the plant publishes every step exactly once and in order, so the only acceptable
stamp after ``t_k`` is ``t_k+1``; in realtime a controller that falls behind skips steps, so a
stamp up to ``max_jump`` steps ahead is accepted. Anything else (a repeated or older stamp, a
stamp ahead by more, a stamp 0 in the middle of a run) is out of sequence: the controller
rejects and counts it, and only when the plant has gone quiet (no in-sequence measurement for
``restart_holdoff`` seconds while nothing waits for an answer) does the newest out-of-sequence
measurement start a new run (a restarted plant begins at ``t = 0``). A repeat of the last
accepted stamp never does (:func:`may_start_new_run`): it is the plant publishing again a step
the controller has already answered (:mod:`alqg_ros.ros.measurement_resend`) while the answer
is still on its way, and a new run from it would wait for a set-point that was already used.
"""

from typing import Optional

from alqg_ros.core.errors import ParameterError


#: The stamp is the next step (or the first measurement the controller sees).
IN_SEQUENCE = 'in_sequence'
#: The stamp is not newer than the last accepted one (repeated, older, or t = 0 mid-run).
STALE = 'stale'
#: The stamp is further ahead than ``max_jump`` steps.
AHEAD = 'ahead'


def stamp_verdict(stamp_ns: int, last_ns: Optional[int], dt_ns: int, max_jump: int) -> str:
    """
    Classify a measurement stamp against the last accepted one.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the new measurement, ns.
    last_ns : int or None
        Stamp of the last accepted measurement (None: nothing accepted yet).
    dt_ns : int
        Control period, ns (> 0).
    max_jump : int
        Largest accepted advance in steps (1 in lockstep).

    Returns
    -------
    str
        :data:`IN_SEQUENCE`, :data:`STALE` or :data:`AHEAD`.

    Raises
    ------
    ParameterError
        If ``dt_ns`` or ``max_jump`` is not positive.

    """
    if dt_ns <= 0 or max_jump < 1:
        raise ParameterError(
            f'dt_ns and max_jump must be positive, got dt_ns={dt_ns}, max_jump={max_jump}')
    if last_ns is None:
        return IN_SEQUENCE
    if stamp_ns <= last_ns:
        return STALE
    if stamp_ns - last_ns > max_jump * dt_ns:
        return AHEAD
    return IN_SEQUENCE


def may_start_new_run(stamp_ns: int, last_ns: Optional[int]) -> bool:
    """
    Return whether a rejected measurement may start a new run once the old run went quiet.

    A repeat of the last accepted stamp is a copy of a step already answered: in lockstep the
    plant re-publishes its pending measurement when the answer is slow to arrive (a flood on
    the command topic can hold it back longer than ``restart_holdoff``), so the run is not
    over, only late. Any other rejected stamp (older: a restarted plant; further ahead: a plant
    that went on without this controller) may start one.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the rejected measurement, ns.
    last_ns : int or None
        Stamp of the last accepted measurement (None: nothing accepted yet).

    Returns
    -------
    bool
        False for a repeat of ``last_ns``, True otherwise.

    """
    return last_ns is None or stamp_ns != last_ns
