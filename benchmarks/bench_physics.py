r"""
Speed of the MuJoCo plant: the cost of one 1 ms control period, and the lockstep graph on it.

Prints, measured in one run (the machine is shared: compare the ratios of one run, and state
``uptime`` with any figure):

1. the cost of one ``plant.step`` (a 1 ms period: ``substeps`` MuJoCo steps, the motor
   integration and the slip bookkeeping) on the MuJoCo plant and on the model plant, p50 and
   p99 over a closed-loop run's commands replayed open loop (the same trajectory, the
   plants are deterministic), the two plants interleaved step by step;
2. lockstep steps/s of the multi-process graph (plant, controller, reference each in its own
   process, :func:`bench_graph.graph_processes`) on ``physics_known`` (MuJoCo) and ``known``
   (model plant), interleaved over ``--repeats`` runs: median (min-max). Target (issue 10):
   >= 500 steps/s with the MuJoCo plant.

Run::

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=$PWD/.venv PYTHONPATH=$PWD \\
        .venv/bin/python benchmarks/bench_physics.py [--repeats 3] [--duration 2.0]

"""

import argparse
import dataclasses
import os
from pathlib import Path
import statistics
import sys
import time
from typing import List, Optional


ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / 'benchmarks'):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from alqg_ros.core.plant_kinds import make_plant  # noqa: E402
from alqg_ros.core.simulation import run_offline  # noqa: E402
from alqg_ros.experiments.scenario_file import load_scenario  # noqa: E402
import numpy as np  # noqa: E402


def step_costs(name: str, duration: float) -> dict:
    """Return per-period costs (s) of the scenario's plant and of the model plant."""
    scenario = dataclasses.replace(load_scenario(name), duration=duration)
    commands = run_offline(scenario).u
    physics = make_plant(scenario.plant)
    model = make_plant(dataclasses.replace(scenario.plant, kind='model', options=()))
    costs = {'physics': [], 'model': []}
    for u in commands:
        for key, plant in (('physics', physics), ('model', model)):
            start = time.perf_counter()
            plant.step(u)
            costs[key].append(time.perf_counter() - start)
    return {key: np.asarray(values) for key, values in costs.items()}


def _median_range(values: List[float]) -> str:
    return f'{statistics.median(values):,.0f} ({min(values):,.0f}-{max(values):,.0f})'


def main(argv: Optional[List[str]] = None) -> int:
    """Print the figures (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=2.0,
                        help='simulated s of each graph run (default 2)')
    parser.add_argument('--repeats', type=int, default=3, help='interleaved graph runs')
    parser.add_argument('--skip-graph', action='store_true', help='only the step cost')
    args = parser.parse_args(argv)
    print(f'load: {os.getloadavg()}')
    costs = step_costs('physics_adapted', 3.0)
    for key, values in costs.items():
        print(f'plant.step per 1 ms period, {key:7s}: p50 {np.percentile(values, 50) * 1e6:7.1f} '
              f'us, p99 {np.percentile(values, 99) * 1e6:7.1f} us, mean '
              f'{values.mean() * 1e6:7.1f} us ({values.size} periods)')
    ratio = np.percentile(costs['physics'], 50) / np.percentile(costs['model'], 50)
    print(f'MuJoCo / model plant p50 ratio: {ratio:.1f}')
    if args.skip_graph:
        return 0
    from bench_graph import graph_processes
    rates = {'physics_known': [], 'known': []}
    for _ in range(args.repeats):
        for name in rates:
            result = graph_processes(name, args.duration, 'lockstep')
            if 'error' in result:
                print(f'{name}: failed: {result["error"]}')
                return 1
            rates[name].append(float(result['steps_per_s']))
    for name, values in rates.items():
        print(f'lockstep multi-process {name:14s}: {_median_range(values)} steps/s '
              f'(median (min-max) of {len(values)})')
    print(f'load: {os.getloadavg()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
