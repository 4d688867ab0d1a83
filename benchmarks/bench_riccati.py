"""
Benchmark: per-step update of the LQR and Kalman gains, warm Newton-Kleinman vs cold scipy.

Run from the repository root as ``python benchmarks/bench_riccati.py`` (``--help`` for
options). Along a realistic sequence of models (the paper's adapted start
``[0.1, 2 pi, 2 pi]`` ramping to the true ``[0.0522, 20 pi, 20 pi]`` over 1000 steps, then the
2 Hz sinusoidal variation of section 2.4, ``theta = theta_true (1 + sin(2 pi 2 t))``, over
1 s at dt = 1 ms; and, for information, the ramp with a 0.2 % random jitter per step), every
step computes both gains

- warm: ``WarmCareSolver.solve`` for the LQR (eqs. 1.15, 1.17-1.18) and for the filter
  through duality (eqs. 1.20-1.22, ``F = V = C = I``), then ``K = R^-1 B^T X`` and
  ``G = P C^T W^-1``;
- cold: two ``scipy.linalg.solve_continuous_are`` calls (default balancing; on the
  ``ValueError`` it raises at some models, again with ``balanced=False``, counted), then the
  same two gain formulas;
- for information, two cold verified ``solve_care`` calls (scipy plus verification and the
  fallback chain): what the first step and every fallback cost.

Warm and cold passes over the whole sequence alternate ``--repeats`` times in the same run,
so both see the same machine load. Printed: mean / p50 / p99 microseconds per step, the
speed-up (target >= 10x) and the largest relative difference (Frobenius norm) of K and G
between the two (target <= 1e-8). The exit code is 0 unless ``--check`` is given and a
target is missed.
"""

import argparse
import collections
import math
import os
import pathlib
import platform
import sys
import time


os.environ['OPENBLAS_NUM_THREADS'] = '1'
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from alqg_ros.core.model import system_matrices  # noqa: E402 (after OPENBLAS_NUM_THREADS)
from alqg_ros.core.riccati import solve_care, WarmCareSolver  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg  # noqa: E402

Q_LQR = np.diag([50.0, 50.0, 1.0, 1.0])      # eq. 1.17
R_LQR = np.diag([1e-4, 1e-3])                # eq. 1.18
W_KF = np.diag([2e-4, 2e-4, 1e-4, 1e-4])     # eq. 1.22
F = V = C = np.eye(4)                        # eqs. 1.10, 1.21
SPEEDUP_TARGET = 10.0
DIFFERENCE_TARGET = 1e-8
#: Sequences the targets apply to (``noisy`` is printed for information).
TARGET_SEQUENCES = ('ramp', 'sine')


def model_sequence(steps: int, dt: float = 1e-3) -> dict:
    """
    Build the benchmark's sequences of ``theta``.

    Parameters
    ----------
    steps : int
        Steps of each sequence.
    dt : float
        Control period in s (the paper's 1 ms).

    Returns
    -------
    dict
        ``{'ramp': [...], 'sine': [...], 'noisy': [...]}`` lists of ``theta`` arrays;
        ``noisy`` is the ramp with a seeded 0.2 % random jitter per step, like an adapter
        driven by sensor noise (the warm solver's extrapolation then stops paying).

    """
    start = np.array([0.1, 2.0 * math.pi, 2.0 * math.pi])
    true = np.array([0.0522, 20.0 * math.pi, 20.0 * math.pi])
    ramp = [start + (true - start) * k / max(steps - 1, 1) for k in range(steps)]
    sine = [true * (1.0 + math.sin(2.0 * math.pi * 2.0 * k * dt)) for k in range(steps)]
    rng = np.random.default_rng(20130527)
    noisy = [theta * (1.0 + 2e-3 * rng.standard_normal(3)) for theta in ramp]
    return {'ramp': ramp, 'sine': sine, 'noisy': noisy}


def cold_care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
              failures: list) -> np.ndarray:
    """
    Solve a CARE cold with scipy, retrying unbalanced when balancing fails.

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        The equation's matrices.
    failures : list
        Appended to when the balanced call raises.

    Returns
    -------
    numpy.ndarray
        The solution.

    """
    try:
        return scipy.linalg.solve_continuous_are(a, b, q, r)
    except (ValueError, np.linalg.LinAlgError):
        failures.append(1)
        return scipy.linalg.solve_continuous_are(a, b, q, r, balanced=False)


def warm_pass(models: list) -> tuple:
    """
    Update both gains along ``models`` with two fresh warm solvers.

    Parameters
    ----------
    models : list of (A, B)
        The models of the steps.

    Returns
    -------
    tuple
        ``(times in s, gains [(K, G)], iteration counts, fallbacks)``.

    """
    lqr = WarmCareSolver(Q_LQR, R_LQR)
    kalman = WarmCareSolver(F @ V @ F.T, W_KF)
    w_inv = np.linalg.inv(W_KF)
    r_inv = np.linalg.inv(R_LQR)
    times, gains, iterations = [], [], collections.Counter()
    fallbacks = 0
    clock = time.perf_counter
    for a, b in models:
        t0 = clock()
        sol_x = lqr.solve(a, b)
        sol_p = kalman.solve(a.T, C.T)
        k_gain = r_inv @ b.T @ sol_x.X
        g_gain = sol_p.X @ C.T @ w_inv
        times.append(clock() - t0)
        gains.append((k_gain, g_gain))
        iterations[(sol_x.iterations, sol_p.iterations)] += 1
        fallbacks += int(sol_x.fallback) + int(sol_p.fallback)
    return times, gains, iterations, fallbacks


def cold_pass(models: list) -> tuple:
    """
    Update both gains along ``models`` with two cold scipy solves per step.

    Parameters
    ----------
    models : list of (A, B)
        The models of the steps.

    Returns
    -------
    tuple
        ``(times in s, gains [(K, G)], balanced failures)``.

    """
    w_inv = np.linalg.inv(W_KF)
    r_inv = np.linalg.inv(R_LQR)
    fvf = F @ V @ F.T
    times, gains, failures = [], [], []
    clock = time.perf_counter
    for a, b in models:
        t0 = clock()
        x = cold_care(a, b, Q_LQR, R_LQR, failures)
        p = cold_care(a.T, C.T, fvf, W_KF, failures)
        k_gain = r_inv @ b.T @ x
        g_gain = p @ C.T @ w_inv
        times.append(clock() - t0)
        gains.append((k_gain, g_gain))
    return times, gains, len(failures)


def verified_cold_pass(models: list) -> tuple:
    """
    Update both gains along ``models`` with two cold verified :func:`solve_care` calls.

    Parameters
    ----------
    models : list of (A, B)
        The models of the steps.

    Returns
    -------
    tuple
        ``(times in s, fallbacks)``.

    """
    w_inv = np.linalg.inv(W_KF)
    r_inv = np.linalg.inv(R_LQR)
    fvf = F @ V @ F.T
    times = []
    fallbacks = 0
    clock = time.perf_counter
    for a, b in models:
        t0 = clock()
        sol_x = solve_care(a, b, Q_LQR, R_LQR)
        sol_p = solve_care(a.T, C.T, fvf, W_KF)
        r_inv @ b.T @ sol_x.X
        sol_p.X @ C.T @ w_inv
        times.append(clock() - t0)
        fallbacks += int(sol_x.fallback) + int(sol_p.fallback)
    return times, fallbacks


def _stats(times_s: list) -> tuple:
    """Return (mean, p50, p99) in microseconds."""
    us = np.asarray(times_s) * 1e6
    return float(us.mean()), float(np.percentile(us, 50)), float(np.percentile(us, 99))


def _cpu_name() -> str:
    """Return the CPU model from /proc/cpuinfo when available."""
    try:
        with open('/proc/cpuinfo', encoding='ascii', errors='replace') as cpuinfo:
            for line in cpuinfo:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def main(argv: list = None) -> int:
    """
    Run the benchmark and print its figures.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 with ``--check`` when the speed-up or the gain difference misses its target.

    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--steps', type=int, default=1000, help='steps per sequence')
    parser.add_argument('--repeats', type=int, default=2,
                        help='alternating warm/cold passes over the sequences')
    parser.add_argument('--check', action='store_true',
                        help='exit 1 when a target (>= 10x, <= 1e-8) is missed')
    args = parser.parse_args(argv)
    if args.steps < 3 or args.repeats < 1:
        parser.error('--steps must be >= 3 and --repeats >= 1')

    print(f'machine: {_cpu_name()}, {os.cpu_count()} logical CPUs, {platform.system()} '
          f'{platform.release()}; Python {platform.python_version()}, numpy {np.__version__}, '
          f'scipy {scipy.__version__}; OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}')
    sequences = model_sequence(args.steps)
    worst_ratio = math.inf
    worst_diff = 0.0
    for name, thetas in sequences.items():
        models = [system_matrices(theta) for theta in thetas]
        warm_times, cold_times, verified_times = [], [], []
        verified_fallbacks = 0
        diff_k = diff_g = 0.0
        iterations = collections.Counter()
        fallbacks = failures = 0
        for _ in range(args.repeats):
            w_t, w_gains, its, fb = warm_pass(models)
            c_t, c_gains, fails = cold_pass(models)
            v_t, v_fb = verified_cold_pass(models)
            verified_times += v_t
            verified_fallbacks += v_fb
            warm_times += w_t
            cold_times += c_t
            iterations += its
            fallbacks += fb
            failures += fails
            for (k_w, g_w), (k_c, g_c) in zip(w_gains, c_gains):
                diff_k = max(diff_k, float(np.linalg.norm(k_w - k_c) / np.linalg.norm(k_c)))
                diff_g = max(diff_g, float(np.linalg.norm(g_w - g_c) / np.linalg.norm(g_c)))
        w_mean, w_p50, w_p99 = _stats(warm_times)
        c_mean, c_p50, c_p99 = _stats(cold_times)
        ratio = c_mean / w_mean
        if name in TARGET_SEQUENCES:
            worst_ratio = min(worst_ratio, ratio)
            worst_diff = max(worst_diff, diff_k, diff_g)
        print(f'\n[{name}] {len(models)} steps x {args.repeats} passes, both gains per step')
        print(f'  warm Newton-Kleinman : mean {w_mean:8.1f} us  p50 {w_p50:8.1f} us  '
              f'p99 {w_p99:8.1f} us')
        print(f'  cold scipy x2        : mean {c_mean:8.1f} us  p50 {c_p50:8.1f} us  '
              f'p99 {c_p99:8.1f} us')
        v_mean, v_p50, v_p99 = _stats(verified_times)
        print(f'  cold solve_care x2   : mean {v_mean:8.1f} us  p50 {v_p50:8.1f} us  '
              f'p99 {v_p99:8.1f} us  (verified chain, {verified_fallbacks} fallbacks)')
        print(f'  speed-up             : {ratio:.1f}x (mean), {c_p50 / w_p50:.1f}x (p50)')
        print(f'  max rel. difference  : K {diff_k:.2e}, G {diff_g:.2e}')
        common = ', '.join(f'{k}: {v}' for k, v in iterations.most_common(4))
        print(f'  Newton iterations (LQR, Kalman): {common}')
        print(f'  warm fallbacks: {fallbacks}; scipy balanced failures (retried unbalanced): '
              f'{failures}')
    ok = worst_ratio >= SPEEDUP_TARGET and worst_diff <= DIFFERENCE_TARGET
    print(f'\n{" and ".join(TARGET_SEQUENCES)}: worst speed-up {worst_ratio:.1f}x (target >= '
          f'{SPEEDUP_TARGET:g}x), worst gain '
          f'difference {worst_diff:.2e} (target <= {DIFFERENCE_TARGET:g}): '
          f'{"met" if ok else "MISSED"}')
    return 0 if ok or not args.check else 1


if __name__ == '__main__':
    sys.exit(main())
