r"""
Speed of the ROS graph: lockstep steps/s and realtime command latency, beside rclpy ping-pong.

Prints, all measured in the same run on the same machine (figures on a shared machine are
noisy: compare the ratios of one run):

1. bare rclpy ping-pong (one Float64MultiArray each way) in one process and across two
   processes, for the chosen executor and for SingleThreadedExecutor, and once more with
   serialised bytes both ways (raw subscriptions, ``publish(bytes)``), as the graph's per-step
   topics now travel;
2. lockstep steps/s of the graph (plant, controller, reference) in one process and with each
   node in its own process, for scenarios with and without adaptation (the adapted ones
   re-solve two Riccati equations per step), without and with the entry script's monitor:
   the median (min-max) of ``--repeats`` interleaved runs;
3. realtime at 1 kHz over ``--realtime-duration`` s (multi-process): the share of late commands
   (no new command by the next tick, so the old one is held), missed ones, and the p50/p99 of
   the command latency (publish of step k -> arrival of its command at the plant).

Run::

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=$PWD/.venv PYTHONPATH=$PWD \\
        .venv/bin/python benchmarks/bench_graph.py [--quick]

"""

import argparse
import ast
import dataclasses
import os
from pathlib import Path
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional


ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from alqg_ros.core.timebase import step_count  # noqa: E402
from alqg_ros.experiments.scenario_file import load_scenario  # noqa: E402
from alqg_ros.ros.domain import release_domain_id, reserve_domain_id  # noqa: E402
from alqg_ros.ros.node_common import make_executor, spin_until_stopped  # noqa: E402
from alqg_ros.ros.parameters import scenario_parameters, write_params_file  # noqa: E402
from alqg_ros.ros.qos import data_qos  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402


# --------------------------------------------------------------------------------------------
# ping-pong
# --------------------------------------------------------------------------------------------

class _Pong(Node):
    """Echo every ping (as messages, or as serialised bytes with ``raw``)."""

    def __init__(self, raw: bool = False, **kwargs) -> None:
        """Create the echo."""
        super().__init__('pong', **kwargs)
        self._pub = self.create_publisher(Float64MultiArray, 'bench/pong', data_qos())
        self.create_subscription(Float64MultiArray, 'bench/ping', self._pub.publish, data_qos(),
                                 raw=raw)


class _Ping(Node):
    """Send a ping when the previous pong came back."""

    def __init__(self, count: int, raw: bool = False, **kwargs) -> None:
        """Create the endpoints."""
        super().__init__('ping', **kwargs)
        self.count = count
        self.done = 0
        self.pub = self.create_publisher(Float64MultiArray, 'bench/ping', data_qos())
        self.sub = self.create_subscription(Float64MultiArray, 'bench/pong', self._on_pong,
                                            data_qos(), raw=raw)
        self.msg = Float64MultiArray(data=[1.0, 2.0])
        if raw:
            self.msg = serialize_message(self.msg)

    def _on_pong(self, msg: object) -> None:
        """Count a round trip and send the next ping."""
        self.done += 1
        self.last_pong = time.perf_counter()
        if self.done < self.count:
            self.pub.publish(self.msg)


def _spin_until(executor, condition, timeout: float) -> bool:
    """Spin until ``condition()`` or the deadline."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def ping_pong(count: int, executor_kind: str, multi_process: bool, raw: bool = False) -> float:
    """Return round trips per second of a ping-pong (``raw``: serialised bytes both ways)."""
    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = make_executor(context, executor_kind)
    child = None
    nodes = []
    try:
        ping = _Ping(count, raw, context=context)
        nodes.append(ping)
        executor.add_node(ping)
        if multi_process:
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                       PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
            child = subprocess.Popen([sys.executable, __file__, '--pong', executor_kind]
                                     + (['--raw'] if raw else []), env=env)
        else:
            pong = _Pong(raw, context=context)
            nodes.append(pong)
            executor.add_node(pong)
        ready = _spin_until(executor, lambda: ping.pub.get_subscription_count() >= 1
                            and ping.sub.get_publisher_count() >= 1, 60.0)
        if not ready:
            return float('nan')
        start = time.perf_counter()
        ping.pub.publish(ping.msg)
        _spin_until_fast(executor, ping, lambda: ping.done >= count, 120.0)
        return ping.done / (ping.last_pong - start)
    finally:
        if child is not None:
            child.terminate()
            child.wait(timeout=10)
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
        release_domain_id(domain)


def _spin_until_fast(executor, node, condition, timeout: float) -> None:
    """Spin inside rclpy as the node processes do (the measured loop), polling every 10 ms."""
    deadline = time.monotonic() + timeout
    spin_until_stopped(executor, node, lambda: condition() or time.monotonic() > deadline,
                       poll_period=0.01)


def _pong_main(executor_kind: str, raw: bool) -> int:
    """Run the pong side of a multi-process ping-pong."""
    import signal
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    executor = make_executor(context, executor_kind)
    node = _Pong(raw, context=context)
    executor.add_node(node)
    stop = {'flag': False}
    signal.signal(signal.SIGTERM, lambda *a: stop.update(flag=True))
    while not stop['flag']:
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    return 0


def offline_steps_per_second(name: str, duration: float) -> float:
    """Return steps/s of the core alone (run_offline), the ceiling of any graph."""
    from alqg_ros.core.simulation import run_offline
    scenario = dataclasses.replace(load_scenario(name), duration=duration)
    start = time.perf_counter()
    record = run_offline(scenario)
    return record.n_steps / (time.perf_counter() - start)


# --------------------------------------------------------------------------------------------
# lockstep graph
# --------------------------------------------------------------------------------------------

def lockstep_in_process(name: str, duration: float, executor_kind: str,
                        monitor: bool) -> Dict[str, float]:
    """Return steps/s of the in-process graph (plant start to last command)."""
    from rclpy.parameter import Parameter

    from alqg_ros.ros.controller_node import ControllerNode
    from alqg_ros.ros.graph_monitor import GraphMonitor
    from alqg_ros.ros.plant_node import PlantNode
    from alqg_ros.ros.reference_node import ReferenceNode

    scenario = dataclasses.replace(load_scenario(name), duration=duration)
    values = scenario_parameters(scenario)
    values['plant']['expected_subscribers'] = 1 + int(monitor)
    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = make_executor(context, executor_kind)
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    def params(node):
        return [Parameter(k, value=v) for k, v in values[node].items()]

    try:
        if monitor:
            add(GraphMonitor(scenario.dt, context=context))
        add(ReferenceNode(context=context, parameter_overrides=params('reference')))
        add(ControllerNode(context=context, parameter_overrides=params('controller')))
        plant = add(PlantNode(context=context, parameter_overrides=params('plant')))
        _spin_until(executor, lambda: plant.started, 60.0)
        _spin_until_fast(executor, plant, lambda: plant.done, 600.0)
        elapsed = plant.finished_at - plant.started_at
        return {'steps_per_s': plant.plant.k / elapsed, 'steps': plant.plant.k}
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
        release_domain_id(domain)


_STAMP = re.compile(r'\[(\d+\.\d+)\] \[plant\]: (starting|run complete)')
_COUNTS = re.compile(r'run complete: (\d+) steps; (\{.*\}); command latency p50 ([\d.na]+) ms, '
                     r'p99 ([\d.na]+) ms')


def graph_processes(name: str, duration: float, mode: str,
                    monitor: bool = False) -> Dict[str, object]:
    """Run plant, controller and reference as three processes; parse the plant's log."""
    from alqg_ros.cli.run import child_environment, node_command

    scenario = dataclasses.replace(load_scenario(name), duration=duration)
    values = scenario_parameters(scenario)
    values['plant'].update({'mode': mode, 'expected_subscribers': 1 + int(monitor)})
    values['controller']['mode'] = mode
    domain = reserve_domain_id()
    env = child_environment(domain)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_params_file(values, str(Path(tmp) / 'params.yaml'))
        procs = {node: subprocess.Popen(node_command(node, [path]), env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True)
                 for node in ('reference', 'controller')}
        plant = subprocess.Popen(node_command('plant', [path]), env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        monitor_ctx = None
        try:
            if monitor:
                monitor_ctx = _monitor_in_background(domain, scenario.dt)
            output = plant.communicate(timeout=600 + duration * 5)[0]
        finally:
            for proc in procs.values():
                proc.send_signal(2)
            for proc in procs.values():
                try:
                    proc.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
            if monitor_ctx is not None:
                monitor_ctx()
            release_domain_id(domain)
    stamps = {kind: float(t) for t, kind in _STAMP.findall(output)}
    counts = _COUNTS.search(output)
    if 'starting' not in stamps or 'run complete' not in stamps or counts is None:
        return {'error': output[-500:]}
    steps = int(counts.group(1))
    result: Dict[str, object] = {'steps': steps,
                                 'steps_per_s': steps / (stamps['run complete']
                                                         - stamps['starting'])}
    counters = ast.literal_eval(counts.group(2))  # the plant's dict of int counters
    result.update(counters)
    result['latency_p50_ms'] = float(counts.group(3))
    result['latency_p99_ms'] = float(counts.group(4))
    return result


def _monitor_in_background(domain: int, dt: float):
    """Spin a GraphMonitor in a thread (as alqg run does); return its stop function."""
    import threading

    from alqg_ros.ros.graph_monitor import GraphMonitor
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = make_executor(context, 'events')
    node = GraphMonitor(dt, context=context)
    executor.add_node(node)
    stop = {'flag': False}

    def spin():
        while not stop['flag']:
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()

    def close():
        stop['flag'] = True
        thread.join(timeout=5)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)

    return close


# --------------------------------------------------------------------------------------------

def _machine() -> str:
    """Describe the machine."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, 'getloadavg') else ('?',)
    return (f'{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, '
            f'load average {load[0]:.2f} at start')


def main(argv: Optional[List[str]] = None) -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--pong', default=None, help=argparse.SUPPRESS)
    parser.add_argument('--raw', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--duration', type=float, default=2.0,
                        help='simulated s of each lockstep run (default 2)')
    parser.add_argument('--realtime-duration', type=float, default=10.0,
                        help='s of the 1 kHz realtime run (default 10)')
    parser.add_argument('--round-trips', type=int, default=5000)
    parser.add_argument('--repeats', type=int, default=3,
                        help='interleaved repetitions of each lockstep run (default 3)')
    parser.add_argument('--quick', action='store_true',
                        help='short runs (0.5 s lockstep, 2 s realtime, 2000 round trips)')
    args = parser.parse_args(argv)
    if args.pong:
        return _pong_main(args.pong, args.raw)
    if args.quick:
        args.duration, args.realtime_duration, args.round_trips = 0.5, 2.0, 2000
        args.repeats = 1
    print(f'machine: {_machine()}')
    print(f'executor: {args.executor}; lockstep runs of {args.duration:g} s '
          f'({step_count(args.duration, 0.001)} steps)')
    for kind in dict.fromkeys((args.executor, 'single')):
        one = ping_pong(args.round_trips, kind, False)
        two = ping_pong(args.round_trips, kind, True)
        print(f'ping-pong {kind:6s}: in-process {one:8.0f} round trips/s, '
              f'multi-process {two:8.0f} round trips/s')
    # the graph publishes bytes and reads raw subscriptions on its per-step topics
    one = ping_pong(args.round_trips, args.executor, False, raw=True)
    two = ping_pong(args.round_trips, args.executor, True, raw=True)
    print(f'ping-pong {args.executor:6s} raw bytes: in-process {one:8.0f} round trips/s, '
          f'multi-process {two:8.0f} round trips/s')
    for name in ('known', 'adapted'):
        print(f'offline core (run_offline, no ROS) {name:8s}: '
              f'{offline_steps_per_second(name, args.duration):7.0f} steps/s')
    # lockstep: the configurations interleaved, --repeats times; median (min-max) of each
    configs = [(name, where, monitor) for name in ('known', 'adapted')
               for where in ('in-process', 'multi-process') for monitor in (False, True)]
    rates: Dict[tuple, List[float]] = {config: [] for config in configs}
    for _ in range(args.repeats):
        for config in configs:
            name, where, monitor = config
            if where == 'in-process':
                result = lockstep_in_process(name, args.duration, args.executor, monitor)
            else:
                result = graph_processes(name, args.duration, 'lockstep', monitor)
            if 'error' in result:
                print(f'lockstep {where} {name}: failed: {result["error"]}')
                continue
            rates[config].append(result['steps_per_s'])
    for (name, where, monitor), values in rates.items():
        if values:
            print(f'lockstep {where:13s} {name:8s} monitor={str(monitor):5s}: '
                  f'{statistics.median(values):7.0f} steps/s (median of {len(values)}, '
                  f'{min(values):.0f}-{max(values):.0f})')
    for name in ('known', 'adapted'):
        result = graph_processes(name, args.realtime_duration, 'realtime')
        if 'error' in result:
            print(f'realtime multi-process {name}: failed: {result["error"]}')
            continue
        steps = result['steps']
        print(f'realtime 1 kHz multi-process {name:8s} over {args.realtime_duration:g} s: '
              f'on time {result["commands_applied"] / steps:6.1%}, late (held) '
              f'{result["commands_late"] / steps:6.1%}, missed (0 V) '
              f'{result["commands_missed"] / steps:6.1%}, rejected '
              f'{result["commands_rejected"]}; command latency p50 '
              f'{result["latency_p50_ms"]:.3f} ms, p99 {result["latency_p99_ms"]:.3f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
