"""Bags written by alqg_ros.bag.writer, read back with independent readers, field by field."""

import array
import dataclasses
import os
from pathlib import Path
import subprocess
import sys
import textwrap

from alqg_ros.bag import recover
from alqg_ros.bag.errors import BagFormatError, BagWriteError
from alqg_ros.bag.metadata import QosProfile
from alqg_ros.bag.schemas import (cdr_content_length, DEFINITION_SEPARATOR, MessageDefinitions,
                                  trim_cdr_padding)
from alqg_ros.bag.writer import BagWriter
from alqg_ros.core.errors import ParameterError
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
import yaml


ROOT = Path(__file__).resolve().parents[1]
JOINTS = ['right_wheel_joint', 'left_wheel_joint']

#: Topic -> type of the graph (docs/architecture.md).
GRAPH_TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/alqg/joint_states': 'sensor_msgs/msg/JointState',
    '/alqg/ground_truth/joint_states': 'sensor_msgs/msg/JointState',
    '/alqg/ground_truth/params': 'std_msgs/msg/Float64MultiArray',
    '/alqg/body_twist': 'geometry_msgs/msg/TwistStamped',
    '/alqg/command': 'std_msgs/msg/Float64MultiArray',
    '/alqg/reference': 'sensor_msgs/msg/JointState',
    '/alqg/cmd_vel': 'geometry_msgs/msg/TwistStamped',
    '/alqg/state_estimate': 'sensor_msgs/msg/JointState',
    '/alqg/params': 'diagnostic_msgs/msg/DiagnosticArray',
    '/alqg/param_estimates': 'std_msgs/msg/Float64MultiArray',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def type_name_of(msg) -> str:
    """Return ``pkg/msg/Type`` of an rclpy message."""
    cls = type(msg)
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def stamp(k: int, dt_ns: int = 1_000_000) -> Time:
    """Return the stamp of step k."""
    ns = k * dt_ns
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def graph_message(topic: str, k: int, rng: np.random.Generator):
    """Return a message like the graph publishes on ``topic`` at step ``k`` (random values)."""
    kind = GRAPH_TOPICS[topic]
    if kind == 'rosgraph_msgs/msg/Clock':
        return Clock(clock=stamp(k))
    if kind == 'sensor_msgs/msg/JointState':
        msg = JointState(name=list(JOINTS))
        msg.header.stamp = stamp(k)
        msg.velocity = [float(v) for v in rng.normal(size=2)]
        if topic != '/alqg/reference':
            msg.effort = [float(v) for v in rng.normal(size=2)]
        return msg
    if kind == 'std_msgs/msg/Float64MultiArray':
        width = 2 if topic == '/alqg/command' else 3
        return Float64MultiArray(data=[float(v) for v in rng.normal(size=width)])
    if kind == 'geometry_msgs/msg/TwistStamped':
        msg = TwistStamped()
        msg.header.stamp = stamp(k)
        msg.header.frame_id = 'base_link'
        msg.twist.linear.x = float(rng.normal())
        msg.twist.angular.z = float(rng.normal())
        return msg
    values = [KeyValue(key=n, value=repr(float(rng.normal()))) for n in ('k_f', 'k_bw_r')]
    msg = DiagnosticArray(status=[DiagnosticStatus(level=b'\x00', name='alqg: adapter',
                                                   message='ok', hardware_id='sim',
                                                   values=values)])
    msg.header.stamp = stamp(k)
    return msg


def edge_messages():
    """Return messages whose rclpy serialization carries excess padding or empty fields."""
    dims = [MultiArrayDimension(label='theta', size=3, stride=3)]
    return [
        JointState(), JointState(name=['a'], position=[1.0]), JointState(name=['x' * 7]),
        Float64MultiArray(), Float64MultiArray(data=[1.5]),
        Float64MultiArray(data=[1.0, -2.0, 3.25]), Float64MultiArray(data=[0.5] * 3),
        Float64MultiArray(data=[4.0], layout=MultiArrayLayout(dim=dims, data_offset=1)),
        TwistStamped(), Clock(), DiagnosticArray(),
        DiagnosticArray(status=[DiagnosticStatus(name='n', values=[KeyValue(key='k')])]),
    ]


def plain(value):
    """Return an rclpy, rosbags or mcap_ros2 message as nested dicts and lists."""
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith('__') and not f.name.isupper()}
    if isinstance(value, (bytes, bytearray)):
        return value[0] if len(value) == 1 else list(value)  # rclpy's scalar byte
    if isinstance(value, (list, tuple, array.array)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    slots = getattr(type(value), '__slots__', None)
    if slots and not isinstance(value, (str, int, float)):
        return {name: plain(getattr(value, name)) for name in slots}
    return value


def normalise(tree):
    """Map single-byte values (rclpy ``byte``) to ints so all readers compare alike."""
    if isinstance(tree, dict):
        return {k: normalise(v) for k, v in tree.items()}
    if isinstance(tree, list):
        return [normalise(v) for v in tree]
    if isinstance(tree, bytes) and len(tree) == 1:
        return tree[0]
    return tree


_DEFINITIONS = MessageDefinitions()
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def definitions():
    """Return message definitions from the share directories."""
    return MessageDefinitions()


@pytest.fixture(scope='module')
def typestore():
    """Return the rosbags Jazzy typestore."""
    return get_typestore(Stores.ROS2_JAZZY)


def write_bag(tmp_path, messages, name='bag', **options):
    """Write ``[(topic, msg), ...]`` and return the bag directory and the written messages."""
    writer = BagWriter(str(tmp_path), name, **options)
    for i, (topic, msg) in enumerate(messages):
        writer.add_topic(topic, type_name_of(msg),
                         [QosProfile(history='unknown', depth=0)])
        writer.write(topic, serialize_message(msg), 1_000 + 10 * i, 900 + 10 * i, i + 1)
    writer.close()
    return Path(writer.bag_dir)


def graph_run(steps=30, seed=4):
    """Return ``[(topic, msg)]`` for ``steps`` steps of every graph topic."""
    rng = np.random.default_rng(seed)
    return [(topic, graph_message(topic, k, rng)) for k in range(steps) for topic in GRAPH_TOPICS]


def test_schema_text_is_msg_text_then_each_dependency_once(definitions):
    """Check: schema text is msg text then each dependency once."""
    for type_name in sorted(set(GRAPH_TOPICS.values())):
        text = definitions.full_text(type_name)
        assert text.startswith(definitions.msg_text(type_name))
        blocks = text.split('\n' + DEFINITION_SEPARATOR + '\nMSG: ')
        names = [block.split('\n', 1)[0] for block in blocks[1:]]
        assert len(names) == len(set(names)), names
        for name, block in zip(names, blocks[1:]):
            assert block == name + '\n' + definitions.msg_text(name) or (
                block.startswith(name + '\n' + definitions.msg_text(name)))
    joint = definitions.full_text('sensor_msgs/msg/JointState')
    names = [b.split('\n', 1)[0] for b in joint.split('MSG: ')[1:]]
    assert names == ['std_msgs/Header', 'builtin_interfaces/Time']
    diag = definitions.full_text('diagnostic_msgs/msg/DiagnosticArray')
    names = [b.split('\n', 1)[0] for b in diag.split('MSG: ')[1:]]
    # depth-first, sorted per file, each once (Header's Time is not repeated)
    assert names == ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue',
                     'std_msgs/Header', 'builtin_interfaces/Time']


def test_schema_text_parses_with_rosbags(definitions):
    """Check: schema text parses with rosbags."""
    from rosbags.typesys import get_types_from_msg
    for type_name in sorted(set(GRAPH_TOPICS.values())):
        types = get_types_from_msg(definitions.full_text(type_name), type_name)
        assert type_name in types


def test_type_hash_comes_from_rosidl_json(definitions, typestore):
    """Check: type hash comes from rosidl json."""
    for type_name in sorted(set(GRAPH_TOPICS.values())):
        digest = definitions.type_hash(type_name)
        assert digest.startswith('RIHS01_')
        assert digest == typestore.hash_rihs01(type_name)


def test_rclpy_padding_is_trimmed_and_content_kept(definitions, typestore):
    """Check: rclpy padding is trimmed and content kept."""
    excess = 0
    for msg in edge_messages() + [m for _, m in graph_run(steps=3)]:
        name = type_name_of(msg)
        data = serialize_message(msg)
        content = cdr_content_length(data, name, definitions)
        assert content <= len(data)
        excess += len(data) - content > 3
        typestore.deserialize_cdr(data[:(content + 3) & ~3], name)
    assert excess > 0, 'no sample had the excess padding this trim exists for'


def test_edge_messages_without_trim_are_rejected_by_rosbags(tmp_path, typestore):
    """Check: edge messages without trim are rejected by rosbags."""
    messages = [('/alqg/x', Float64MultiArray())]
    bag = write_bag(tmp_path, messages, trim_padding=False)
    with AnyReader([bag], default_typestore=typestore) as reader:
        with pytest.raises(Exception, match='size mismatch'):
            for connection, _, raw in reader.messages():
                reader.deserialize(raw, connection.msgtype)


def readers_decode(bag: Path, typestore):
    """Decode a bag with rosbags (dir and file), mcap_ros2 and rclpy; return four lists."""
    out = {}
    for label, path in (('rosbags_dir', bag), ('rosbags_mcap', next(bag.glob('*.mcap')))):
        with AnyReader([path], default_typestore=typestore) as reader:
            out[label] = [(c.topic, normalise(plain(reader.deserialize(raw, c.msgtype))))
                          for c, _, raw in reader.messages()]
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        out['mcap_ros2'] = [(ch.topic, normalise(plain(decoded)))
                            for _, ch, _, decoded in reader.iter_decoded_messages()]
        stream.seek(0)
        classes = {}
        rclpy_list = []
        for schema, channel, message in make_reader(stream).iter_messages():
            if schema.name not in classes:
                pkg, _, typ = schema.name.split('/')
                classes[schema.name] = getattr(__import__(f'{pkg}.msg', fromlist=[typ]), typ)
            rclpy_list.append((channel.topic, normalise(plain(
                deserialize_message(message.data, classes[schema.name])))))
        out['rclpy'] = rclpy_list
    return out


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_every_graph_type_decodes_identically_in_every_reader(tmp_path, typestore, compression):
    """Check: every graph type decodes identically in every reader."""
    messages = graph_run(steps=20) + [('/alqg/edge', m) for m in edge_messages()
                                      if isinstance(m, Float64MultiArray)]
    bag = write_bag(tmp_path, messages, compression=compression, chunk_size=2048)
    expected = [(topic, normalise(plain(msg))) for topic, msg in messages]
    decoded = readers_decode(bag, typestore)
    for label, got in decoded.items():
        assert len(got) == len(expected), label
        assert got == expected, label
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if type(r).__name__ == 'Chunk']
    assert len(chunks) > 1
    assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}


def test_mcap_layout_matches_rosbag2(tmp_path, definitions):
    """Check: mcap layout matches rosbag2."""
    bag = write_bag(tmp_path, graph_run(steps=2))
    with open(bag / 'bag_0.mcap', 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == definitions.full_text(schema.name)
        assert {ch.topic for ch in summary.channels.values()} == set(GRAPH_TOPICS)
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            schema = summary.schemas[channel.schema_id]
            assert channel.metadata['topic_type_hash'] == definitions.type_hash(schema.name)
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['history'] == 'unknown' and qos[0]['reliability'] == 'reliable'
            assert qos[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        assert summary.statistics.message_count == 2 * len(GRAPH_TOPICS)
        metadata = list(reader.iter_metadata())
        assert [m.name for m in metadata] == ['rosbag2']
        inner = yaml.safe_load(metadata[0].metadata['serialized_metadata'])
        assert inner['message_count'] == 2 * len(GRAPH_TOPICS)
        times = [(m.log_time, m.publish_time, m.sequence) for _, _, m in reader.iter_messages()]
    assert times[0] == (1_000, 900, 1)


def test_metadata_yaml_has_rosbag2_jazzy_fields(tmp_path):
    """Check: metadata yaml has rosbag2 jazzy fields."""
    messages = graph_run(steps=3)
    bag = write_bag(tmp_path, messages)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert list(info) == [
        'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
        'topics_with_message_count', 'compression_format', 'compression_mode',
        'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy' and info['custom_data'] is None
    assert info['relative_file_paths'] == ['bag_0.mcap']
    assert info['message_count'] == len(messages)
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_000}
    assert info['duration'] == {'nanoseconds': 10 * (len(messages) - 1)}
    assert info['files'][0]['message_count'] == len(messages)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == dict.fromkeys(GRAPH_TOPICS, 3)
    topic = info['topics_with_message_count'][0]['topic_metadata']
    assert list(topic) == ['name', 'type', 'serialization_format', 'offered_qos_profiles',
                           'type_description_hash']
    assert isinstance(topic['offered_qos_profiles'], list)
    assert topic['offered_qos_profiles'][0]['liveliness'] == 'automatic'


def test_writer_refuses_bad_options_and_existing_bag(tmp_path):
    """Check: writer refuses bad options and existing bag."""
    with pytest.raises(ParameterError, match='compression'):
        BagWriter(str(tmp_path), 'b', compression='gzip')
    with pytest.raises(ParameterError, match='chunk_size'):
        BagWriter(str(tmp_path), 'b', chunk_size=0)
    write_bag(tmp_path, [('/clock', Clock())], name='b')
    with pytest.raises(BagWriteError, match='exists'):
        BagWriter(str(tmp_path), 'b')
    writer = BagWriter(str(tmp_path), 'c')
    with pytest.raises(BagFormatError, match='not registered'):
        writer.write('/clock', serialize_message(Clock()), 1)
    with pytest.raises(BagFormatError, match='no share directory for package .nonexistent_msgs'):
        writer.add_topic('/x', 'nonexistent_msgs/msg/Nothing')
    writer.close()


def test_unwritable_path_is_a_clear_error(tmp_path):
    """Check: unwritable path is a clear error."""
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    with pytest.raises(BagWriteError, match='cannot create bag'):
        BagWriter(str(blocker / 'sub'), 'b')


CHILD_PRELUDE = textwrap.dedent("""
    import os, resource, signal, sys
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from alqg_ros.bag.writer import BagWriter
    out, mode = sys.argv[1], sys.argv[2]
    def msg(k):
        m = JointState(name=['right_wheel_joint', 'left_wheel_joint'])
        m.header.stamp.nanosec = k
        m.velocity = [float(k), -float(k)]
        m.effort = [0.5 * k, 0.25 * k]
        return serialize_message(m)
""")


def run_child(code: str, *args) -> subprocess.CompletedProcess:
    """Run a Python child with the checkout on the path."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-c', CHILD_PRELUDE + textwrap.dedent(code), *args],
                          env=env, capture_output=True, text=True, timeout=120)


def test_file_size_limit_gives_clear_error_and_failed_note(tmp_path):
    """Check: file size limit gives clear error and failed note."""
    code = """
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))
        writer = BagWriter(out, 'full', chunk_size=4096, compression='none')
        writer.add_topic('/alqg/joint_states', 'sensor_msgs/msg/JointState')
        try:
            for k in range(100000):
                writer.write('/alqg/joint_states', msg(k), k + 1)
        except OSError as error:
            print(type(error).__name__, error)
            sys.exit(3)
        sys.exit(0)
    """
    result = run_child(code, str(tmp_path), 'full')
    assert result.returncode == 3, result.stderr
    assert result.stdout.startswith('BagWriteError')
    assert 'full_0.mcap' in result.stdout and 'File too large' in result.stdout
    bag = tmp_path / 'full'
    assert (bag / 'FAILED').exists()
    assert not (bag / 'metadata.yaml').exists()


def test_sigkill_leaves_complete_chunks_readable_and_recover_rebuilds_the_bag(
        tmp_path, typestore):
    """Check: sigkill leaves complete chunks readable and recover rebuilds the bag."""
    code = """
        writer = BagWriter(out, 'killed', chunk_size=1 << 20, flush_interval=0)
        writer.add_topic('/alqg/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(500):
            writer.write('/alqg/joint_states', msg(k), 1000 + k)
        writer.flush()
        for k in range(500, 520):
            writer.write('/alqg/joint_states', msg(k), 1000 + k)
        os.kill(os.getpid(), signal.SIGKILL)
    """
    result = run_child(code, str(tmp_path), 'kill')
    assert result.returncode == -9, result.stderr
    bag = tmp_path / 'killed'
    assert not (bag / 'metadata.yaml').exists()
    with open(bag / 'killed_0.mcap', 'rb') as stream:
        seen = []
        try:
            for record in StreamReader(stream).records:
                if type(record).__name__ == 'Message':
                    seen.append(record.log_time)
        except Exception:  # noqa: B902 - truncated file: stop at the damage
            pass
    assert seen == [1000 + k for k in range(500)]
    report = recover(str(bag))
    assert report['messages'] == 500
    assert report['error'] is not None  # the reader stopped at the damage, and says why
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 500
    with AnyReader([bag], default_typestore=typestore) as reader:
        stamps = [reader.deserialize(raw, c.msgtype).header.stamp.nanosec
                  for c, _, raw in reader.messages()]
    assert stamps == list(range(500))
    assert (bag / 'killed_0.mcap.truncated').exists()


def test_truncated_cdr_is_refused(definitions):
    """Data shorter than its own length fields is a BagFormatError, not a silent cut."""
    data = serialize_message(JointState(name=JOINTS, velocity=[1.0, 2.0]))
    with pytest.raises(BagFormatError, match='shorter than its content|ends inside'):
        cdr_content_length(data[:-12], 'sensor_msgs/msg/JointState', definitions)
    with pytest.raises(BagFormatError, match='encapsulation'):
        cdr_content_length(b'\x07\x07\x00\x00' + data[4:], 'sensor_msgs/msg/JointState',
                           definitions)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
names = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=12)


@settings(max_examples=150, deadline=None)
@given(position=st.lists(finite, max_size=5), velocity=st.lists(finite, max_size=5),
       effort=st.lists(finite, max_size=5), joint_names=st.lists(names, max_size=4),
       frame=names, data=st.lists(finite, max_size=6), key=names, value=names)
def test_trimmed_cdr_decodes_to_the_same_values(position, velocity, effort, joint_names, frame,
                                                data, key, value):
    """For arbitrary contents, trimmed bytes decode in rosbags and rclpy to the original."""
    definitions = _DEFINITIONS
    joint = JointState(name=joint_names, position=position, velocity=velocity, effort=effort)
    joint.header.frame_id = frame
    diag = DiagnosticArray(status=[DiagnosticStatus(name=frame, values=[
        KeyValue(key=key, value=value)])])
    for msg in (joint, Float64MultiArray(data=data), diag):
        name = type_name_of(msg)
        raw = serialize_message(msg)
        trimmed = trim_cdr_padding(raw, name, definitions)
        content = cdr_content_length(raw, name, definitions)
        assert len(trimmed) == min(len(raw), (content + 3) & ~3)
        assert len(trimmed) - content <= 3  # rclpy was seen to append 12 bytes of garbage
        assert trimmed == raw[:len(trimmed)]
        expected = normalise(plain(msg))
        assert normalise(plain(deserialize_message(trimmed, type(msg)))) == expected
        assert normalise(plain(_TYPESTORE.deserialize_cdr(trimmed, name))) == expected
