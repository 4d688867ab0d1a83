r"""
What the garbage collector costs a realtime loop, and what ``gc.freeze`` after start-up saves.

1. Builds plant, controller and reference (``adapted``, realtime) in this process and times a
   full collection (``gc.collect()``) and a young one (``gc.collect(1)``), then the same after
   :func:`alqg_ros.ros.node_common.freeze_startup_objects`.
2. With ``--rounds N``: runs the in-process realtime graph at 1 kHz (``--duration`` s) with the
   plant's ``freeze_gc`` true and false, interleaved, and prints the share of periods on time
   and the collections during the run (count and longest, per generation).

Run::

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=$PWD/.venv PYTHONPATH=$PWD \\
        .venv/bin/python benchmarks/bench_gc_freeze.py [--rounds 2] [--duration 10]

"""

import argparse
import gc
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Dict, List, Optional, Tuple


ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def collection_times(repeats: int = 3) -> Dict[str, List[float]]:
    """Return full and young collection times (ms) with the three nodes built, then frozen."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from alqg_ros.experiments.scenario_file import load_scenario
    from alqg_ros.ros.controller_node import ControllerNode
    from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
    from alqg_ros.ros.node_common import freeze_startup_objects
    from alqg_ros.ros.parameters import scenario_parameters
    from alqg_ros.ros.plant_node import PlantNode
    from alqg_ros.ros.reference_node import ReferenceNode

    values = scenario_parameters(load_scenario('adapted'))
    values['plant']['mode'] = values['controller']['mode'] = 'realtime'
    domain = reserve_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    nodes = []

    def timed(generation: int) -> float:
        start = time.perf_counter()
        gc.collect(generation)
        return (time.perf_counter() - start) * 1e3

    try:
        for factory, key in ((ReferenceNode, 'reference'), (ControllerNode, 'controller'),
                             (PlantNode, 'plant')):
            nodes.append(factory(context=context, parameter_overrides=[
                Parameter(k, value=v) for k, v in values[key].items()]))
        out = {'tracked objects': [float(len(gc.get_objects()))],
               'full': [timed(2) for _ in range(repeats)],
               'young': [timed(1) for _ in range(repeats)]}
        out['frozen objects'] = [float(freeze_startup_objects())]
        out['full, frozen'] = [timed(2) for _ in range(repeats)]
        out['young, frozen'] = [timed(1) for _ in range(repeats)]
        gc.unfreeze()
        return out
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
        release_domain_id(domain)


def realtime_run(duration: float, freeze: bool) -> Tuple[float, Dict[int, Tuple[int, float]]]:
    """Run the in-process realtime graph; return on time and the collections during the run."""
    sys.path.insert(0, str(ROOT / 'benchmarks'))
    import bench_graph
    import alqg_ros.ros.plant_node as plant_node

    collections: List[Tuple[int, float]] = []
    state = {'running': False, 'start': 0.0}

    def watch(phase: str, info: Dict[str, int]) -> None:
        if phase == 'start':
            state['start'] = time.perf_counter()
        elif state['running']:
            collections.append((info['generation'], time.perf_counter() - state['start']))

    start_clock = plant_node.PlantNode._start_realtime_clock

    def started(node, *args):
        start_clock(node, *args)
        collections.clear()
        state['running'] = True

    plant_node.PlantNode._start_realtime_clock = started
    gc.callbacks.append(watch)
    try:
        result = bench_graph.graph_in_process('adapted', duration, 'events', mode='realtime',
                                              plant_extra={'freeze_gc': freeze})
    finally:
        gc.callbacks.remove(watch)
        plant_node.PlantNode._start_realtime_clock = start_clock
        gc.unfreeze()
    summary: Dict[int, Tuple[int, float]] = {}
    for generation, seconds in collections:
        count, longest = summary.get(generation, (0, 0.0))
        summary[generation] = (count + 1, max(longest, seconds * 1e3))
    return result['commands_applied'] / result['steps'], summary


def main(argv: Optional[List[str]] = None) -> int:
    """Print the collection times, then the interleaved realtime runs."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=0,
                        help='interleaved realtime runs of each setting (default 0: none)')
    parser.add_argument('--duration', type=float, default=10.0,
                        help='s of each 1 kHz realtime run (default 10)')
    parser.add_argument('--child', default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:  # one realtime run in a fresh process
        on_time, summary = realtime_run(args.duration, args.child == 'true')
        print(f'RESULT {on_time!r} {summary!r}', flush=True)
        return 0
    print(f'load average {os.getloadavg()[0]:.2f} at start')
    for label, values in collection_times().items():
        unit = '' if 'objects' in label else ' ms'
        text = ', '.join(f'{v:.3f}' if v < 1000 else f'{v:.0f}' for v in values)
        print(f'  {label:16s} {text}{unit}')
    for round_index in range(args.rounds):
        for freeze in ((True, False) if round_index % 2 == 0 else (False, True)):
            child = subprocess.run([sys.executable, __file__, '--child', str(freeze).lower(),
                                    '--duration', str(args.duration)],
                                   capture_output=True, text=True)
            lines = [line for line in child.stdout.splitlines() if line.startswith('RESULT')]
            if not lines:
                print(f'  freeze_gc {freeze}: failed: {child.stderr[-300:]}')
                continue
            on_time, summary = lines[0].split(' ', 2)[1:]
            print(f'  freeze_gc {str(freeze).lower():5s}: on time {float(on_time):.3%}, '
                  f'collections during the run (generation: count, longest ms) {summary}',
                  flush=True)
    print(f'load average {os.getloadavg()[0]:.2f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
