"""
The lifecycle controller driven with the real ``ros2 lifecycle`` command line.

``ros2 run alqg_ros controller_lifecycle`` is a separate process; plant and reference run in
the test's graph (lockstep, so what the plant does between two CLI calls depends on the
controller's state only). The ``ros2 lifecycle`` commands go through the domain's daemon once
it lists ``/controller``, as a user's do: without it each command spent its ``--spin-time``
(3 s, twice for ``set``) discovering the graph, and still said "Node not found" on a loaded
machine. Skipped without the ros2 command line.
"""

from alqg_ros.ros.controller_lifecycle_node import ControllerLifecycleNode
from ros2cli_helpers import ros2_cli
from ros_helpers import overrides, plant_beside_reference, ros_graph


def _lifecycle(cli, *args):
    """Run ``ros2 lifecycle ARGS /controller`` through the daemon (which knows the node)."""
    result = cli.run(['lifecycle', *args[:1], '/controller', *args[1:]], timeout=60.0,
                     check=False, no_daemon=False)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def _set(cli, transition):
    assert 'Transitioning successful' in _lifecycle(cli, 'set', transition)


def _no_progress(graph, plant):
    """Return whether the plant makes no step while the executor turns (lockstep: no command)."""
    graph.spin_for_steps(20)   # what was already in flight
    k = plant.plant.k
    graph.spin_for_steps(40)
    return plant.plant.k == k


def test_lifecycle_controller_runs_only_while_active():
    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        plant = plant_beside_reference(graph, {'duration': 0.0, 'lockstep_timeout': 60.0})
        node = cli.start(['run', 'alqg_ros', 'controller_lifecycle'])
        assert graph.spin_until(lambda: plant.started, timeout=60.0), node.output()
        cli.wait_for_node('/controller')
        state = _lifecycle(cli, 'get')
        assert state.startswith('unconfigured'), state
        _set(cli, 'configure')
        assert _no_progress(graph, plant) and plant.plant.k == 0
        _set(cli, 'activate')
        # the measurement of step 0, kept while inactive, is run at activation
        assert graph.spin_until(lambda: plant.plant.k >= 200, timeout=60.0), node.output()
        _set(cli, 'deactivate')
        assert _no_progress(graph, plant)
        stopped_at = plant.plant.k
        _set(cli, 'activate')
        assert graph.spin_until(lambda: plant.plant.k >= stopped_at + 100, timeout=60.0)
        assert plant.counters['commands_missed'] == 0
        assert plant.counters['watchdog_trips'] == 0
        _set(cli, 'shutdown')
        assert node.wait(timeout=30.0) == 0, node.output()
        output = node.output()
    assert output.count(': activated') == 2 and output.count(': deactivated') == 1
    assert f'initialised from the measurement at step {stopped_at} ' in output


def test_lifecycle_node_is_the_controller_with_lifecycle_publishers():
    with ros_graph() as graph:
        node = graph.add(ControllerLifecycleNode(context=graph.context,
                                                 parameter_overrides=overrides({'dt': 0.001})))
        assert node.phase == 'unconfigured'
        assert type(node._pub_command).__name__ == 'LifecyclePublisher'
        node.trigger_configure()
        assert node.phase == 'inactive'
        node.trigger_activate()
        assert node.phase == 'active'
        node.trigger_deactivate()
        node.trigger_cleanup()
        assert node.phase == 'unconfigured'
