"""thread_priority: SCHED_FIFO for every thread of a node's process, a refusal a warning."""

import os
import subprocess
import sys

from alqg_ros.core.errors import ParameterError
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.thread_priority import apply_thread_priority
import pytest
from ros_helpers import overrides, ros_graph

LINUX = hasattr(os, 'sched_setscheduler')


def _in_child(code):
    """Run ``code`` in a child process (this test process keeps its scheduler); its lines."""
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=120,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    return out.stdout.strip().split('\n')


def test_zero_leaves_the_scheduler_alone():
    before = os.sched_getscheduler(0) if LINUX else None
    assert apply_thread_priority(0) == (0, None)
    if LINUX:
        assert os.sched_getscheduler(0) == before


@pytest.mark.skipif(not LINUX, reason='Linux only')
def test_every_thread_of_the_process_runs_fifo_also_those_started_before_and_after():
    lines = _in_child(
        'import os, threading\n'
        'from alqg_ros.ros.thread_priority import apply_thread_priority\n'
        'stop = threading.Event()\n'
        'before = threading.Thread(target=stop.wait); before.start()\n'
        'print(apply_thread_priority(10))\n'
        'after = threading.Thread(target=stop.wait); after.start()\n'
        'print(sorted({(os.sched_getscheduler(int(t)), os.sched_getparam(int(t)).sched_priority)\n'
        '              for t in os.listdir("/proc/self/task")}))\n'
        'print(os.SCHED_FIFO)\n'
        'stop.set()\n')
    applied, policies, fifo = lines
    if applied.startswith('(0, '):
        # not permitted here (no CAP_SYS_NICE, ulimit -r 0): refused with the kernel's reason
        assert 'the kernel refused SCHED_FIFO 10' in applied
    else:
        assert applied == '(10, None)'
        assert policies == f'[({fifo}, 10)]'


@pytest.mark.skipif(not LINUX, reason='Linux only')
def test_a_lower_priority_asked_later_in_the_same_process_lowers_nothing():
    lines = _in_child(
        'from alqg_ros.ros.thread_priority import apply_thread_priority\n'
        'print(apply_thread_priority(20)[0], apply_thread_priority(5)[0])\n')
    assert lines[0] in ('20 20', '0 0')


def test_a_node_refuses_a_priority_out_of_range_at_start():
    with ros_graph() as graph:
        with pytest.raises(ParameterError, match='thread_priority'):
            PlantNode(context=graph.context, parameter_overrides=overrides(
                {'thread_priority': 100}))


@pytest.mark.skipif(not LINUX, reason='Linux only')
def test_a_node_applies_its_priority_or_warns_and_runs_on():
    lines = _in_child(
        'import os, rclpy\n'
        'from rclpy.context import Context\n'
        'from rclpy.parameter import Parameter\n'
        'from alqg_ros.ros.domain import release_domain_id, reserve_domain_id\n'
        'from alqg_ros.ros.plant_node import PlantNode\n'
        'domain = reserve_domain_id(); context = Context()\n'
        'rclpy.init(context=context, domain_id=domain)\n'
        'node = PlantNode(context=context,\n'
        '                 parameter_overrides=[Parameter("thread_priority", value=10)])\n'
        'print(node.thread_priority, os.sched_getscheduler(0) == os.SCHED_FIFO)\n'
        'node.destroy_node(); rclpy.shutdown(context=context); release_domain_id(domain)\n')
    assert lines[-1] in ('10 True', '0 False')
