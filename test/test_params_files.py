"""Params files are accepted exactly as rclpy reads them for the node's fully qualified name."""

import signal

from alqg_ros.core.errors import ScenarioError
from alqg_ros.ros.controller_node import ControllerNode
from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
from alqg_ros.ros.node_common import run_node
from alqg_ros.ros.params_files import files_setting, read_params_file
import pytest
from ros2cli_helpers import ros2_cli
from ros_helpers import overrides, ros_graph
import yaml


MIXED = {
    '/robot1/controller': {'ros__parameters': {'max_rate': 4321.0}},
    '/**': {'ros__parameters': {'use_sim_time': False,
                                'qos_overrides': {'/alqg/command': {'publisher': {'depth': 5}}},
                                'some_other_tool.level': 3}},
    '/other_node': {'ros__parameters': {'gain': 7, 'dt': 'not a number'}},
    '/robot1/*': {'ros__parameters': {'dt': 0.002}},
}


@pytest.fixture
def domain(monkeypatch):
    """Put nodes started with run_node on a reserved domain; restore the signal handlers."""
    reserved = reserve_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(reserved))
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield reserved
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        release_domain_id(reserved)


def _write(tmp_path, document, name='params.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document))
    return str(path)


def _start(argv):
    """Run the controller's main until it is built; return (exit code, its values)."""
    seen = {}

    def built(node):
        seen.update(node._values)
        seen['fqn'] = node.get_fully_qualified_name()
        return True
    return run_node(ControllerNode, ['controller'] + argv, 'controller', done=built), seen


def test_a_namespaced_node_takes_what_rclpy_gives_it_from_a_mixed_file(tmp_path, domain):
    path = _write(tmp_path, MIXED)
    code, values = _start(['--ros-args', '-r', '__ns:=/robot1', '--params-file', path])
    assert code == 0
    assert values['fqn'] == '/robot1/controller'
    assert values['max_rate'] == 4321.0 and values['dt'] == 0.002


def test_a_bad_value_is_refused_naming_file_key_and_range(tmp_path, domain, capsys):
    path = _write(tmp_path, {'/robot1/*': {'ros__parameters': {'max_rate': -1.0}}})
    code, _ = _start(['--ros-args', '-r', '__ns:=/robot1', '--params-file', path])
    err = capsys.readouterr().err
    assert code == 2
    assert path in err and 'max_rate' in err and '(0.0, 1000000000000.0]' in err
    assert '/robot1/controller' in err


def test_a_renamed_node_restarts_from_its_own_ros2_param_dump(tmp_path, domain):
    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        graph.add(ControllerNode(context=graph.context, namespace='robot1',
                                 parameter_overrides=overrides({'max_rate': 1234.5,
                                                                'params_period': 7})))
        dump = cli.run(['param', 'dump', '/robot1/controller'], timeout=60.0,
                       spin=lambda: graph.executor.spin_once(timeout_sec=0.02))
    path = tmp_path / 'dump.yaml'
    path.write_text(dump.stdout)
    assert '/robot1/controller' in yaml.safe_load(dump.stdout)
    code, values = _start(['--ros-args', '-r', '__ns:=/robot1', '--params-file', str(path)])
    assert code == 0
    assert values['max_rate'] == 1234.5 and values['params_period'] == 7


def test_read_params_file_accepts_global_keys_other_nodes_and_wildcards(tmp_path):
    document = dict(MIXED)
    document['/*'] = {'ros__parameters': {'frequency': 2.0}}
    document['/plant'] = {'ros__parameters': {'duration': 0.5}}
    values = read_params_file(_write(tmp_path, document))
    assert values == {'plant': {'duration': 0.5}, 'controller': {},
                      'reference': {'frequency': 2.0}}


def test_read_params_file_refuses_a_typo_in_a_section_of_one_node(tmp_path):
    path = _write(tmp_path, {'/controller': {'ros__parameters': {'adapter': {'gama': [0.1]}}}})
    with pytest.raises(ScenarioError) as info:
        read_params_file(path)
    assert path in str(info.value) and 'adapter.gama' in str(info.value)


def test_files_setting_names_the_files_with_the_key(tmp_path):
    first = _write(tmp_path, {'/**': {'ros__parameters': {'adapter': {'gamma': [1.0]}}}}, 'a')
    second = _write(tmp_path, {'/x': {'ros__parameters': {'adapter.gamma': [1.0]}}}, 'b')
    third = _write(tmp_path, {'/x': {'ros__parameters': {'dt': 0.1}}}, 'c')
    assert files_setting([first, second, third], 'adapter.gamma') == [first, second]
