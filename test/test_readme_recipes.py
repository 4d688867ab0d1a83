"""
The README's ``ros2 run`` recipes, run as written with the real ``ros2`` command line.

Each recipe is the bash block after a ``<!-- recipe: NAME`` marker in README.md. It runs in
``bash`` with job control on (``set -m``, as in a terminal, so ``kill %1`` reaches the node
under ``ros2 run``) and ``set -e``, on a private domain id; whatever it leaves running is
ended by process id afterwards. Skipped without ``ros2`` or outside this checkout's ``.venv``.
"""

import contextlib
import os
import pathlib
import signal
import subprocess
import sys

from alqg_ros.bag.reader import read_run_record
import pytest
from ros2cli_helpers import ros2_cli


ROOT = pathlib.Path(__file__).resolve().parents[1]


def readme_recipe(name: str) -> str:
    """Return the bash block that follows the marker ``<!-- recipe: NAME`` in README.md."""
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    start = text.index(f'<!-- recipe: {name} ')
    body = text.index('```bash\n', start) + len('```bash\n')
    return text[body:text.index('```', body)]


def _session_members(session: int) -> list:
    """Return the ids of the processes of ``session`` (from /proc)."""
    members = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stat:
                fields = stat.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session:
            members.append(int(entry))
    return members


def run_recipe(script: str, cwd: pathlib.Path, env: dict, timeout: float) -> str:
    """Run ``script`` like a terminal would; return its output; end what it left running."""
    process = subprocess.Popen(['bash', '-c', 'set -m -e\n' + script], cwd=str(cwd), env=env,
                               stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, start_new_session=True)
    note = b''
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        note = f'\n(timeout after {timeout} s)'.encode()
    finally:
        for sig in (signal.SIGINT, signal.SIGKILL):
            for pid in _session_members(process.pid):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, sig)
        if note:
            output, _ = process.communicate()
        process.wait()
    text = (output + note).decode('utf-8', errors='replace')
    assert process.returncode == 0, f'recipe exited with {process.returncode}:\n{text}'
    return text


@pytest.fixture
def cli():
    if pathlib.Path(sys.prefix).resolve() != (ROOT / '.venv').resolve():
        pytest.skip(f'the README recipes use the .venv of this checkout, the tests run in '
                    f'{sys.prefix}')
    with ros2_cli() as ros2:
        ros2.env['ALQG_VENV'] = sys.prefix
        yield ros2


def test_readme_ros2_run_recipe_shows_the_estimates_and_takes_a_parameter(cli):
    output = run_recipe(readme_recipe('ros2-run'), ROOT, cli.env, timeout=240.0)
    assert 'name: alqg/controller' in output
    assert 'key: k_f' in output
    assert 'Set parameter successful' in output


def test_readme_record_recipe_gives_a_complete_bag_that_alqg_report_accepts(cli, tmp_path):
    setup = f'ALQG_VENV={sys.prefix}; source {ROOT}/tools/ros_env.sh\n'
    run_recipe(setup + readme_recipe('record'), tmp_path, cli.env, timeout=240.0)
    record = read_run_record(str(tmp_path / 'bags' / 'by_hand'))
    assert record.n_steps == 1000
    assert (tmp_path / 'out' / 'by_hand' / 'metrics.md').is_file()
