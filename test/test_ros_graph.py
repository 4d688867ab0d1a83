"""The whole graph on private contexts: lockstep equals the offline run, restarts, isolation."""

import dataclasses
import gc
import time

from alqg_ros.core.simulation import run_offline
from alqg_ros.experiments.scenario_file import load_scenario
from alqg_ros.ros.controller_node import ControllerNode
from alqg_ros.ros.conversions import diagnostic_values
from alqg_ros.ros.graph_monitor import GraphMonitor
from alqg_ros.ros.parameters import scenario_parameters
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.reference_node import ReferenceNode
import numpy as np
import pytest
from ros_helpers import overrides, ros_graph


SERIES = ('x_true', 'y', 'x_hat', 'u', 'r', 'theta_hat', 'theta_true')


def _scenario(name, duration=None, adapter=None):
    scenario = load_scenario(name)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration)
    if adapter is not None:
        controller = dataclasses.replace(
            scenario.controller,
            adapter=dataclasses.replace(scenario.controller.adapter, kind=adapter))
        scenario = dataclasses.replace(scenario, controller=controller)
    return scenario


def _build(graph, scenario, plant_extra=None, controller_extra=None):
    """Add monitor, reference, controller and plant of ``scenario`` to ``graph``."""
    values = scenario_parameters(scenario)
    values['plant'].update({'expected_subscribers': 2, 'expected_truth_subscribers': 1})
    values['plant'].update(plant_extra or {})
    values['controller'].update(controller_extra or {})
    ctx = graph.context
    monitor = graph.add(GraphMonitor(scenario.dt, context=ctx))
    graph.add(ReferenceNode(context=ctx, parameter_overrides=overrides(values['reference'])))
    controller = graph.add(ControllerNode(context=ctx,
                                          parameter_overrides=overrides(values['controller'])))
    plant = graph.add(PlantNode(context=ctx, parameter_overrides=overrides(values['plant'])))
    return monitor, controller, plant, values


def _max_difference(record, offline):
    return {name: float(np.max(np.abs(getattr(record, name) - getattr(offline, name))))
            for name in SERIES}


def _assert_equal_to_offline(record, offline, tolerance=1e-9):
    assert record.n_steps == offline.n_steps
    assert np.array_equal(record.t, offline.t)
    differences = _max_difference(record, offline)
    assert all(value <= tolerance for value in differences.values()), differences


def test_full_lockstep_run_equals_the_offline_run():
    scenario = _scenario('adapted')
    offline = run_offline(scenario)
    with ros_graph() as graph:
        monitor, controller, plant, _ = _build(graph, scenario)
        assert graph.spin_until(lambda: plant.done and monitor.is_complete(scenario.n_steps),
                                timeout=120.0)
        record = monitor.build_record(scenario.n_steps)
    _assert_equal_to_offline(record, offline)
    assert plant.counters['commands_applied'] == scenario.n_steps
    assert plant.counters['commands_missed'] == 0
    assert controller.counters['riccati_fallbacks'] == offline.meta['riccati_fallbacks']


@pytest.mark.parametrize('name, adapter', [
    ('step_change', 'rls'), ('voltage_limit', 'rls'), ('time_varying', 'oracle'),
    ('adapted_integral', 'paper'), ('sensor_noise', 'supervised'),
    ('time_varying', 'joint_ekf')])
def test_issue5_experiments_run_through_the_graph_as_offline(name, adapter):
    # The issue-5 options (RLS, oracle from the ground truth, integral action, voltage limit)
    # and the issue-11 adapters (supervised noise_aware, joint_ekf: the node passes its W to
    # them as the offline runner does) cross the parameter mapping and DDS unchanged.
    # step_change switches at 0.5 s: run past it.
    scenario = _scenario(name, 0.55 if name == 'step_change' else 0.1, adapter)
    offline = run_offline(scenario)
    with ros_graph('events') as graph:
        monitor, _, plant, _ = _build(graph, scenario)
        assert graph.spin_until(lambda: plant.done and monitor.is_complete(scenario.n_steps),
                                timeout=60.0)
        record = monitor.build_record(scenario.n_steps)
        params = monitor.last_params
    _assert_equal_to_offline(record, offline)
    if adapter == 'supervised':  # issue 11: the supervisor's decisions are in /alqg/params
        values = diagnostic_values(params)
        accepted = sum(offline.meta['supervisor_accepted'])
        assert 0 < int(values['supervisor_accepts']) <= accepted
        assert int(values['supervisor_refusals']) <= sum(offline.meta['supervisor_refused'])
        assert 'supervisor_refusals_k_bw_l' in values


@pytest.mark.parametrize('name, executor', [
    ('known', 'events'), ('uncertain', 'events'), ('time_varying', 'events'),
    ('time_varying_adapted', 'events'), ('sensor_noise', 'events'), ('adapted', 'single')])
def test_short_lockstep_runs_equal_offline(name, executor):
    scenario = _scenario(name, 0.1)
    offline = run_offline(scenario)
    with ros_graph(executor) as graph:
        monitor, _, plant, _ = _build(graph, scenario)
        assert graph.spin_until(lambda: plant.done and monitor.is_complete(scenario.n_steps),
                                timeout=60.0)
        record = monitor.build_record(scenario.n_steps)
    _assert_equal_to_offline(record, offline)


def test_restarted_controller_takes_over():
    # SingleThreadedExecutor: removing a node from it drops that node's pending callbacks
    scenario = _scenario('adapted', 0.3)
    with ros_graph('single') as graph:
        monitor, controller, plant, values = _build(graph, scenario,
                                                    plant_extra={'lockstep_timeout': 0.1})
        assert graph.spin_until(lambda: plant.plant.k >= 100, timeout=60.0)
        graph.executor.remove_node(controller)
        graph.nodes.remove(controller)
        controller.destroy_node()
        assert graph.spin_until(lambda: plant.counters['commands_missed'] >= 1, timeout=10.0)
        stopped_at = plant.plant.k
        replacement = graph.add(ControllerNode(
            context=graph.context, parameter_overrides=overrides(values['controller'])))
        assert graph.spin_until(lambda: plant.done, timeout=60.0)
    assert plant.counters['watchdog_trips'] >= 1
    assert replacement.counters['steps'] >= 1
    assert plant.counters['commands_applied'] >= stopped_at
    assert plant.counters['commands_applied'] + plant.counters['commands_missed'] == \
        scenario.n_steps
    assert replacement.controller.k == replacement.counters['steps']


def test_two_graphs_on_different_domains_do_not_see_each_other():
    first, second = _scenario('adapted', 0.1), _scenario('known', 0.1)
    offline = {'a': run_offline(first), 'b': run_offline(second)}
    with ros_graph() as graph_a, ros_graph() as graph_b:
        assert graph_a.domain_id != graph_b.domain_id
        monitor_a, _, plant_a, _ = _build(graph_a, first)
        monitor_b, _, plant_b, _ = _build(graph_b, second)
        deadline = time.monotonic() + 60.0
        while not (plant_a.done and plant_b.done and monitor_a.is_complete(first.n_steps)
                   and monitor_b.is_complete(second.n_steps)):
            assert time.monotonic() < deadline, 'the two graphs did not finish'
            graph_a.executor.spin_once(timeout_sec=0.001)
            graph_b.executor.spin_once(timeout_sec=0.001)
        assert monitor_a.count_publishers('/alqg/joint_states') == 1
        assert monitor_b.count_publishers('/alqg/joint_states') == 1
        record_a = monitor_a.build_record(first.n_steps)
        record_b = monitor_b.build_record(second.n_steps)
    # any message crossing domains would have broken equality or the step counts
    assert len(monitor_a.series['y']) == first.n_steps
    assert len(monitor_b.series['y']) == second.n_steps
    _assert_equal_to_offline(record_a, offline['a'])
    _assert_equal_to_offline(record_b, offline['b'])


def test_realtime_in_process_run_completes_and_reports():
    scenario = _scenario('known', 0.1)
    with ros_graph() as graph:
        monitor, _, plant, _ = _build(graph, scenario, plant_extra={'mode': 'realtime'})
        assert graph.spin_until(lambda: plant.done and monitor.is_complete(scenario.n_steps),
                                timeout=60.0)
        record = monitor.build_record(scenario.n_steps)
    counters = plant.counters
    assert counters['commands_applied'] + counters['commands_late'] + \
        counters['commands_missed'] == scenario.n_steps
    assert np.all(np.isfinite(record.u))
    assert plant.latency_percentiles()['n'] >= 1
    # freeze_gc (default true): the start-up objects were frozen before the 1/dt timer ran
    frozen = gc.get_freeze_count()
    gc.unfreeze()  # leave the test process as it was
    assert plant.frozen_objects > 1000 and frozen > 0
