"""
Direct reads of the two per-step message types from their serialised CDR bytes.

The controller's measurements and set-points (``sensor_msgs/JointState``) and the plant's
commands (``std_msgs/Float64MultiArray``) arrive on raw subscriptions and are read here with
:mod:`struct`, without building the Python message objects first: rclpy's deserialisation
creates a message, its header and two stamps per JointState (about 20 us), a direct read of
the fields the nodes use takes about 3 us. Only plain little-endian CDR (encapsulation
``00 01``, what rmw_fastrtps writes on these machines) is read here;
:class:`UnsupportedEncoding` tells the caller to fall back to rclpy's deserialiser, so nothing
a conforming publisher sends is refused for its encoding.

Layout (OMG CDR, XCDR1; offsets count from the end of the 4-byte encapsulation header, each
primitive aligned to its size): ``JointState`` = header {stamp {int32 sec, uint32 nanosec},
string frame_id}, sequence<string> name, sequence<double> position, velocity, effort; a string
is a uint32 length that includes the terminating NUL, then the bytes; a sequence is a uint32
count, then the elements. ``Float64MultiArray`` = layout {sequence<MultiArrayDimension {string
label, uint32 size, uint32 stride}> dim, uint32 data_offset}, sequence<double> data.

Malformed bytes (truncated, lengths beyond the buffer, a string without its NUL, text that is
not UTF-8) raise :class:`MalformedMessage`, a :class:`alqg_ros.core.errors.ShapeError`, and
nothing else.
"""

import struct
from typing import NamedTuple, Tuple

from alqg_ros.core.errors import ShapeError


#: Encapsulation header of plain little-endian CDR.
CDR_LE = b'\x00\x01'

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class MalformedMessage(ShapeError):
    """The bytes are not a valid serialisation of the expected message type."""


class UnsupportedEncoding(ValueError):
    """The bytes use an encapsulation this reader does not handle (use rclpy's deserialiser)."""


class JointStateFields(NamedTuple):
    """
    The fields of a ``sensor_msgs/JointState`` the nodes read.

    Attributes
    ----------
    stamp_ns : int
        ``header.stamp`` in integer nanoseconds.
    names : tuple of str
        Joint names.
    position, velocity, effort : tuple of float
        The three arrays.

    """

    stamp_ns: int
    names: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


def _header(data: bytes, what: str) -> int:
    """Check the encapsulation header; return the buffer length."""
    if not isinstance(data, (bytes, bytearray)):
        raise MalformedMessage(f'{what}: expected serialised bytes, got {type(data).__name__}')
    if len(data) < 4:
        raise MalformedMessage(f'{what}: {len(data)} bytes, shorter than the CDR header')
    if data[0] != 0 or data[1] != 1:
        raise UnsupportedEncoding(f'{what}: encapsulation {bytes(data[:2]).hex()} is not plain '
                                  f'little-endian CDR')
    return len(data)


def _short(what: str, pos: int, size: int, end: int) -> MalformedMessage:
    """Return the error of a field that does not fit in the buffer."""
    return MalformedMessage(f'{what}: needs {size} bytes at offset {pos}, the message has {end}')


def _string(data: bytes, pos: int, end: int, what: str) -> Tuple[str, int]:
    """Read a CDR string at ``pos`` (aligned to 4 here); return it and the next offset."""
    pos += -(pos - 4) & 3
    if pos + 4 > end:
        raise _short(what, pos, 4, end)
    size = _U32.unpack_from(data, pos)[0]
    pos += 4
    if size == 0 or pos + size > end:
        raise MalformedMessage(f'{what}: string length {size} at offset {pos - 4} does not fit '
                               f'the {end}-byte message (a CDR string holds at least its NUL)')
    stop = pos + size - 1
    if data[stop] != 0:
        raise MalformedMessage(f'{what}: string not terminated by NUL')
    try:
        return data[pos:stop].decode('utf-8'), stop + 1
    except UnicodeDecodeError as error:
        raise MalformedMessage(f'{what}: string is not UTF-8 ({error})') from error


def _u32(data: bytes, pos: int, end: int, what: str) -> Tuple[int, int]:
    """Read an aligned uint32; return it and the next offset."""
    pos += -(pos - 4) & 3
    if pos + 4 > end:
        raise _short(what, pos, 4, end)
    return _U32.unpack_from(data, pos)[0], pos + 4


def _doubles(data: bytes, pos: int, end: int, what: str) -> Tuple[Tuple[float, ...], int]:
    """Read a sequence<double>; return it and the next offset."""
    count, pos = _u32(data, pos, end, what)
    if count == 0:
        return (), pos
    pos += -(pos - 4) & 7
    if pos + 8 * count > end:
        raise _short(what, pos, 8 * count, end)
    return struct.unpack_from(f'<{count}d', data, pos), pos + 8 * count


def read_joint_state(data: bytes) -> JointStateFields:
    """
    Read a serialised ``sensor_msgs/JointState``.

    Parameters
    ----------
    data : bytes
        The CDR bytes as a raw subscription delivers them.

    Returns
    -------
    JointStateFields
        Stamp, names and the three arrays.

    Raises
    ------
    MalformedMessage
        If the bytes are not a JointState.
    UnsupportedEncoding
        If the encapsulation is not plain little-endian CDR.

    """
    end = _header(data, 'JointState')
    if end < 12:
        raise _short('JointState.header.stamp', 4, 8, end)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    _, pos = _string(data, 12, end, 'JointState.header.frame_id')
    count, pos = _u32(data, pos, end, 'JointState.name')
    if 5 * count > end - pos:
        raise MalformedMessage(f'JointState.name: {count} names cannot fit in the '
                               f'{end - pos} bytes left')
    names = []
    for _ in range(count):
        text, pos = _string(data, pos, end, 'JointState.name')
        names.append(text)
    position, pos = _doubles(data, pos, end, 'JointState.position')
    velocity, pos = _doubles(data, pos, end, 'JointState.velocity')
    effort, pos = _doubles(data, pos, end, 'JointState.effort')
    return JointStateFields(sec * 1_000_000_000 + nanosec, tuple(names), position, velocity,
                            effort)


def read_float64_multi_array(data: bytes) -> Tuple[float, ...]:
    """
    Read the ``data`` of a serialised ``std_msgs/Float64MultiArray`` (the layout is skipped).

    Parameters
    ----------
    data : bytes
        The CDR bytes as a raw subscription delivers them.

    Returns
    -------
    tuple of float
        The values.

    Raises
    ------
    MalformedMessage
        If the bytes are not a Float64MultiArray.
    UnsupportedEncoding
        If the encapsulation is not plain little-endian CDR.

    """
    end = _header(data, 'Float64MultiArray')
    count, pos = _u32(data, 4, end, 'Float64MultiArray.layout.dim')
    if 13 * count > end - pos:
        raise MalformedMessage(f'Float64MultiArray.layout.dim: {count} dimensions cannot fit '
                               f'in the {end - pos} bytes left')
    for _ in range(count):
        _, pos = _string(data, pos, end, 'Float64MultiArray.layout.dim.label')
        _, pos = _u32(data, pos, end, 'Float64MultiArray.layout.dim.size')
        _, pos = _u32(data, pos, end, 'Float64MultiArray.layout.dim.stride')
    _, pos = _u32(data, pos, end, 'Float64MultiArray.layout.data_offset')
    return _doubles(data, pos, end, 'Float64MultiArray.data')[0]
