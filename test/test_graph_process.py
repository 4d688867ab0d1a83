"""The single-process entry (``ros2 run alqg_ros graph``): the whole graph in one process."""

import subprocess
import sys

from alqg_ros.cli.run import child_environment
from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
import pytest


def _run_graph(*ros_args):
    """Run ``python -m alqg_ros.ros.graph_process`` on a reserved domain; return (code, log)."""
    domain = reserve_domain_id()
    try:
        result = subprocess.run(
            [sys.executable, '-m', 'alqg_ros.ros.graph_process', '--ros-args', *ros_args],
            env=child_environment(domain), capture_output=True, text=True, timeout=120)
    finally:
        release_domain_id(domain)
    return result.returncode, result.stdout + result.stderr


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_the_graph_runs_every_step_in_one_process_and_exits(mode):
    code, log = _run_graph('-p', 'duration:=0.2', '-p', 'exit_when_done:=true',
                           '-p', f'mode:={mode}')
    assert code == 0, log
    assert f'starting {mode} run: 200 steps' in log
    assert 'run complete: 200 steps' in log
    if mode == 'lockstep':  # every step waits for its command
        assert "'commands_applied': 200" in log


def test_the_graph_refuses_a_bad_parameter_naming_it():
    code, log = _run_graph('-p', 'duration:=0.2', '-p', 'adapter.gamma:=[-1.0, 0.0, 0.0]')
    assert code == 2, log
    assert 'adapter.gamma' in log
