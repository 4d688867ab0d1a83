r"""
Lockstep throughput of the ROS graph with and without the recorder, measured in one run.

Usage (from the checkout, venv active or via ``.venv/bin/python``)::

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=$PWD/.venv PYTHONPATH=$PWD \\
        .venv/bin/python benchmarks/bench_recorder.py --scenario known --duration 2 --repeats 2

Each repetition runs the scenario three ways, interleaved so that machine noise hits all of
them alike: no recorder, the recorder as a separate process (``python -m
alqg_ros.ros.recorder_node``, SingleThreadedExecutor with message info, as ``alqg run
--record`` would start it), and the recorder in the graph's process and executor
(EventsExecutor, ``message_info:=false``). It prints steps per second of each and the cost of
recording relative to no recorder (target: at most 20 %), and checks that every message the
nodes published is in the bag.

The graph is built here from the node classes (plant, controller, reference) with
:func:`alqg_ros.ros.parameters.scenario_parameters`; the recorder is made ready before the
plant is spun, so step 0 is recorded too. ``run_graph`` is also used by
``test/test_recorder_graph.py``.
"""

import argparse
import dataclasses
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional

from alqg_ros.ros.controller_node import ControllerNode
from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
from alqg_ros.ros.node_common import make_executor
from alqg_ros.ros.parameters import scenario_parameters
from alqg_ros.ros.plant_node import PlantNode
from alqg_ros.ros.recorder_node import RecorderNode
from alqg_ros.ros.reference_node import ReferenceNode
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _overrides(values: Dict[str, object]) -> List[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


def _count_publishes(nodes) -> Dict[str, int]:
    """Wrap every publisher of ``nodes`` so that each publish is counted per topic."""
    counts: Dict[str, int] = {}
    for node in nodes:
        for pub in node.publishers:
            name = pub.topic_name
            if name.startswith('/rosout') or name == '/parameter_events':
                continue
            counts.setdefault(name, 0)
            original = pub.publish

            def publish(msg, _original=original, _name=name):
                counts[_name] += 1
                return _original(msg)
            pub.publish = publish
    return counts


def start_recorder_process(domain_id: int, out_dir: str, name: str,
                           *params: str) -> subprocess.Popen:
    """
    Start the recorder executable on ``domain_id``.

    Parameters
    ----------
    domain_id : int
        ROS domain.
    out_dir, name : str
        Bag location.
    *params : str
        Extra ``name:=value`` parameters.

    Returns
    -------
    subprocess.Popen
        The process (stdout/stderr piped).

    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONPATH=ROOT,
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return subprocess.Popen(
        [sys.executable, '-m', 'alqg_ros.ros.recorder_node', '--ros-args',
         '-p', f'output_dir:={out_dir}', '-p', f'bag_name:={name}',
         *[arg for item in params for arg in ('-p', item)]],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _spin_until(executor, condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


def run_graph(scenario, record: Optional[str] = None, out_dir: Optional[str] = None,
              bag_name: str = 'run', timeout: float = 300.0) -> Dict[str, object]:
    """
    Run ``scenario`` through the lockstep graph in this process, optionally recorded.

    Parameters
    ----------
    scenario : alqg_ros.core.scenario.Scenario
        What to run.
    record : {None, 'process', 'process-single', 'process-offload', 'inprocess',
              'inprocess-offload', 'tap', 'tap-sync'}
        No recorder, the recorder executable (EventsExecutor; or SingleThreadedExecutor with
        message info), a RecorderNode in the graph's executor subscribing like any node, or a
        RecorderNode recording the graph's publishers directly
        (:meth:`RecorderNode.attach_publishers`, writing on a background thread or inline);
        ``-offload``: the bag is written by a helper process (``offload_writer``).
    out_dir : str, optional
        Where the bag goes (required when recording).
    bag_name : str
        Bag name.
    timeout : float
        Wall-clock limit, s.

    Returns
    -------
    dict
        ``steps``, ``seconds`` (from step 0 to the last command), ``steps_per_s``,
        ``published`` (topic -> count), ``bag`` (directory or None), ``recorder_rc``.

    """
    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=rclpy.SignalHandlerOptions.NO)
    executor = make_executor(context, 'events')
    nodes = []
    proc = None
    result: Dict[str, object] = {'bag': None, 'recorder_rc': None}
    try:
        params = scenario_parameters(scenario)
        controller = ControllerNode(context=context,
                                    parameter_overrides=_overrides(params['controller']))
        reference = ReferenceNode(context=context,
                                  parameter_overrides=_overrides(params['reference']))
        plant = PlantNode(context=context, parameter_overrides=_overrides(params['plant']))
        nodes = [controller, reference, plant]
        published = _count_publishes(nodes)
        for node in (controller, reference):
            executor.add_node(node)
        topics = sorted(published)
        recorder = None
        if record in ('inprocess', 'inprocess-offload', 'tap', 'tap-sync'):
            recorder = RecorderNode(out_dir, bag_name, context=context, message_info=False,
                                    offload_writer=record == 'inprocess-offload')
            nodes.append(recorder)
            executor.add_node(recorder)
            if record.startswith('tap'):
                recorder.attach_publishers(nodes[:3], background=record == 'tap')
            _spin_until(executor, lambda: recorder.is_recording(topics), 30.0,
                        'the recorder to subscribe')
        elif record in ('process', 'process-single', 'process-offload'):
            extra = (('executor:=single', 'message_info:=true') if record == 'process-single'
                     else ('executor:=events', 'message_info:=false'))
            extra += (f'offload_writer:={str(record == "process-offload").lower()}',)
            proc = start_recorder_process(domain, out_dir, bag_name, *extra)

            def recorder_seen() -> bool:
                if proc.poll() is not None:
                    raise RuntimeError(f'recorder exited: {proc.communicate()[1]}')
                return all(any(i.node_name == 'recorder'
                               for i in controller.get_subscriptions_info_by_topic(t))
                           for t in topics)
            _spin_until(executor, recorder_seen, 60.0, 'the recorder process to subscribe')
        if record:
            def all_matched() -> bool:
                return all(pub.get_subscription_count()
                           >= len(node.get_subscriptions_info_by_topic(pub.topic_name))
                           for node in nodes[:3] for pub in node.publishers
                           if pub.topic_name in published)
            _spin_until(executor, all_matched, 30.0, 'publishers to match the recorder')
        executor.add_node(plant)
        deadline = time.monotonic() + timeout
        while not plant.started and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.001)
        start = time.perf_counter()
        while not plant.done and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        seconds = time.perf_counter() - start
        if plant.failed or not plant.done:
            raise RuntimeError(f'plant did not finish: {plant.failed}')
        steps = int(scenario.n_steps)
        result.update(steps=steps, seconds=seconds, steps_per_s=steps / seconds,
                      published=dict(published))
        if recorder is not None:
            total = sum(published.values())
            _spin_until(executor, lambda: recorder.received >= total, 60.0,
                        'the recorder to receive everything')
            recorder.close()
            result['bag'] = recorder.bag_dir
        if proc is not None:
            for node in nodes[:3]:
                for pub in node.publishers:
                    if pub.topic_name in published:
                        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=60)
            result['recorder_rc'] = proc.returncode
            result['recorder_stderr'] = err
            result['bag'] = os.path.join(out_dir, bag_name)
        return result
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
        release_domain_id(domain)


def bag_counts(bag_dir: str) -> Dict[str, int]:
    """
    Return topic -> message count from a bag's metadata.yaml.

    Parameters
    ----------
    bag_dir : str
        Bag directory.

    Returns
    -------
    dict
        Counts.

    """
    from alqg_ros.bag.reader import read_metadata
    info = read_metadata(bag_dir)
    return {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run the benchmark and print the figures.

    Parameters
    ----------
    argv : list of str, optional
        Command line.

    Returns
    -------
    int
        0, or 1 if a bag missed messages.

    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='known')
    parser.add_argument('--duration', type=float, default=2.0, help='seconds of sim time')
    parser.add_argument('--repeats', type=int, default=2)
    parser.add_argument('--modes', default='none,process,inprocess,inprocess-offload')
    args = parser.parse_args(argv)
    from alqg_ros.experiments.scenario_file import load_scenario
    scenario = dataclasses.replace(load_scenario(args.scenario), duration=args.duration)
    modes = [m for m in args.modes.split(',') if m]
    rates: Dict[str, List[float]] = {m: [] for m in modes}
    lost = False
    with tempfile.TemporaryDirectory(prefix='alqg_bench_') as tmp:
        for rep in range(args.repeats):
            for mode in modes:
                result = run_graph(scenario, None if mode == 'none' else mode, tmp,
                                   bag_name=f'{mode}_{rep}')
                rates[mode].append(result['steps_per_s'])
                line = f'rep {rep} {mode:>9}: {result["steps_per_s"]:8.0f} steps/s'
                if result['bag']:
                    counts = bag_counts(result['bag'])
                    missing = {t: n - counts.get(t, 0) for t, n in result['published'].items()
                               if counts.get(t, 0) != n}
                    lost = lost or bool(missing)
                    line += (f'  bag {sum(counts.values())} msgs, '
                             f'{"complete" if not missing else f"MISSING {missing}"}')
                print(line, flush=True)
    base = sorted(rates.get('none', []))
    print(f'\n{scenario.name}, {scenario.n_steps} steps per run, {args.repeats} repeats '
          '(median steps/s)')
    median = {m: statistics.median(v) for m, v in rates.items() if v}
    for mode, value in median.items():
        cost = ''
        if base and mode != 'none':
            cost = f'  recording cost {100.0 * (1 - value / median["none"]):5.1f} %'
        spread = f'(min {min(rates[mode]):.0f}, max {max(rates[mode]):.0f})'
        print(f'  {mode:>14}: {value:8.0f} {spread}{cost}')
    return 1 if lost else 0


if __name__ == '__main__':
    sys.exit(main())
