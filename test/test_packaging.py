"""colcon builds the package into the layout `ros2 run` and the ament index rely on."""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]
EXECUTABLES = ('plant', 'controller', 'reference', 'recorder', 'graph', 'alqg')
IGNORED = ('.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
           '.pytest_cache', '.hypothesis', 'bags')


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    colcon = shutil.which('colcon', path=str(pathlib.Path(sys.executable).parent))
    if colcon is None:
        pytest.fail('colcon is not installed next to this Python (see requirements.txt)')
    work = tmp_path_factory.mktemp('colcon')
    source = work / 'src' / 'alqg_ros'
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*IGNORED))
    result = subprocess.run(
        [colcon, 'build', '--base-paths', str(work / 'src'), '--build-base', str(work / 'build'),
         '--install-base', str(work / 'install'), '--event-handlers', 'console_direct-'],
        cwd=work, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return work / 'install' / 'alqg_ros'


def test_colcon_build_puts_every_executable_where_ros2_run_looks(colcon_install):
    for name in EXECUTABLES:
        executable = colcon_install / 'lib' / 'alqg_ros' / name
        assert executable.is_file(), f'missing {executable}'
        assert os.access(executable, os.X_OK)


def test_ament_index_resolves_the_installed_package(colcon_install):
    code = ('from ament_index_python.packages import get_package_share_directory, '
            'get_package_prefix\n'
            'print(get_package_prefix("alqg_ros"))\n'
            'print(get_package_share_directory("alqg_ros"))\n')
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_install))
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            env=env, check=True, cwd='/')
    prefix, share = result.stdout.split()
    assert pathlib.Path(prefix) == colcon_install
    share = pathlib.Path(share)
    assert (share / 'package.xml').is_file()
    installed = sorted(p.name for p in (share / 'config').iterdir() if p.is_file())
    expected = sorted(p.name for p in (ROOT / 'config').iterdir()
                      if p.suffix in ('.yaml', '.json'))
    assert installed == expected
    sweeps = sorted(p.name for p in (share / 'config' / 'sweeps').iterdir())
    assert sweeps == sorted(p.name for p in (ROOT / 'config' / 'sweeps').glob('*.yaml'))
