"""
Benchmark: per-step cost of the numerical core (controller step and plant step), before/after.

Run from the repository root as ``python benchmarks/bench_core.py`` (``--help`` for options).
The closed loop of :func:`alqg_ros.core.simulation.run_offline` is reproduced and each call is
timed with ``time.perf_counter``:

- ``controller.step`` in four cases: ``adapted`` with the paper's adapter (eq. 1.23: both
  Riccati equations re-solved every step), ``adapted`` with the RLS adapter, ``known`` (fixed
  model: the cached gains) and ``time_varying_adapted`` (paper adapter, sinusoidal truth);
- ``plant.step`` (exact integration over the period, in the ``adapted`` run);
- ``core step``: ``controller.step + plant.step`` of the ``adapted`` run, the figure that the
  ROS graph's per-step budget is compared with (400 us for 2,500 steps/s).

Each variant of the code runs in its own subprocess that imports it: the checkout, and the
committed core of ``--baseline`` (default: the commit before the fast core, extracted with
``git archive`` into a temporary directory). The variants alternate ``--repeats`` times in the
same run, so both see the same machine load. Printed per case: the median over the repeats of
the per-run median and p90 (microseconds per step) with their range over the repeats, and the
ratio baseline / checkout of the medians. The first step of each run (cold Riccati solves) is
left out. The machine is shared and noisy: compare figures of one run, not across runs.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time


ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The last commit before the fast core path (the figures quoted in docs/riccati.md).
DEFAULT_BASELINE = '5937aab'
#: (label, scenario file, adapter kind or None for the file's own).
CASES = (
    ('adapted/paper', 'adapted', None),
    ('adapted/rls', 'adapted', 'rls'),
    ('known/none', 'known', None),
    ('time_varying_adapted/paper', 'time_varying_adapted', None),
)


def _percentile(values, fraction):
    """Return the ``fraction`` quantile of ``values`` (nearest rank, no numpy needed)."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(fraction * (len(ordered) - 1))))]


def _worker(steps):
    """Time the cases with the ``alqg_ros`` first on ``sys.path``; print JSON figures."""
    os.environ['OPENBLAS_NUM_THREADS'] = '1'
    from alqg_ros.cli.compare import with_adapter
    from alqg_ros.core.controller import AdaptiveLqgController
    from alqg_ros.core.plant import Plant
    from alqg_ros.experiments.scenario_file import load_scenario
    figures = {'module': AdaptiveLqgController.__module__,
               'file': sys.modules[AdaptiveLqgController.__module__].__file__}
    clock = time.perf_counter
    for label, name, kind in CASES:
        scenario = load_scenario(str(ROOT / 'config' / f'{name}.yaml'))
        if kind is not None:
            scenario = with_adapter(scenario, kind)
        plant = Plant(scenario.plant)
        controller = AdaptiveLqgController(scenario.controller)
        control_t, plant_t = [], []
        dt = scenario.dt
        for k in range(steps):
            y = plant.measure()
            theta_true = plant.true_params()
            if k == 0:
                controller.reset(y)
            r = scenario.reference.value(k, dt)
            start = clock()
            result = controller.step(y, r, theta_true=theta_true)
            middle = clock()
            plant.step(result.u)
            end = clock()
            control_t.append(middle - start)
            plant_t.append(end - middle)
        control_t, plant_t = control_t[1:], plant_t[1:]
        figures[f'controller.step {label}'] = control_t
        if label == 'adapted/paper':
            figures['plant.step adapted'] = plant_t
            figures['core step adapted/paper'] = [c + p for c, p in zip(control_t, plant_t)]
    summary = {key: value if not isinstance(value, list) else
               [1e6 * _percentile(value, 0.5), 1e6 * _percentile(value, 0.9)]
               for key, value in figures.items()}
    print(json.dumps(summary))


def _run_worker(path, steps):
    """Run the worker with ``path`` first on PYTHONPATH; return its figures."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS='1', PYTHONPATH=str(path))
    out = subprocess.run([sys.executable, str(pathlib.Path(__file__).resolve()), '--worker',
                          '--steps', str(steps)], env=env, cwd=str(path), check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _spread(values):
    """Format the median of ``values`` and their range."""
    ordered = sorted(values)
    return f'{_percentile(ordered, 0.5):7.1f} [{ordered[0]:6.1f}-{ordered[-1]:6.1f}]'


def main(argv=None):
    """Run the variants alternately and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('--steps', type=int, default=1000, help='steps per run (default 1000)')
    parser.add_argument('--repeats', type=int, default=5, help='runs per variant (default 5)')
    parser.add_argument('--baseline', default=DEFAULT_BASELINE,
                        help='git revision to compare with, or "none" (default %(default)s)')
    parser.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args.steps)
        return 0
    variants = {'checkout': ROOT}
    with tempfile.TemporaryDirectory(prefix='bench_core_') as tmp:
        if args.baseline != 'none':
            base = pathlib.Path(tmp) / 'baseline'
            base.mkdir()
            try:
                archive = subprocess.run(['git', 'archive', args.baseline, 'alqg_ros'],
                                         cwd=ROOT, check=True, capture_output=True).stdout
            except (OSError, subprocess.CalledProcessError) as error:
                print(f'cannot extract the baseline {args.baseline!r} ({error}); '
                      'pass --baseline REV or --baseline none', file=sys.stderr)
                return 2
            subprocess.run(['tar', '-x', '-C', str(base)], input=archive, check=True)
            variants[f'baseline {args.baseline}'] = base
        results = {name: [] for name in variants}
        for _ in range(args.repeats):
            for name, path in variants.items():
                results[name].append(_run_worker(path, args.steps))
    for name, runs in results.items():
        print(f'{name}: imports {runs[0]["file"]}')
    print(f'{args.steps} steps per run, {args.repeats} runs per variant, alternating; '
          'us per step: median of the runs [range]')
    keys = [key for key in results['checkout'][0] if key not in ('module', 'file')]
    header = f'{"case":44s} {"variant":18s} {"p50":>22s} {"p90":>22s}'
    print(header)
    for key in keys:
        medians = {}
        for name, runs in results.items():
            p50 = [run[key][0] for run in runs]
            p90 = [run[key][1] for run in runs]
            medians[name] = _percentile(p50, 0.5)
            print(f'{key:44s} {name:18s} {_spread(p50):>22s} {_spread(p90):>22s}')
        if len(medians) == 2:
            base = [value for name, value in medians.items() if name != 'checkout'][0]
            print(f'{"":44s} {"ratio baseline/new":18s} {base / medians["checkout"]:7.2f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
