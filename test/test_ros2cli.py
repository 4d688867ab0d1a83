"""The package as its users drive it: the real ``ros2`` command line against the project's venv."""

import importlib.metadata
import os
import pathlib
import subprocess
import sys

import rclpy.node
from ros2cli_helpers import NO_DAEMON_VERBS, NODE_WAIT_S, ros2_arguments, ros2_cli
from ros_helpers import ros_graph


ROOT = pathlib.Path(__file__).resolve().parents[1]


def console_scripts() -> set:
    """Return the names of the installed package's console scripts."""
    entry_points = importlib.metadata.distribution('alqg_ros').entry_points
    return {entry.name for entry in entry_points if entry.group == 'console_scripts'}


def test_ros2_arguments_add_no_daemon_only_where_the_verb_offers_it():
    assert ros2_arguments(['topic', 'echo', '/clock', '--once'], spin_time=2.0) == [
        'topic', 'echo', '--no-daemon', '--spin-time', '2.0', '/clock', '--once']
    assert ros2_arguments(['topic', 'pub', '/x', 'std_msgs/msg/Empty']) == [
        'topic', 'pub', '/x', 'std_msgs/msg/Empty']
    assert ros2_arguments(['param', 'get', '/n', 'p', '--no-daemon']).count('--no-daemon') == 1
    # the param verbs wait for the node (up to NODE_WAIT_S), with or without the daemon
    assert ros2_arguments(['param', 'get', '/n', 'p'], spin_time=2.0) == [
        'param', 'get', '--no-daemon', '--spin-time', '2.0', '--timeout', str(NODE_WAIT_S),
        '/n', 'p']
    assert ros2_arguments(['param', 'dump', '/n'], no_daemon=False) == [
        'param', 'dump', '--timeout', str(NODE_WAIT_S), '/n']
    assert ros2_arguments(['param', 'set', '/n', 'p', '1', '--timeout', '5']).count(
        '--timeout') == 1
    assert '--timeout' not in ros2_arguments(['lifecycle', 'get', '/n'])
    assert ros2_arguments(['node', 'list'], no_daemon=False) == ['node', 'list']
    assert ('param', 'dump') in NO_DAEMON_VERBS


def test_ros2_pkg_executables_lists_every_console_script():
    with ros2_cli() as cli:
        result = cli.run(['pkg', 'executables', 'alqg_ros'])
    listed = {line.split()[1] for line in result.stdout.splitlines() if line.strip()}
    assert listed == console_scripts()
    assert {'plant', 'controller', 'reference', 'recorder'} <= listed


def test_ros2_run_starts_a_renamed_node_whose_parameters_ros2_param_reads():
    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        probe = graph.add(rclpy.node.Node('cli_probe', context=graph.context))
        started = cli.start(['run', 'alqg_ros', 'reference', '--ros-args',
                             '-r', '__node:=cli_reference', '-p', 'source:=cmd_vel'])
        joined = graph.spin_until(lambda: 'cli_reference' in probe.get_node_names(), 30.0)
        assert joined, started.output()
        value = cli.run(['param', 'get', '/cli_reference', 'source'], timeout=30.0)
        assert value.stdout.strip() == 'String value is: cmd_vel'
        code = started.stop()
        assert code is not None, started.output()


def test_wait_for_node_leaves_a_daemon_that_lists_the_node_until_the_block_ends():
    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        graph.add(rclpy.node.Node('daemon_probe', context=graph.context))
        assert not cli.daemon_running()
        cli.wait_for_node('/daemon_probe')
        assert cli.daemon_running()
        listed = cli.run(['node', 'list'], no_daemon=False).stdout.split()
        assert '/daemon_probe' in listed
    assert not cli.daemon_running()


def test_the_cli_helper_stops_a_daemon_a_command_started():
    with ros2_cli() as cli:
        cli.run(['topic', 'list'], no_daemon=False)
        assert cli.daemon_running()
    assert not cli.daemon_running()


def test_ros_env_sets_ros_distro_only_where_unset():
    script = f'ALQG_VENV={sys.prefix}; source {ROOT}/tools/ros_env.sh; echo "$ROS_DISTRO"'
    env = {key: value for key, value in os.environ.items() if key != 'ROS_DISTRO'}
    unset = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                           check=True)
    assert unset.stdout.strip() == 'jazzy'
    chosen = subprocess.run(['bash', '-c', script], env=dict(env, ROS_DISTRO='rolling'),
                            capture_output=True, text=True, check=True)
    assert chosen.stdout.strip() == 'rolling'
