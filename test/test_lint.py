"""The code passes ament_flake8 and ament_pep257, as a ROS 2 package's own tests would check."""

import pathlib

from ament_flake8.main import main_with_errors as flake8_main
from ament_pep257.main import main as pep257_main
import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / name) for name in ('alqg_ros', 'test', 'benchmarks', 'tools', 'setup.py')
         if (ROOT / name).exists()]


@pytest.mark.linter
def test_flake8():
    rc, errors = flake8_main(argv=PATHS)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)


@pytest.mark.linter
def test_pep257():
    rc = pep257_main(argv=PATHS)
    assert rc == 0, 'Found docstring style errors (see the output above)'
