"""
Benchmark: cost of the plant's latency statistics against the former growing list.

Run from the repository root as ``python benchmarks/bench_latency_stats.py``. For runs of
``--sizes`` steps, it fills a :class:`alqg_ros.core.log_histogram.LogHistogram` and a Python
list with the same latencies, then times, interleaved in one run, one ``add`` and one
``summary()`` (p50 and p99, what the plant computes every ``diagnostics_period`` steps) against
``list.append`` and ``np.percentile`` over the whole list (the former plant node). Printed:
microseconds per call (best of ``--repeats``), the memory of each, and the largest relative
difference between the histogram's and numpy's percentiles. The machine is shared: compare
figures of one run.
"""

import argparse
import os
import pathlib
import sys
import time


os.environ['OPENBLAS_NUM_THREADS'] = '1'
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from alqg_ros.core.log_histogram import LogHistogram  # noqa: E402 (after OPENBLAS_NUM_THREADS)
import numpy as np  # noqa: E402


def _best(function, repeats: int, number: int) -> float:
    """Return the best time of one call in us over ``repeats`` rounds of ``number`` calls."""
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        best = min(best, (time.perf_counter() - start) / number)
    return best * 1e6


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[1000, 100000, 1000000])
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f'load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}')
    print('| entries | hist add | hist summary | list append | np.percentile x2 | '
          'hist bytes | list bytes | max rel diff p50/p99 |')
    print('| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |')
    for size in args.sizes:
        values = rng.lognormal(np.log(4e-4), 0.8, size)
        histogram = LogHistogram()
        latencies = []
        for value in values:
            histogram.add(value)
            latencies.append(float(value))
        exact = np.percentile(np.asarray(latencies), [50, 99], method='inverted_cdf')
        result = histogram.summary()
        diff = max(abs(result['p50'] / exact[0] - 1), abs(result['p99'] / exact[1] - 1))
        list_bytes = sys.getsizeof(latencies) + 24 * len(latencies)   # list + float objects
        number = max(1, 200000 // size)
        percentile = _best(lambda: (np.percentile(np.asarray(latencies), 50),
                                    np.percentile(np.asarray(latencies), 99)),
                           args.repeats, number)
        summary = _best(histogram.summary, args.repeats, 200)
        sample = float(values[0])
        add = _best(lambda: histogram.add(sample), args.repeats, 2000)
        append = _best(lambda: latencies.append(sample), args.repeats, 2000)
        print(f'| {size:,} | {add:.2f} us | {summary:.1f} us | {append:.2f} us | '
              f'{percentile:,.0f} us | {histogram.nbytes:,} | {list_bytes:,} | {diff:.2e} |')


if __name__ == '__main__':
    main()
