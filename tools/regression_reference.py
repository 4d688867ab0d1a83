"""
Write test/data/paper_metrics.json: the metrics of the paper's five experiments, offline.

The file is the reference of test/test_regression_bands.py. Regenerate it only for a change
that is meant to move the results (say which and why in the commit message):

    .venv/bin/python tools/regression_reference.py
"""

import json
import os
import pathlib
import subprocess
import sys

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from alqg_ros.core.metrics import compute_metrics  # noqa: E402
from alqg_ros.core.simulation import run_offline  # noqa: E402
from alqg_ros.experiments.scenario_file import load_scenario, PAPER_SCENARIOS  # noqa: E402

#: The metrics under regression bands.
METRICS = ('rms_tracking_error', 'overshoot', 'steady_state_error',
           'rms_estimation_error_rates', 'rms_estimation_error_torques',
           'final_parameter_error_k_f', 'final_parameter_error_k_bw_r', 'peak_voltage')


def main() -> int:
    """Run the five experiments and write the reference file."""
    commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    reference = {'generated_by': 'tools/regression_reference.py', 'commit': commit,
                 'metrics': {}}
    for name in PAPER_SCENARIOS:
        metrics = compute_metrics(run_offline(load_scenario(name)))
        reference['metrics'][name] = {key: metrics[key] for key in METRICS}
    path = ROOT / 'test' / 'data' / 'paper_metrics.json'
    path.write_text(json.dumps(reference, indent=2, sort_keys=True) + '\n')
    print(f'wrote {path.relative_to(ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
