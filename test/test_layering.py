"""The numerical core imports numpy and scipy only: no ROS, no YAML, no plotting."""

import pathlib
import subprocess
import sys


CORE = pathlib.Path(__file__).resolve().parents[1] / 'alqg_ros' / 'core'
FORBIDDEN = ('rclpy', 'yaml', 'matplotlib', 'rosidl_runtime_py', 'sensor_msgs', 'mcap',
             'mujoco')


def test_core_modules_import_without_ros_yaml_or_matplotlib():
    modules = sorted('alqg_ros.core.' + path.stem for path in CORE.glob('*.py')
                     if path.stem != '__init__')
    assert 'alqg_ros.core.controller' in modules
    code = (
        'import importlib, sys\n'
        f'for name in {modules!r}:\n'
        '    importlib.import_module(name)\n'
        f'print(sorted(m for m in sys.modules if m.split(".")[0] in {FORBIDDEN!r}))\n'
    )
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            cwd=CORE.parents[1], check=True)
    assert result.stdout.strip() == '[]', result.stdout
