"""The recorder's batch takes: no callback per message, message info with any executor."""

import os
from pathlib import Path
import signal

from alqg_ros.core.errors import ParameterError
from alqg_ros.ros.recorder_node import RecorderNode
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from ros_helpers import ros_graph
from test_recorder import publish_steps, publishers_for, recorder_process


TOPICS = ['/alqg/command', '/alqg/joint_states', '/alqg/params', '/clock']


def record_steps(tmp_path, executor, steps, **options):
    """Publish ``steps`` steps on :data:`TOPICS` to a recorder; return (recorder, info, sent)."""
    with ros_graph(executor) as graph:
        source = graph.add(rclpy.create_node('scripted', context=graph.context))
        pubs = publishers_for(source, TOPICS)
        recorder = graph.add(RecorderNode(str(tmp_path), 'poll', context=graph.context,
                                          **options))
        assert graph.spin_until(lambda: recorder.is_recording(TOPICS) and all(
            p.get_subscription_count() >= 1 for p in pubs.values()), 20.0)
        sent = publish_steps(graph, pubs, steps)
        for pub in pubs.values():
            assert pub.wait_for_all_acked(Duration(seconds=20))
        total = steps * len(TOPICS)
        assert graph.spin_until(lambda: recorder.received >= total, 30.0), recorder.received
        hidden = list(recorder.subscriptions)
        info = recorder.close()
    return recorder, info, sent, hidden


def bag_rows(recorder):
    """Return topic -> [(log_time, publish_time, sequence)] in file order."""
    rows = {}
    with open(Path(recorder.bag_dir) / 'poll_0.mcap', 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            rows.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, message.sequence))
    return rows


def test_polling_with_events_executor_records_message_info(tmp_path):
    """With the EventsExecutor and message info: all messages, sequence 1..N, source <= log."""
    steps = 150
    recorder, info, sent, hidden = record_steps(tmp_path, 'events', steps, message_info=True)
    assert recorder.polling
    assert hidden == []  # the executor never sees the recording subscriptions
    assert info['message_count'] == steps * len(TOPICS)
    rows = bag_rows(recorder)
    assert sorted(rows) == sorted(TOPICS)
    for topic, values in rows.items():
        assert [seq for _, _, seq in values] == list(range(1, steps + 1)), topic
        assert all(0 < pub <= log for log, pub, _ in values), topic
        logs = [log for log, _, _ in values]
        assert logs == sorted(logs), topic  # receive order within a topic


def test_polling_without_message_info_writes_receive_time_twice(tmp_path):
    """message_info false: publish_time = log_time = the receive time, sequence 0."""
    recorder, info, _, _ = record_steps(tmp_path, 'events', 50)
    assert info['message_count'] == 50 * len(TOPICS)
    for topic, values in bag_rows(recorder).items():
        assert all(pub == log > 0 and seq == 0 for log, pub, seq in values), topic


def test_callback_mode_still_records_everything(tmp_path):
    """poll_period 0: one executor callback per message, the subscriptions are visible."""
    steps = 100
    recorder, info, _, hidden = record_steps(
        tmp_path, 'single', steps, poll_period=0.0, message_info=True,
        parameter_overrides=[Parameter('executor', value='single')])
    assert not recorder.polling
    assert len(hidden) == len(TOPICS)
    assert info['message_count'] == steps * len(TOPICS)
    for topic, values in bag_rows(recorder).items():
        assert [seq for _, _, seq in values] == list(range(1, steps + 1)), topic


@pytest.mark.parametrize('options, match', [
    ({'poll_period': -0.1}, 'poll_period'),
    ({'poll_period': 0.0, 'message_info': True, 'parameter_overrides': [
        Parameter('executor', value='events')]}, 'executor:=events'),
])
def test_bad_polling_options_are_refused(tmp_path, options, match):
    """A negative period, or callbacks with message info on the EventsExecutor, are refused."""
    with ros_graph('single') as graph:
        with pytest.raises(ParameterError, match=match):
            RecorderNode(str(tmp_path), 'bad', context=graph.context, **options)


def niceness(pid):
    """Return the niceness of process ``pid`` (its main thread), from /proc."""
    with open(f'/proc/{pid}/stat') as stat:
        return int(stat.read().rsplit(')', 1)[1].split()[16])


def helper_of(pid):
    """Return the pids of the children of ``pid`` (the writer helper among them)."""
    children = []
    for tid in os.listdir(f'/proc/{pid}/task'):
        with open(f'/proc/{pid}/task/{tid}/children') as listing:
            children += [int(c) for c in listing.read().split()]
    return children


@pytest.mark.skipif(not os.path.isdir('/proc/self/task'), reason='needs Linux /proc')
@pytest.mark.parametrize('nice', [None, 0])
def test_recorder_process_and_writer_helper_run_at_lower_priority(tmp_path, nice):
    """The executable adds ``nice`` (default 10) to itself and its helper; 0 leaves both."""
    # The kernel caps niceness at 19, so a suite that itself runs niced still has a target.
    expected = min(19, niceness(os.getpid()) + (10 if nice is None else nice))
    params = () if nice is None else (f'nice:={nice}',)
    with ros_graph('single') as graph:
        proc = recorder_process(graph.domain_id, tmp_path, 'prio', *params)
        try:
            def lowered():
                if proc.poll() is not None:
                    return True
                threads = os.listdir(f'/proc/{proc.pid}/task')
                helpers = [p for p in helper_of(proc.pid) if niceness(p) == expected]
                return bool(helpers) and all(
                    os.getpriority(os.PRIO_PROCESS, int(t)) == expected for t in threads)
            assert graph.spin_until(lowered, 30.0) and proc.poll() is None
        finally:
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
