r"""
What a measurement waits for: the per-step design against the design beside the control law.

Runs the ``adapted`` controller against the core plant at a paced 1 kHz (the loop sleeps to the
next millisecond, as a realtime timer would) and times the controller call that turns a
measurement into a command, interleaved in one run:

- ``per-step``: :class:`AdaptiveLqgController` (adapter, two Riccati solves, discretisation and
  the control law in the call, what the realtime callback did before);
- ``worker, switch 5 ms``: :class:`RealtimeController` with the interpreter's default switch
  interval (a call that arrives during a design may wait for the GIL);
- ``worker, switch 0.1 ms``: the same with :func:`bound_gil_wait` (what the controller node
  sets in realtime mode).

Prints p50 / p99 / max of the call, the design time of the worker, and how many designs the
worker finished per step (a worker that keeps pace finishes one per step).

Run::

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_realtime_design.py \\
        [--steps 3000] [--rounds 3]

"""

import argparse
import dataclasses
import os
from pathlib import Path
import sys
import time
from typing import Dict, List, Optional


ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from alqg_ros.core.controller import AdaptiveLqgController  # noqa: E402
from alqg_ros.core.plant import Plant  # noqa: E402
from alqg_ros.core.realtime_controller import RealtimeController  # noqa: E402
from alqg_ros.experiments.scenario_file import load_scenario  # noqa: E402
import numpy as np  # noqa: E402


def paced_calls(kind: str, steps: int) -> Dict[str, float]:
    """Return percentiles (us) of the measurement -> command call over ``steps`` paced steps."""
    scenario = dataclasses.replace(load_scenario('adapted'), duration=steps * 1e-3)
    interval = sys.getswitchinterval()
    if kind == 'per-step':
        controller = AdaptiveLqgController(scenario.controller)
    else:
        controller = RealtimeController(scenario.controller)
        if kind.endswith('0.1 ms'):
            sys.setswitchinterval(1e-4)
    plant = Plant(scenario.plant)
    calls = np.empty(steps)
    period = scenario.dt
    try:
        start = time.perf_counter()
        for k in range(steps):
            deadline = start + k * period
            while time.perf_counter() < deadline:
                time.sleep(max(0.0, deadline - time.perf_counter() - 2e-4))
            y = plant.measure()
            r = scenario.reference.value(k, period)
            t0 = time.perf_counter()
            step = controller.step(y, r)
            calls[k] = time.perf_counter() - t0
            plant.step(step.u)
        designs = getattr(controller, 'designs', steps)
    finally:
        if isinstance(controller, RealtimeController):
            controller.close()
        sys.setswitchinterval(interval)
    us = calls * 1e6
    return {'p50': float(np.percentile(us, 50)), 'p99': float(np.percentile(us, 99)),
            'max': float(us.max()), 'designs_per_step': designs / steps}


def design_time(samples: int = 500) -> Dict[str, float]:
    """Return percentiles (us) of one warm design of the adapted controller."""
    scenario = load_scenario('adapted')
    controller = AdaptiveLqgController(scenario.controller)
    path = controller.design_path
    path.reset()
    times = np.empty(samples)
    rng = np.random.default_rng(0)
    for i in range(samples):
        theta = controller.config.theta0 * (1.0 + 0.01 * rng.standard_normal(3))
        t0 = time.perf_counter()
        path.designer.design(np.abs(theta), i)
        times[i] = time.perf_counter() - t0
    us = times * 1e6
    return {'p50': float(np.percentile(us, 50)), 'p99': float(np.percentile(us, 99))}


def main(argv: Optional[List[str]] = None) -> int:
    """Run the comparison and print it."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=3000, help='paced steps per run')
    parser.add_argument('--rounds', type=int, default=3, help='interleaved rounds')
    args = parser.parse_args(argv)
    print(f'load average {os.getloadavg()[0]:.2f} at start, {os.cpu_count()} cores')
    kinds = ('per-step', 'worker, switch 5 ms', 'worker, switch 0.1 ms')
    results: Dict[str, List[Dict[str, float]]] = {kind: [] for kind in kinds}
    for _ in range(args.rounds):
        for kind in kinds:
            results[kind].append(paced_calls(kind, args.steps))
    design = design_time()
    print(f'one warm design (adapter excluded): p50 {design["p50"]:.0f} us, '
          f'p99 {design["p99"]:.0f} us')
    print('measurement -> command call, median over rounds (us):')
    for kind in kinds:
        runs = results[kind]
        med = {key: float(np.median([r[key] for r in runs])) for key in runs[0]}
        print(f'  {kind:24s} p50 {med["p50"]:6.1f}  p99 {med["p99"]:7.1f}  max '
              f'{med["max"]:8.1f}  designs/step {med["designs_per_step"]:.3f}')
    print(f'load average {os.getloadavg()[0]:.2f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
