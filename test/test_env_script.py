"""``source tools/env.sh`` by hand: the sourcing shell keeps its options and survives a failure."""

import os
import pathlib
import subprocess
import sys

import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]

# Prints the shell's errexit and nounset state and the status of `source`, then shows that
# the shell goes on after a failing command.
PROBE = """
set +e +u
source "{root}/tools/env.sh"
echo "status=$?"
echo "errexit=$(set -o | awk '$1 == "errexit" {{print $2}}')"
echo "nounset=$(set -o | awk '$1 == "nounset" {{print $2}}')"
false
echo "alive AMENT_PREFIX_PATH=$AMENT_PREFIX_PATH"
"""


def source_env(environment: dict) -> subprocess.CompletedProcess:
    """Source tools/env.sh in a fresh bash with ``environment`` and return what it printed."""
    return subprocess.run(['bash', '-c', PROBE.format(root=ROOT)], env=environment,
                          capture_output=True, text=True, timeout=300)


def report(result: subprocess.CompletedProcess) -> dict:
    """Return the ``key=value`` words the probe printed."""
    words = result.stdout.split()
    return dict(word.split('=', 1) for word in words if '=' in word)


def test_a_failed_setup_returns_1_and_leaves_the_shell_running_with_its_options(tmp_path):
    environment = dict(os.environ, ALQG_VENV=str(tmp_path / 'venv'), ALQG_PYTHON='false',
                       ALQG_ROS2CLI='0')
    result = source_env(environment)
    printed = report(result)
    assert result.returncode == 0, result.stderr
    assert printed['status'] == '1', result.stdout
    assert 'setting up' in result.stderr and 'failed' in result.stderr
    assert printed['errexit'] == 'off' and printed['nounset'] == 'off', result.stdout
    assert 'alive' in result.stdout
    assert not (tmp_path / 'venv' / 'bin' / 'python').exists()


@pytest.mark.skipif(not (pathlib.Path(sys.prefix) / '.alqg-requirements').is_file(),
                    reason='the tests do not run in a venv made by tools/env.sh')
def test_sourcing_a_set_up_venv_again_reinstalls_nothing_and_leaves_the_options():
    environment = dict(os.environ, ALQG_VENV=sys.prefix, ALQG_ROS2CLI='0')
    # Bring the venv up to date first (a no-op right after tools/test), then source env.sh.
    subprocess.run(['bash', str(ROOT / 'tools' / 'setup_venv')], env=environment, check=True,
                   capture_output=True, timeout=300)
    marker = pathlib.Path(sys.prefix) / '.alqg-package'
    installed = pathlib.Path(sys.prefix, 'share', 'ament_index', 'resource_index', 'packages',
                             'alqg_ros')
    before = (marker.stat().st_mtime_ns, installed.stat().st_mtime_ns)
    result = source_env(environment)
    printed = report(result)
    assert printed['status'] == '0', result.stderr
    assert printed['errexit'] == 'off' and printed['nounset'] == 'off', result.stdout
    assert printed['AMENT_PREFIX_PATH'].split(':')[0] == sys.prefix
    assert (marker.stat().st_mtime_ns, installed.stat().st_mtime_ns) == before
