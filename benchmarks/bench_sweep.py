"""
Benchmark: throughput of ``alqg sweep`` on Dask against a bare loop (issue 12).

Run from the repository root as ``python benchmarks/bench_sweep.py`` (``--help`` for options)
after ``source tools/env.sh``. The workload is the paper's ``adapted`` experiment (1 s, 1,000
steps, paper adapter) with the truth drawn within +-50 % of nominal, ``--runs`` runs. Three
configurations alternate ``--repeats`` times in one process, so all see the same machine load:

- ``bare``: a plain Python loop in this process over the same runs (scenario from the sampler,
  :func:`~alqg_ros.core.simulation.run_offline`, :func:`~alqg_ros.core.metrics.compute_metrics`):
  no Dask, no Parquet;
- ``dask-1``: :func:`alqg_ros.sweep.engine.run_sweep` on a LocalCluster with one process worker
  (batch size chosen from the measured cost, batches written to Parquet as they complete);
- ``dask-2``: the same with two process workers.

Runs/s of the sweeps are taken over the computing part (cluster ready to last batch written);
the cluster start (a few seconds, once per study) is printed apart. Printed: the median over
the repeats with the range, the ratios ``dask-2 / dask-1`` (parallel efficiency x 2, target
>= 1.8) and ``dask-1 / bare`` (engine overhead, target >= 0.9), runs/s per core, and the
projected wall time of a 10^5-run study on 16 and 64 cores. ``uptime`` is printed before and
after: the machine is shared, so compare the figures of one run only.
"""

import argparse
import os
import shutil
import statistics
import subprocess
import tempfile
import time


os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def _load() -> str:
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()


def _spec(runs: int, duration: float):
    from alqg_ros.sweep.spec import spec_from_dict
    return spec_from_dict({
        'version': 1, 'kind': 'sweep', 'name': 'bench_adapted', 'base': 'adapted',
        'set': {'duration': duration}, 'random': {'truth.theta': {'relative': 0.5}},
        'samples': runs, 'seed': 12})


def _bare(spec) -> float:
    from alqg_ros.core.metrics import compute_metrics
    from alqg_ros.core.simulation import run_offline
    from alqg_ros.experiments.scenario_file import scenario_from_dict
    from alqg_ros.sweep.sampler import run_inputs
    compute_metrics(run_offline(scenario_from_dict(run_inputs(spec.design, 0).config)))  # warm
    started = time.perf_counter()
    for run_id in range(spec.n_runs):
        compute_metrics(run_offline(scenario_from_dict(run_inputs(spec.design, run_id).config)))
    return spec.n_runs / (time.perf_counter() - started)


def _dask(spec, workers: int, scratch: str) -> tuple:
    from alqg_ros.sweep.engine import run_sweep
    out = os.path.join(scratch, f'dask{workers}')
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    outcome = run_sweep(spec, out, workers=workers, log=lambda text: None)
    total = time.perf_counter() - started
    if not outcome.complete:
        raise RuntimeError(f'the sweep on {workers} workers is incomplete')
    startup = total - outcome.seconds
    return outcome.ran / outcome.seconds, startup, outcome.batch_size


def _summary(values) -> str:
    return f'{statistics.median(values):7.2f}  ({min(values):.2f} .. {max(values):.2f})'


def main() -> None:
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=120, help='runs per configuration')
    parser.add_argument('--duration', type=float, default=1.0, help='simulated s per run')
    parser.add_argument('--repeats', type=int, default=3, help='interleaved repeats')
    args = parser.parse_args()
    spec = _spec(args.runs, args.duration)
    print(f'load before: {_load()}')
    print(f'workload: {spec.n_runs} runs of adapted ({args.duration:g} s, paper adapter, '
          f'truth +-50 %), {args.repeats} interleaved repeats')
    rates = {'bare': [], 'dask-1': [], 'dask-2': []}
    startups = {'dask-1': [], 'dask-2': []}
    batches = {'dask-1': [], 'dask-2': []}
    order = list(rates)
    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as scratch:
        for repeat in range(args.repeats):
            for name in order[repeat % 3:] + order[:repeat % 3]:   # rotate the order
                if name == 'bare':
                    rates[name].append(_bare(spec))
                else:
                    rate, startup, batch = _dask(spec, int(name[-1]), scratch)
                    rates[name].append(rate)
                    startups[name].append(startup)
                    batches[name].append(batch)
                print(f'  repeat {repeat + 1} {name}: {rates[name][-1]:.2f} runs/s', flush=True)
    print(f'load after: {_load()}')
    print('\nruns/s (median over repeats, range):')
    for name, values in rates.items():
        extra = (f'   cluster start {statistics.median(startups[name]):.1f} s, batch size '
                 f'{batches[name][-1]}') if name in startups else ''
        print(f'  {name:7s} {_summary(values)}{extra}')
    pairs = list(zip(rates['bare'], rates['dask-1'], rates['dask-2']))
    speedup = [two / one for _, one, two in pairs]
    overhead = [one / bare for bare, one, _ in pairs]
    print(f'\nparallel: dask-2 / dask-1 = {_summary(speedup)}   (target >= 1.8)')
    print(f'engine:   dask-1 / bare   = {_summary(overhead)}   (target >= 0.90)')
    per_core = statistics.median(rates['dask-1'])
    efficiency = statistics.median(speedup) / 2.0
    print(f'\nruns/s per core (adapted, {args.duration:g} s, dask-1): {per_core:.2f}')
    for cores in (16, 64):
        ideal = 1e5 / (per_core * cores)
        scaled = ideal / min(1.0, efficiency)
        print(f'10^5 runs on {cores} cores: {ideal / 60:.1f} min at this per-core rate, '
              f'{scaled / 60:.1f} min at the measured 2-worker efficiency '
              f'{100 * efficiency:.0f} %')


if __name__ == '__main__':
    main()
