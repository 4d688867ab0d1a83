"""
rosbag2-compatible MCAP bags: writing, reading and recovery.

``writer``, ``schemas``, ``metadata`` and ``recovery`` need only ``mcap`` (no rclpy);
``reader`` turns a bag into a :class:`alqg_ros.core.run_record.RunRecord`.
"""


def recover(bag: str) -> dict:
    """
    Rebuild a bag left truncated by a killed recorder (see :mod:`alqg_ros.bag.recovery`).

    Parameters
    ----------
    bag : str
        Bag directory or its ``.mcap`` file.

    Returns
    -------
    dict
        What was recovered.

    """
    from alqg_ros.bag.recovery import recover as _recover
    return _recover(bag)
