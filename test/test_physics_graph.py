"""The lockstep graph on the MuJoCo plant: equal to offline, odometry on ``alqg/odom``."""

import dataclasses

from alqg_ros.core.errors import ParameterError
from alqg_ros.core.odometry import DiffDriveOdometry
from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments.scenario_file import load_scenario
from alqg_ros.ros.controller_node import ControllerNode
from alqg_ros.ros.graph_monitor import GraphMonitor
from alqg_ros.ros.odometry_conversions import Odometry, pose_from_odometry
from alqg_ros.ros.parameters import scenario_parameters
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.qos import qos, topic
from alqg_ros.ros.reference_node import ReferenceNode
import numpy as np
import pytest
from ros_helpers import overrides, ros_graph


SERIES = ('x_true', 'y', 'x_hat', 'u', 'r', 'theta_hat', 'theta_true')


def test_lockstep_graph_on_mujoco_equals_offline_and_publishes_odometry():
    scenario = dataclasses.replace(load_scenario('physics_adapted'), duration=0.2)
    offline = run_offline(scenario)
    values = scenario_parameters(scenario)
    assert values['plant']['plant.kind'] == 'mujoco'
    values['plant'].update({'expected_subscribers': 2, 'expected_truth_subscribers': 1,
                            'odom_frame_id': 'odom_test', 'base_frame_id': 'base_test'})
    odometry, truth = [], []
    with ros_graph() as graph:
        ctx = graph.context
        monitor = graph.add(GraphMonitor(scenario.dt, context=ctx))
        probe = graph.add(ReferenceNode(context=ctx, node_name='odom_probe',
                                        parameter_overrides=overrides(values['reference'])))
        probe.create_subscription(Odometry, topic('odom'), odometry.append, qos('odom'))
        probe.create_subscription(Odometry, topic('ground_truth_odom'), truth.append,
                                  qos('ground_truth_odom'))
        graph.add(ReferenceNode(context=ctx, parameter_overrides=overrides(values['reference'])))
        graph.add(ControllerNode(context=ctx, parameter_overrides=overrides(values['controller'])))
        plant = graph.add(PlantNode(context=ctx, parameter_overrides=overrides(values['plant'])))
        assert graph.spin_until(
            lambda: plant.done and monitor.is_complete(scenario.n_steps)
            and len(odometry) == len(truth) == scenario.n_steps // 10, timeout=120.0)
        record = monitor.build_record(scenario.n_steps)
    differences = {name: float(np.max(np.abs(getattr(record, name) - getattr(offline, name))))
                   for name in SERIES}
    assert all(value <= 1e-9 for value in differences.values()), differences
    assert record.meta.get('plant_kind', 'mujoco') == 'mujoco'
    # the odometry is the dead reckoning of the measured rates, in the frames asked for
    dead_reckoning = DiffDriveOdometry(scenario.plant.constants)
    expected = [dead_reckoning.pose]
    for k in range(scenario.n_steps - 1):
        expected.append(dead_reckoning.update(offline.y[k, :2] * scenario.dt))
    last = odometry[-1]
    assert (last.header.frame_id, last.child_frame_id) == ('odom_test', 'base_test')
    stamp_k = (last.header.stamp.sec * 10 ** 9 + last.header.stamp.nanosec) // 10 ** 6
    assert np.allclose(pose_from_odometry(last)[:3], expected[stamp_k], atol=1e-12)
    true_x = pose_from_odometry(truth[-1])[0]
    assert true_x > 0.01 and abs(true_x - expected[stamp_k][0]) < 0.02 * true_x


def test_report_of_a_physics_bag_draws_the_path_from_both_odometry_topics(tmp_path):
    import importlib
    from pathlib import Path
    import sys

    from alqg_ros.bag.odometry_reader import read_odometry
    from alqg_ros.cli.report import write_report

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'benchmarks'))
    run_graph = importlib.import_module('bench_recorder').run_graph
    scenario = dataclasses.replace(load_scenario('physics_known'), duration=0.2)
    result = run_graph(scenario, 'inprocess', str(tmp_path), bag_name='physics')
    odometry = read_odometry(result['bag'])
    assert odometry is not None and len(odometry['t']) == scenario.n_steps // 10
    assert np.all(np.diff(odometry['t']) > 0)
    assert odometry['truth'][-1, 0] > 0.01  # the robot drove forward
    assert np.allclose(odometry['odom'][:, :2], odometry['truth'][:, :2], atol=2e-3)
    report = write_report([result['bag']], str(tmp_path / 'report'))
    name = next(iter(report['metrics']))
    assert (Path(report['out_dir']) / name / 'path.png').stat().st_size > 1000


def test_plant_node_refuses_bad_mujoco_parameters_naming_key_and_range():
    with ros_graph() as graph:
        bad = {'plant.kind': 'mujoco', 'plant.friction': -1.0}
        with pytest.raises(ParameterError, match=r'plant\.friction.*\[0\.0, 1000000\.0\]'):
            PlantNode(context=graph.context, parameter_overrides=overrides(bad))
        with pytest.raises(ParameterError, match='plant.kind'):
            PlantNode(context=graph.context,
                      parameter_overrides=overrides({'plant.kind': 'gazebo'}))
        with pytest.raises(ParameterError, match='contact_timeconst'):
            PlantNode(context=graph.context, parameter_overrides=overrides(
                {'plant.kind': 'mujoco', 'plant.contact_timeconst': 1e-4}))
