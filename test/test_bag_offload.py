"""Offloaded writer: same bag as the direct writer; the child finishes it if the parent dies."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

from alqg_ros.bag.errors import BagFormatError, BagWriteError
from alqg_ros.bag.offload import OffloadedBagWriter
from alqg_ros.bag.writer import BagWriter
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores
from test_bag_writer import graph_run, readers_decode, type_name_of
import yaml


ROOT = Path(__file__).resolve().parents[1]


def fill(writer, messages):
    """Register and write ``[(topic, msg)]`` with deterministic times."""
    for i, (topic, msg) in enumerate(messages):
        writer.add_topic(topic, type_name_of(msg))
        writer.write(topic, serialize_message(msg), 1_000 + i, 500 + i, i + 1)
    return writer.close()


def test_offloaded_bag_equals_direct_bag(tmp_path):
    """Every reader decodes the same messages, and metadata matches, for both writers."""
    messages = graph_run(steps=40)
    direct = fill(BagWriter(str(tmp_path), 'direct', chunk_size=4096), messages)
    offloaded = fill(OffloadedBagWriter(str(tmp_path), 'off', chunk_size=4096,
                                        batch_bytes=1024), messages)
    assert offloaded['message_count'] == direct['message_count'] == len(messages)
    assert offloaded['topics_with_message_count'] == direct['topics_with_message_count']
    store = get_typestore(Stores.ROS2_JAZZY)
    assert readers_decode(tmp_path / 'off', store) == readers_decode(tmp_path / 'direct', store)


def test_errors_are_raised_in_the_parent(tmp_path):
    """Unknown types fail at add_topic; an uncreatable bag fails at construction."""
    writer = OffloadedBagWriter(str(tmp_path), 'x')
    try:
        try:
            writer.add_topic('/x', 'nonexistent_msgs/msg/Nothing')
        except BagFormatError as error:
            assert 'nonexistent_msgs' in str(error)
        else:
            raise AssertionError('unknown type accepted')
    finally:
        writer.close()
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    try:
        OffloadedBagWriter(str(blocker / 'sub'), 'y')
    except BagWriteError as error:
        assert 'cannot create bag' in str(error)
    else:
        raise AssertionError('bag under a regular file accepted')


def test_child_finishes_the_bag_when_the_parent_is_killed(tmp_path):
    """SIGKILL of the recording process: the writer child still writes summary and metadata."""
    code = textwrap.dedent("""
        import os, signal, sys
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64MultiArray
        from alqg_ros.bag.offload import OffloadedBagWriter
        writer = OffloadedBagWriter(sys.argv[1], 'orphan', batch_bytes=1 << 30)
        writer.add_topic('/alqg/command', 'std_msgs/msg/Float64MultiArray')
        for k in range(300):
            writer.write('/alqg/command', serialize_message(Float64MultiArray(data=[k, -k])), k)
        writer.flush()
        for k in range(300, 310):  # only in the parent's buffer: lost with it
            writer.write('/alqg/command', serialize_message(Float64MultiArray(data=[k, -k])), k)
        print(writer._process.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run([sys.executable, '-c', code, str(tmp_path)], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == -signal.SIGKILL, result.stderr
    child = int(result.stdout.split()[0])
    metadata = tmp_path / 'orphan' / 'metadata.yaml'
    deadline = time.monotonic() + 60  # wait until the orphaned child finished or exited
    while not metadata.exists() and time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)  # poll interval of the wait above
    info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 300
