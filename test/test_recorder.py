"""The recorder node: nothing lost, every reader agrees, signals finish (or recover) the bag."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from alqg_ros.bag import recover
from alqg_ros.bag.schemas import MessageDefinitions
from alqg_ros.ros.qos import qos, TOPICS
from alqg_ros.ros.recorder_node import RecorderNode
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
import numpy as np
import pytest
import rclpy
from rclpy.duration import Duration
from ros_helpers import ros_graph
from rosbags.typesys import get_typestore, Stores
from test_bag_writer import graph_message, GRAPH_TOPICS, normalise, plain, readers_decode
import yaml


ROOT = Path(__file__).resolve().parents[1]
QOS_BY_TOPIC = {('/' + name.lstrip('/')): key for key, (name, _) in TOPICS.items()}
QOS_BY_TOPIC['/other/not_recorded'] = 'command'
#: Topics published in bursts to a recorder *process*. /alqg/cmd_vel is offered keep_last 10
#: (a human's command, docs/architecture.md): a burst of 300 twists faster than another process
#: takes them overflows the publisher's own history, which drops the oldest before delivery
#: (208 of 300 arrived in one run) -- a property of that QoS, not of the recorder.
BURST_TOPICS = [t for t in GRAPH_TOPICS if t != '/alqg/cmd_vel']


def like(topic):
    """Return the graph topic whose messages ``topic`` carries (itself for graph topics)."""
    return topic if topic in GRAPH_TOPICS else '/alqg/command'


def publishers_for(node, topics=GRAPH_TOPICS):
    """Create one publisher per graph topic with the graph's QoS; return topic -> publisher."""
    pubs = {}
    rng = np.random.default_rng(0)
    for topic in topics:
        cls = type(graph_message(like(topic), 0, rng))
        pubs[topic] = node.create_publisher(cls, topic, qos(QOS_BY_TOPIC[topic]))
    return pubs


def publish_steps(graph, pubs, steps, seed=1, spin_every=5):
    """Publish ``steps`` steps on every topic (the plant's order); return topic -> messages."""
    rng = np.random.default_rng(seed)
    sent = {topic: [] for topic in pubs}
    for k in range(steps):
        for topic, pub in pubs.items():
            msg = graph_message(like(topic), k, rng)
            pub.publish(msg)
            sent[topic].append(msg)
        if k % spin_every == 0:
            graph.executor.spin_once(timeout_sec=0)
    return sent


def by_topic(pairs):
    """Group ``[(topic, plain)]`` by topic, keeping order."""
    out = {}
    for topic, value in pairs:
        out.setdefault(topic, []).append(value)
    return out


def expected_plain(sent):
    """Return topic -> list of plain published messages."""
    return {topic: [normalise(plain(m)) for m in msgs] for topic, msgs in sent.items()}


@pytest.fixture(scope='module')
def typestore():
    """Return the rosbags Jazzy typestore."""
    return get_typestore(Stores.ROS2_JAZZY)


def test_in_process_recorder_keeps_every_message_and_readers_agree(tmp_path, typestore):
    """Every message of every graph topic is in the bag, decoded equal by four readers."""
    steps = 400
    with ros_graph('single') as graph:
        source = graph.add(rclpy.create_node('scripted_graph', context=graph.context))
        pubs = publishers_for(source, list(GRAPH_TOPICS) + ['/other/not_recorded'])
        recorder = graph.add(RecorderNode(str(tmp_path), 'run', context=graph.context))
        wanted = list(GRAPH_TOPICS)
        assert graph.spin_until(lambda: recorder.is_recording(wanted), 20.0)
        assert graph.spin_until(
            lambda: all(pubs[t].get_subscription_count() >= 1 for t in wanted), 20.0)
        assert '/other/not_recorded' not in recorder.subscribed_topics
        sent = publish_steps(graph, pubs, steps)
        total = steps * len(wanted)
        assert graph.spin_until(lambda: recorder.received >= total, 60.0), recorder.received
        graph.spin_for_steps(5)
        info = recorder.close()
    assert recorder.received == total
    assert info['message_count'] == total
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == dict.fromkeys(wanted, steps)
    expected = expected_plain({t: sent[t] for t in wanted})
    bag = Path(recorder.bag_dir)
    for label, pairs in readers_decode(bag, typestore).items():
        assert by_topic(pairs) == expected, label
    with open(bag / 'run_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    definitions = MessageDefinitions()
    for channel in summary.channels.values():
        type_name = summary.schemas[channel.schema_id].name
        assert channel.metadata['topic_type_hash'] == definitions.type_hash(type_name)
        offered = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert len(offered) == 1 and offered[0]['reliability'] == 'reliable'
        latched = channel.topic == '/alqg/reference'
        assert offered[0]['durability'] == ('transient_local' if latched else 'volatile')


def test_topic_list_and_regex_select_what_is_recorded(tmp_path):
    """A topic list records exactly those topics; a regex adds its matches."""
    with ros_graph('single') as graph:
        source = graph.add(rclpy.create_node('scripted', context=graph.context))
        publishers_for(source, ['/clock', '/alqg/command', '/diagnostics'])
        recorder = graph.add(RecorderNode(str(tmp_path), 'sel', topics=['/alqg/command'],
                                          topic_regex='/diag.*', context=graph.context))
        assert graph.spin_until(
            lambda: recorder.is_recording(['/alqg/command', '/diagnostics']), 20.0)
        graph.spin_for_steps(10)
        assert sorted(recorder.subscribed_topics) == ['/alqg/command', '/diagnostics']
        recorder.close()


def recorder_process(domain_id, out_dir, name, *extra):
    """Start ``python -m alqg_ros.ros.recorder_node`` on ``domain_id``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=str(ROOT),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    cmd = [sys.executable, '-m', 'alqg_ros.ros.recorder_node', '--ros-args',
           '-p', f'output_dir:={out_dir}', '-p', f'bag_name:={name}']
    for item in extra:
        cmd += ['-p', item]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def run_against_process(graph, proc, steps):
    """Publish ``steps`` steps once the process subscribed to every topic; wait for acks."""
    source = graph.add(rclpy.create_node('scripted_graph', context=graph.context))
    pubs = publishers_for(source, BURST_TOPICS)
    ready = graph.spin_until(
        lambda: proc.poll() is not None or all(
            p.get_subscription_count() >= 1 for p in pubs.values()), 30.0)
    assert ready and proc.poll() is None, proc.communicate(timeout=5)
    sent = publish_steps(graph, pubs, steps)
    for pub in pubs.values():
        assert pub.wait_for_all_acked(Duration(seconds=20))
    return sent


@pytest.mark.parametrize('signum, params', [
    (signal.SIGINT, ()), (signal.SIGTERM, ('executor:=single', 'message_info:=true'))])
def test_signal_finishes_the_bag_with_every_message(tmp_path, typestore, signum, params):
    """SIGINT/SIGTERM: the process drains, writes summary and metadata.yaml, exits 0."""
    steps = 300
    with ros_graph('single') as graph:
        proc = recorder_process(graph.domain_id, tmp_path, 'sig', *params)
        try:
            sent = run_against_process(graph, proc, steps)
            os.killpg(proc.pid, signum)  # like Ctrl-C: the writer helper gets it too
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, err
    bag = tmp_path / 'sig'
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == dict.fromkeys(BURST_TOPICS, steps), err[-3000:]
    with open(bag / 'sig_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count == info['message_count']
    for label, pairs in readers_decode(bag, typestore).items():
        assert by_topic(pairs) == expected_plain(sent), label
    with open(bag / 'sig_0.mcap', 'rb') as stream:
        times = {}
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            times.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, message.sequence))
    for topic, rows in times.items():
        if params:  # message info: source time before receive time, sequence 1..N
            assert [seq for _, _, seq in rows] == list(range(1, steps + 1)), topic
            assert all(pub <= log for log, pub, _ in rows), topic
        else:  # EventsExecutor: no message info
            assert all(pub == log and seq == 0 for log, pub, seq in rows), topic


def count_readable(path):
    """Count the messages a sequential reader gets from a possibly truncated file."""
    count = 0
    try:
        with open(path, 'rb') as stream:
            for record in StreamReader(stream).records:
                count += type(record).__name__ == 'Message'
    except Exception:  # noqa: B902 - a truncated file ends in a decoding error
        pass
    return count


@pytest.mark.parametrize('offload', [False, True])
def test_sigkill_loses_at_most_the_open_chunk_and_recover_restores_the_rest(
        tmp_path, typestore, offload):
    """
    SIGKILL of the recorder process.

    Without the writer helper the flushed chunks are readable and recover() rebuilds a
    complete bag; with it (the default) the orphaned helper finishes the bag by itself.
    """
    steps = 200
    total = steps * len(BURST_TOPICS)
    with ros_graph('single') as graph:
        proc = recorder_process(graph.domain_id, tmp_path, 'kill', 'flush_interval:=0.2',
                                f'offload_writer:={str(offload).lower()}')
        try:
            sent = run_against_process(graph, proc, steps)
            path = tmp_path / 'kill' / 'kill_0.mcap'
            deadline = time.monotonic() + 30
            while count_readable(path) < total and time.monotonic() < deadline:
                graph.executor.spin_once(timeout_sec=0.1)
            readable = count_readable(path)
            proc.kill()
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert readable == total  # the recorder's timer closed the quiet chunk
    bag = tmp_path / 'kill'
    if offload:
        deadline = time.monotonic() + 60
        while not (bag / 'metadata.yaml').exists() and time.monotonic() < deadline:
            time.sleep(0.05)  # poll interval: the orphaned helper finishes on its own
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())
        assert info['rosbag2_bagfile_information']['message_count'] == total
    else:
        assert not (bag / 'metadata.yaml').exists()
        report = recover(str(bag))
        assert report['messages'] == total
    for label, pairs in readers_decode(bag, typestore).items():
        assert by_topic(pairs) == expected_plain(sent), label


def test_unwritable_output_dir_exits_with_a_clear_error(tmp_path):
    """An output_dir that cannot be created ends the process with status 1 and says why."""
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    with ros_graph('single') as graph:
        proc = recorder_process(graph.domain_id, blocker / 'sub', 'never')
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert 'cannot create bag' in err and str(blocker) in err


def test_close_right_after_the_last_publish_keeps_every_message(tmp_path):
    """close() takes what the executor has not dispatched yet: nothing is lost."""
    with ros_graph('events') as graph:
        source = graph.add(rclpy.create_node('scripted', context=graph.context))
        pubs = publishers_for(source, ['/alqg/command', '/alqg/state_estimate'])
        recorder = graph.add(RecorderNode(str(tmp_path), 'late', context=graph.context))
        assert graph.spin_until(lambda: recorder.is_recording(list(pubs)) and all(
            p.get_subscription_count() >= 1 for p in pubs.values()), 20.0)
        sent = publish_steps(graph, pubs, 500, spin_every=10 ** 9)
        for pub in pubs.values():
            assert pub.wait_for_all_acked(Duration(seconds=20))
        before = recorder.received
        info = recorder.close()
    assert before < 1000  # the executor had not dispatched them all
    assert info['message_count'] == sum(len(v) for v in sent.values()) == 1000


@pytest.mark.parametrize('background', [True, False])
def test_attached_publishers_are_recorded_without_subscriptions(tmp_path, typestore,
                                                                background):
    """attach_publishers: every publish is in the bag, decoded equal, no DDS subscription."""
    with ros_graph('events') as graph:
        source = graph.add(rclpy.create_node('scripted', context=graph.context))
        pubs = publishers_for(source)
        recorder = graph.add(RecorderNode(str(tmp_path), 'tap', context=graph.context))
        graph.spin_for_steps(3)
        tapped = recorder.attach_publishers([source], background=background)
        assert sorted(tapped) == sorted(GRAPH_TOPICS)
        assert recorder.subscribed_topics == []
        assert graph.spin_until(
            lambda: all(p.get_subscription_count() == 0 for p in pubs.values()), 20.0)
        sent = publish_steps(graph, pubs, 100)
        info = recorder.close()
    assert info['message_count'] == 100 * len(GRAPH_TOPICS)
    for label, pairs in readers_decode(Path(recorder.bag_dir), typestore).items():
        assert by_topic(pairs) == expected_plain(sent), label
