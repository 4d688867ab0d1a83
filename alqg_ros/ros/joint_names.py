"""
Wheel joint names: which entries of a ``sensor_msgs/JointState`` are the right and left wheel.

As diff_drive_controller, the nodes take the names as parameters ``right_wheel_names`` and
``left_wheel_names`` (string arrays; this model has one motor per side, so each holds exactly
one name). A JointState is read by name, in any order, with other joints ignored (a robot's
joint_state_broadcaster publishes all its joints, in its own order); one without names is read
by position as ``[right, left]``. A configured name that the message lacks is an error
(:class:`~alqg_ros.core.errors.ShapeError`, counted as a rejected input by the nodes) naming
the missing and the present names. Messages published by the nodes carry the configured names
in the order ``[right, left]``.
"""

from typing import Optional, Sequence, Tuple

from alqg_ros.core.errors import ParameterError, ShapeError


#: diff_drive_controller-style defaults: one wheel joint per side.
DEFAULT_RIGHT_WHEEL_NAMES = ('right_wheel_joint',)
DEFAULT_LEFT_WHEEL_NAMES = ('left_wheel_joint',)


class WheelJoints:
    """
    The names of the right and left wheel joints, and where they sit in a message.

    Parameters
    ----------
    right_names, left_names : sequence of str
        ``right_wheel_names`` / ``left_wheel_names``: one non-empty name each, different.

    Raises
    ------
    ParameterError
        If a side has not exactly one non-empty name, or both sides name the same joint.

    """

    def __init__(self, right_names: Sequence[str] = DEFAULT_RIGHT_WHEEL_NAMES,
                 left_names: Sequence[str] = DEFAULT_LEFT_WHEEL_NAMES) -> None:
        """Check the names and start with an empty index cache."""
        for side, names in (('right_wheel_names', right_names),
                            ('left_wheel_names', left_names)):
            names = list(names)
            if len(names) != 1 or not isinstance(names[0], str) or not names[0]:
                raise ParameterError(f'{side}: expected one non-empty joint name (the model '
                                     f'has one motor per side), got {names!r}')
        self.names: Tuple[str, str] = (str(right_names[0]), str(left_names[0]))
        if self.names[0] == self.names[1]:
            raise ParameterError(f'right_wheel_names and left_wheel_names name the same joint '
                                 f'{self.names[0]!r}')
        # the last name list seen and its indices, one tuple so that it is replaced at once
        self._cache: Tuple[Tuple[str, ...], Tuple[int, int]] = (self.names, (0, 1))

    def indices(self, names: Sequence[str], topic: str) -> Optional[Tuple[int, int]]:
        """
        Return where the right and left wheel are in a message's ``name`` list.

        Parameters
        ----------
        names : sequence of str
            The message's joint names (empty: read by position).
        topic : str
            Topic name for error messages.

        Returns
        -------
        tuple of int or None
            ``(i_right, i_left)``, or None for a message without names.

        Raises
        ------
        ShapeError
            If a wheel's name is missing, or present more than once.

        """
        key = tuple(names)
        if not key:
            return None
        seen, at = self._cache
        if key == seen:
            return at
        found = []
        for name in self.names:
            count = key.count(name)
            if count != 1:
                what = 'missing' if count == 0 else f'present {count} times'
                raise ShapeError(f'{topic}: wheel joint {name!r} {what}; the message names '
                                 f'{list(key)} (set right_wheel_names / left_wheel_names)')
            found.append(key.index(name))
        self._cache = (key, (found[0], found[1]))
        return self._cache[1]

    def select(self, values: Sequence[float], indices: Optional[Tuple[int, int]],
               count: int, field: str) -> Sequence[float]:
        """
        Return the ``[right, left]`` entries of one of a message's arrays.

        Parameters
        ----------
        values : sequence of float
            The array (velocity, effort or position).
        indices : tuple of int or None
            From :meth:`indices`; None returns ``values`` unchanged (read by position).
        count : int
            The number of names in the message (each array has one entry per name).
        field : str
            ``topic.field`` for error messages.

        Returns
        -------
        sequence of float
            Two values, or ``values`` itself when read by position.

        Raises
        ------
        ShapeError
            If the array does not have one entry per name.

        """
        if indices is None:
            return values
        if len(values) != count:
            raise ShapeError(f'{field}: expected one value per joint name ({count}), got '
                             f'{len(values)}')
        return (values[indices[0]], values[indices[1]])


#: The default joints (``right_wheel_joint``, ``left_wheel_joint``).
DEFAULT_JOINTS = WheelJoints()
