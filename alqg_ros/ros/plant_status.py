"""
The level and message of the plant's ``/diagnostics`` status, from its state alone.

The counters of the plant stay cumulative; the level reflects a recent window (as the
controller's ``alqg/params`` does): WARN while the watchdog applies 0 V and for
``window_steps`` steps after the last rejected or missed command, OK again after that, ERROR
when the run failed. Pure functions, no ROS.
"""

from typing import Optional, Tuple

from alqg_ros.ros.conversions import LEVEL_ERROR, LEVEL_OK, LEVEL_WARN


def plant_status_level(step: int, *, started: bool, done: bool, failure: Optional[str],
                       in_timeout: bool, last_problem_step: Optional[int],
                       window_steps: int) -> Tuple[int, str]:
    """
    Return the diagnostic level and message of the plant at ``step``.

    Parameters
    ----------
    step : int
        The plant's current step.
    started, done : bool
        Whether step 0 was published; whether the run is over.
    failure : str or None
        Why the run failed, if it did.
    in_timeout : bool
        Whether the watchdog applies 0 V (no commands).
    last_problem_step : int or None
        Step at which a command was last rejected or missed (None: never).
    window_steps : int
        How many steps after ``last_problem_step`` the level stays WARN.

    Returns
    -------
    tuple of (int, str)
        ``(level, message)`` with ``level`` one of ``LEVEL_OK``, ``LEVEL_WARN``,
        ``LEVEL_ERROR``.

    """
    if failure:
        return LEVEL_ERROR, failure
    if in_timeout:
        return LEVEL_WARN, 'watchdog: no commands, applying 0 V'
    if last_problem_step is not None and step - last_problem_step <= window_steps:
        return LEVEL_WARN, (f'command rejected or missed at step {last_problem_step} '
                            f'(WARN for {window_steps} steps)')
    if done:
        return LEVEL_OK, 'done'
    return LEVEL_OK, 'running' if started else 'waiting for the controller'
