"""Integer step indices and the one way every layer turns them into time."""

NANOSECONDS_PER_SECOND = 1_000_000_000


def period_ns(dt: float) -> int:
    """
    Return the control period in integer nanoseconds.

    Parameters
    ----------
    dt : float
        Control period in seconds.

    Returns
    -------
    int
        ``round(dt * 1e9)``.

    """
    return int(round(dt * NANOSECONDS_PER_SECOND))


def step_time(k: int, dt: float) -> float:
    """
    Return the time of step ``k`` in seconds, ``k * dt``, computed identically everywhere.

    Parameters
    ----------
    k : int
        Step index (0 at the start of a run).
    dt : float
        Control period in seconds.

    Returns
    -------
    float
        ``k * dt``.

    """
    return k * dt


def step_stamp_ns(k: int, dt: float) -> int:
    """
    Return the ROS stamp of step ``k`` in nanoseconds, ``k * period_ns(dt)``.

    Parameters
    ----------
    k : int
        Step index.
    dt : float
        Control period in seconds.

    Returns
    -------
    int
        Nanoseconds since the start of the run.

    """
    return k * period_ns(dt)


def step_from_stamp_ns(stamp_ns: int, dt: float) -> int:
    """
    Recover the step index from a stamp written by :func:`step_stamp_ns`.

    Parameters
    ----------
    stamp_ns : int
        Nanoseconds since the start of the run.
    dt : float
        Control period in seconds.

    Returns
    -------
    int
        The step index (rounded to the nearest step).

    """
    period = period_ns(dt)
    return (stamp_ns + period // 2) // period


def step_count(duration: float, dt: float) -> int:
    """
    Return the number of control steps of a run, ``round(duration / dt)``.

    Parameters
    ----------
    duration : float
        Run length in seconds.
    dt : float
        Control period in seconds.

    Returns
    -------
    int
        Number of steps.

    """
    return int(round(duration / dt))
