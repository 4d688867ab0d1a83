"""
Benchmark: per-step cost of each adapter and of the whole controller step (adapter + gains).

Run from the repository root as ``python benchmarks/bench_adapters.py`` (``--help`` for
options). For each adapter kind (none, paper, rls, noise_aware, supervised, joint_ekf,
oracle) and each experiment (the paper's
``adapted`` start with constant truth, and ``time_varying``, where every step changes the
model), the closed loop of :func:`alqg_ros.core.simulation.run_offline` is reproduced and
timed with ``time.perf_counter``:

- ``adapter``: the adapter's ``update`` alone;
- ``step``: one ``AdaptiveLqgController.step`` (adapter, ``A(theta)``, warm LQR and Kalman
  Riccati solves when theta changed, discretised observer, feedforward, command);
- with ``--integral``, the same with integral action on (6x6 augmented LQR);
- first, each adapter's ``update`` alone on one fixed input, best of 5 repeats (the least
  disturbed figure on a shared machine).

Printed: mean / p50 / p99 microseconds per step; the 1 ms control period is the budget. The
machine is shared and noisy: compare figures of one run, not across runs.
"""

import argparse
import dataclasses
import os
import pathlib
import sys
import time
import timeit


os.environ['OPENBLAS_NUM_THREADS'] = '1'
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from alqg_ros.cli.compare import with_adapter  # noqa: E402 (after OPENBLAS_NUM_THREADS)
from alqg_ros.core.adapters import AdapterConfig, AdapterInput, make_adapter  # noqa: E402
from alqg_ros.core.controller import AdaptiveLqgController  # noqa: E402
from alqg_ros.core.plant import Plant  # noqa: E402
from alqg_ros.experiments.scenario_file import load_scenario  # noqa: E402
import numpy as np  # noqa: E402


def _time_run(scenario, steps):
    """Return per-step times (s) of the adapter update and of the whole controller step."""
    plant = Plant(scenario.plant)
    controller = AdaptiveLqgController(scenario.controller)
    adapter = controller.adapter
    update = adapter.update
    adapter_times = []

    def timed_update(data):
        start = time.perf_counter()
        out = update(data)
        adapter_times.append(time.perf_counter() - start)
        return out

    adapter.update = timed_update
    step_times = []
    for k in range(steps):
        y = plant.measure()
        theta_true = plant.true_params()
        if k == 0:
            controller.reset(y)
        r = scenario.reference.value(k, scenario.dt)
        start = time.perf_counter()
        result = controller.step(y, r, theta_true=theta_true)
        step_times.append(time.perf_counter() - start)
        plant.step(result.u)
    # the first step includes cold Riccati solves: report it apart
    return np.array(adapter_times[1:]), np.array(step_times[1:]), step_times[0]


def _isolated(kind, repeats=5, number=5000):
    """Return the best-of-``repeats`` mean time (s) of one ``update`` on a fixed input."""
    data = AdapterInput(k=5, dt=1e-3, theta=np.array([0.06, 60.0, 60.0]), x_hat=np.zeros(4),
                        y=np.array([2.0, 1.9, 0.11, 0.1]), u_prev=np.array([13.0, 12.0]),
                        y_prev=np.array([1.99, 1.89, 0.1, 0.1]),
                        theta_true=np.array([0.0522, 62.8, 62.8]))
    adapter = make_adapter(AdapterConfig(kind=kind))
    times = timeit.repeat(lambda: adapter.update(data), number=number, repeat=repeats)
    return min(times) / number


def _figures(times):
    micro = 1e6 * times
    return f'{micro.mean():8.1f} {np.percentile(micro, 50):8.1f} {np.percentile(micro, 99):8.1f}'


def main(argv=None):
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('--steps', type=int, default=1000, help='steps per run (default 1000)')
    parser.add_argument('--adapters',
                        default='none,paper,rls,noise_aware,supervised,joint_ekf,oracle')
    parser.add_argument('--experiments', default='adapted,time_varying')
    parser.add_argument('--integral', action='store_true', help='also with integral action')
    args = parser.parse_args(argv)
    print('isolated update, best of 5 x 5000 calls: ' + ', '.join(
        f'{kind} {1e6 * _isolated(kind):.1f} us' for kind in args.adapters.split(',')))
    print(f'{"experiment":14s} {"adapter":11s} {"integral":8s} | adapter us: mean      p50'
          f'      p99 | step us: mean      p50      p99 | first step ms')
    for name in args.experiments.split(','):
        base = load_scenario(name)
        variants = [False, True] if args.integral else [False]
        for integral in variants:
            for kind in args.adapters.split(','):
                scenario = with_adapter(base, kind)
                if integral:
                    scenario = dataclasses.replace(scenario, controller=dataclasses.replace(
                        scenario.controller, integral_action=True))
                adapter_t, step_t, first = _time_run(scenario, args.steps)
                print(f'{name:14s} {kind:11s} {str(integral):8s} | {_figures(adapter_t)} | '
                      f'{_figures(step_t)} | {1e3 * first:8.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
