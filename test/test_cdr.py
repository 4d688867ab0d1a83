"""Direct CDR reads equal rclpy's deserialisation; malformed bytes only raise ShapeError."""

import math
import struct

from alqg_ros.core.errors import AlqgError, ShapeError
from alqg_ros.ros import cdr, conversions
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout


texts = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
                max_size=12)
doubles = st.lists(st.floats(allow_nan=False), max_size=5)


@st.composite
def joint_states(draw):
    msg = JointState()
    msg.header.stamp.sec = draw(st.integers(0, 2 ** 31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 10 ** 9 - 1))
    msg.header.frame_id = draw(texts)
    msg.name = draw(st.lists(texts, max_size=3))
    msg.position, msg.velocity, msg.effort = draw(doubles), draw(doubles), draw(doubles)
    return msg


@st.composite
def arrays(draw):
    dims = [MultiArrayDimension(label=draw(texts), size=draw(st.integers(0, 2 ** 32 - 1)),
                                stride=draw(st.integers(0, 2 ** 32 - 1)))
            for _ in range(draw(st.integers(0, 3)))]
    layout = MultiArrayLayout(dim=dims, data_offset=draw(st.integers(0, 2 ** 32 - 1)))
    return Float64MultiArray(layout=layout, data=draw(doubles))


@given(joint_states())
@settings(max_examples=200, deadline=None)
def test_joint_state_read_equals_the_message(msg):
    fields = cdr.read_joint_state(serialize_message(msg))
    assert fields.stamp_ns == msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
    assert fields.names == tuple(msg.name)
    assert (list(fields.position), list(fields.velocity), list(fields.effort)) == (
        list(msg.position), list(msg.velocity), list(msg.effort))


@given(arrays())
@settings(max_examples=200, deadline=None)
def test_float64_multi_array_read_equals_the_message(msg):
    assert list(cdr.read_float64_multi_array(serialize_message(msg))) == list(msg.data)


@given(joint_states())
@settings(max_examples=200, deadline=None)
def test_conversions_from_bytes_agree_with_the_message_readers(msg):
    """Same value or same error class as reading the deserialised message."""
    data = serialize_message(msg)
    for from_bytes, from_message in (
            (conversions.state_from_cdr, conversions.state_from_joint_state),
            (conversions.setpoint_from_cdr, conversions.setpoint_from_joint_state)):
        try:
            expected = from_message(msg, 'topic', 1e6)
        except AlqgError as error:
            with pytest.raises(type(error)):
                from_bytes(data, 'topic', 1e6)
            continue
        stamp, values = from_bytes(data, 'topic', 1e6)
        assert stamp == expected[0] and values.tolist() == expected[1].tolist()


def test_nan_survives_the_read_and_is_then_rejected():
    msg = conversions.state_message(7, [math.nan, 1.0, 2.0, 3.0])
    assert math.isnan(cdr.read_joint_state(serialize_message(msg)).velocity[0])
    with pytest.raises(AlqgError, match='finite'):
        conversions.state_from_cdr(serialize_message(msg))
    with pytest.raises(AlqgError, match='finite'):
        conversions.command_from_cdr(serialize_message(conversions.array_message(
            [math.inf, 0.0])), 10.0)


@pytest.mark.parametrize('data', [
    serialize_message(conversions.state_message(10 ** 9 + 5, [1.0, 2.0, 3.0, 4.0], [0.5, 0.25])),
    serialize_message(conversions.joint_state_message(3, [1.0, 2.0], ())),
])
def test_every_truncation_is_malformed(data):
    _check_truncations(data, cdr.read_joint_state)


def test_every_truncation_of_a_command_is_malformed():
    _check_truncations(serialize_message(conversions.array_message([1.0, 2.0])),
                       cdr.read_float64_multi_array)


def _check_truncations(data, read):
    """Cut inside the content: malformed; only rclpy's trailing padding may go (<= 12 bytes)."""
    full = read(data)
    parsed = []
    for size in range(len(data)):
        try:
            result = read(data[:size])
        except cdr.MalformedMessage:
            assert not parsed, f'{size} bytes malformed after {parsed[0]} parsed'
            continue
        assert result == full
        parsed.append(size)
    assert not parsed or parsed[0] >= len(data) - 12


@given(st.binary(max_size=200), st.sampled_from(['joint_state', 'array']))
@settings(max_examples=300, deadline=None)
def test_random_bytes_parse_or_raise_malformed_and_nothing_else(tail, kind):
    data = b'\x00\x01\x00\x00' + tail
    read = cdr.read_joint_state if kind == 'joint_state' else cdr.read_float64_multi_array
    try:
        read(data)
    except cdr.MalformedMessage:
        pass


@given(st.data())
@settings(max_examples=200, deadline=None)
def test_corrupted_measurements_are_refused_with_shape_or_value_errors(data):
    raw = bytearray(serialize_message(conversions.state_message(
        5, [1.0, 2.0, 3.0, 4.0], [0.0, 0.0])))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(4, len(raw) - 1))] = data.draw(st.integers(0, 255))
    try:
        conversions.state_from_cdr(bytes(raw), 'joint_states', 1e3, 1e3)
    except AlqgError:
        pass


def test_big_endian_cdr_goes_through_rclpy_and_reads_the_same():
    def be_string(text):
        body = text.encode() + b'\x00'
        return struct.pack('>I', len(body)) + body

    def pad(buf, n):
        return buf + b'\x00' * (-(len(buf) - 4) % n)

    buf = b'\x00\x00\x00\x00' + struct.pack('>iI', 1, 5) + be_string('')
    buf = pad(buf, 4) + struct.pack('>I', 2)
    for name in conversions.JOINT_NAMES:
        buf = pad(buf, 4) + be_string(name)
    for values in ([], [1.5, -2.0], [0.25, 4.0]):
        buf = pad(buf, 4) + struct.pack('>I', len(values))
        if values:
            buf = pad(buf, 8) + struct.pack(f'>{len(values)}d', *values)
    with pytest.raises(cdr.UnsupportedEncoding):
        cdr.read_joint_state(buf)
    stamp, x = conversions.state_from_cdr(buf)
    assert stamp == 10 ** 9 + 5 and x.tolist() == [1.5, -2.0, 0.25, 4.0]


def test_unknown_encodings_and_types_are_clear_errors():
    with pytest.raises(ShapeError, match='not a serialised JointState'):
        conversions.state_from_cdr(b'\x00\x07' + b'\x00' * 10)
    with pytest.raises(cdr.MalformedMessage, match='expected serialised bytes'):
        cdr.read_joint_state('text')
    assert issubclass(cdr.MalformedMessage, ShapeError)


@given(joint_states())
@settings(max_examples=200, deadline=None)
def test_encoder_bytes_deserialise_to_the_same_message(msg):
    from rclpy.serialization import deserialize_message
    encode = cdr.JointStateEncoder(tuple(msg.name), msg.header.frame_id)
    stamp_ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
    data = encode(stamp_ns, tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
    assert deserialize_message(data, JointState) == msg
    assert cdr.read_joint_state(data) == cdr.read_joint_state(serialize_message(msg))


@given(st.lists(st.floats(allow_nan=False), max_size=6))
@settings(max_examples=100, deadline=None)
def test_array_encoder_bytes_deserialise_to_the_same_message(values):
    from rclpy.serialization import deserialize_message
    data = cdr.encode_float64_multi_array(tuple(values))
    assert deserialize_message(data, Float64MultiArray) == Float64MultiArray(data=values)
    assert list(cdr.read_float64_multi_array(data)) == values


def _slow_read(data):
    return cdr._read_joint_state(data)[0]


@given(joint_states(), st.data())
@settings(max_examples=200, deadline=None)
def test_a_layout_read_before_gives_the_field_by_field_result(msg, data):
    """The second message of a layout takes the precompiled path; it reads as the slow path."""
    cdr.read_joint_state(serialize_message(msg))  # learns the layout
    again = JointState(header=msg.header, name=msg.name)
    again.header.stamp.sec = data.draw(st.integers(0, 2 ** 31 - 1))
    for field in ('position', 'velocity', 'effort'):
        size = len(getattr(msg, field))
        setattr(again, field, data.draw(st.lists(st.floats(), min_size=size, max_size=size)))
    raw = serialize_message(again)
    assert len(cdr._LAYOUTS) >= 1 and len(raw) in cdr._LAYOUTS
    fast, slow = cdr.read_joint_state(raw), _slow_read(raw)
    assert repr(fast) == repr(slow)  # repr: NaN compares unequal to itself


@pytest.mark.parametrize('first, second', [
    # same length, same counts, other names: the names are read again
    ((('ab', 'cd'), [1.0], [2.0], [3.0]), (('ab', 'ce'), [1.0], [2.0], [3.0])),
    # same length, same names, the counts moved between the arrays
    ((('a', 'b'), [1.0, 2.0], [], [3.0]), (('a', 'b'), [], [1.0, 2.0], [3.0])),
    ((('a', 'b'), [1.0, 2.0], [3.0, 4.0], []), (('a', 'b'), [], [3.0, 4.0], [1.0, 2.0])),
])
def test_a_message_of_the_same_length_but_another_layout_is_read_field_by_field(first, second):
    messages = [JointState(name=list(n), position=p, velocity=v, effort=e)
                for n, p, v, e in (first, second)]
    data = [serialize_message(m) for m in messages]
    assert len(data[0]) == len(data[1])
    for raw, msg in zip(data + data, messages + messages):  # each one after the other
        fields = cdr.read_joint_state(raw)
        assert fields == _slow_read(raw)
        assert fields.names == tuple(msg.name) and list(fields.effort) == list(msg.effort)


def test_the_layout_cache_stays_bounded_by_ever_new_lengths():
    for size in range(3 * cdr._MAX_LAYOUTS):
        cdr.read_joint_state(serialize_message(JointState(position=[1.0] * size)))
        assert len(cdr._LAYOUTS) <= cdr._MAX_LAYOUTS


def test_a_truncated_message_of_a_known_layout_is_still_malformed():
    data = serialize_message(conversions.state_message(5, [1.0, 2.0, 3.0, 4.0], [0.5, 0.25]))
    cdr.read_joint_state(data)
    _check_truncations(data, cdr.read_joint_state)
    cdr.read_joint_state(data)
    with pytest.raises(cdr.MalformedMessage):
        cdr.read_joint_state(data[:len(data) - 20])
