"""cpu_affinity: parsed strictly, refused with a reason, applied to every thread of a process."""

import os
import subprocess
import sys

from alqg_ros.core.errors import ParameterError
from alqg_ros.ros.cpu_affinity import parse_cpu_affinity
from alqg_ros.ros.plant_node import PlantNode
import pytest
from ros_helpers import overrides, ros_graph


def test_values_parse_to_sorted_distinct_cpus_and_empty_means_no_pinning():
    assert parse_cpu_affinity('', 2) == ()
    assert parse_cpu_affinity('  ', 2) == ()
    assert parse_cpu_affinity('1', 2) == (1,)
    assert parse_cpu_affinity('1, 0,1', 2) == (0, 1)


@pytest.mark.parametrize('text, reason', [
    ('a', 'not a CPU id'), ('-1', 'not a CPU id'), ('0,,1', 'not a CPU id'),
    ('1.5', 'not a CPU id'), ('\u0661', 'not a CPU id'), ('2', 'CPU 2 does not exist'),
])
def test_bad_values_are_refused_with_the_parameter_and_a_reason(text, reason):
    with pytest.raises(ParameterError, match=reason) as error:
        parse_cpu_affinity(text, 2)
    assert error.value.parameter == 'cpu_affinity'


@pytest.mark.skipif(not hasattr(os, 'sched_setaffinity'), reason='Linux only')
def test_every_thread_of_the_process_is_pinned_also_those_started_before_and_after():
    # in a child process, so that this test process keeps its affinity
    code = (
        'import os, threading\n'
        'from alqg_ros.ros.cpu_affinity import apply_cpu_affinity\n'
        'stop = threading.Event()\n'
        'before = threading.Thread(target=stop.wait); before.start()\n'
        'print(apply_cpu_affinity("0"))\n'
        'after = threading.Thread(target=stop.wait); after.start()\n'
        'print(sorted({tuple(sorted(os.sched_getaffinity(int(t))))\n'
        '              for t in os.listdir("/proc/self/task")}))\n'
        'stop.set()\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert out.stdout.split('\n')[:2] == ['(0,)', '[(0,)]']


def test_a_node_refuses_a_bad_value_at_start():
    with ros_graph() as graph:
        with pytest.raises(ParameterError, match="'cpu_affinity'.*does not exist"):
            PlantNode(context=graph.context, parameter_overrides=overrides(
                {'cpu_affinity': str(os.cpu_count() or 1)}))
