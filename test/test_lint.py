"""The code passes ament_flake8 and ament_pep257, as a ROS 2 package's own tests would check."""

import pathlib
import subprocess
import sys

from ament_pep257.main import main as pep257_main
import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / name) for name in ('alqg_ros', 'test', 'benchmarks', 'tools', 'setup.py')
         if (ROOT / name).exists()]


@pytest.mark.linter
def test_flake8():
    # In a fresh interpreter: flake8 forks its checker processes, and a fork of this test
    # process, whose earlier rclpy tests leave Fast DDS threads behind, can deadlock on a lock
    # held by one of them (seen twice: the suite hung in test_flake8).
    script = 'import sys; from ament_flake8.main import main; sys.exit(main(sys.argv[1:]))'
    result = subprocess.run([sys.executable, '-c', script, *PATHS], cwd=ROOT,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, 'code style errors / warnings:\n' + result.stdout[-20000:]


@pytest.mark.linter
def test_pep257():
    rc = pep257_main(argv=PATHS)
    assert rc == 0, 'Found docstring style errors (see the output above)'
