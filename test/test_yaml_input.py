"""User YAML files: not UTF-8, alias bombs, numbers PyYAML reads as text, the duration cap."""

import os
import pathlib
import subprocess
import sys

from alqg_ros.cli.main import main as alqg_main
from alqg_ros.core.errors import ScenarioError
from alqg_ros.core.scenario import MAX_DURATION
from alqg_ros.experiments.scenario_file import load_scenario
from alqg_ros.yaml_input import yaml_float_spelling
import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]
ADAPTED = (ROOT / 'config' / 'adapted.yaml').read_text()


def billion_laughs() -> str:
    """Return the classic alias bomb: 9 levels of 9 aliases, 9**9 strings when expanded."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for level in range(1, 9):
        refs = ','.join([f'*a{level - 1}'] * 9)
        lines.append(f'a{level}: &a{level} [{refs}]')
    return '\n'.join(lines) + '\n'


def test_the_bomb_is_the_small_file_of_the_issue():
    assert len(billion_laughs().encode()) < 600


@pytest.mark.parametrize('what', ['scenario', 'params'])
def test_an_alias_bomb_is_refused_fast_in_bounded_memory(tmp_path, what):
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(billion_laughs())
    call = ('from alqg_ros.experiments.scenario_file import load_scenario as f'
            if what == 'scenario' else
            'from alqg_ros.ros.params_files import read_params_file as f')
    code = ('import resource, sys\n'
            'resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n'
            f'{call}\n'
            'from alqg_ros.core.errors import ScenarioError\n'
            'try:\n'
            f'    f({str(bomb)!r})\n'
            'except ScenarioError as error:\n'
            '    print(error)\n'
            '    sys.exit(3)\n')
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60, env=env, cwd=str(tmp_path))
    assert result.returncode == 3, result.stdout + result.stderr
    assert str(bomb) in result.stdout and 'alias' in result.stdout


def test_a_scenario_file_that_is_not_utf8_is_named_without_a_traceback(tmp_path, capsys):
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(ADAPTED.replace('adapted', 'caf\u00e9').encode('latin-1'))
    with pytest.raises(ScenarioError, match='not UTF-8'):
        load_scenario(str(path))
    code = alqg_main(['sim', '--scenario', str(path), '--out', str(tmp_path / 'out')])
    err = capsys.readouterr().err
    assert code == 2 and str(path) in err and 'UTF-8' in err
    assert 'Traceback' not in err


@pytest.mark.parametrize('text, spelling', [
    ('1e-4', '1.0e-4'), ('1.0e9', '1.0e+9'), ('1E3', '1.0e+3'), ('-2.5e-07', '-2.5e-7'),
    ('.5e2', '0.5e+2'), ('1.0', None), ('abc', None), ('e5', None),
])
def test_yaml_float_spelling_is_what_pyyaml_reads_as_the_number(text, spelling):
    assert yaml_float_spelling(text) == spelling


def test_the_duration_hint_gives_the_spelling_pyyaml_needs(tmp_path):
    path = tmp_path / 'long.yaml'
    path.write_text(ADAPTED.replace('duration: 1.0', 'duration: 1.0e9'))
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert 'write 1.0e+9' in str(info.value) and '1.0e-4' not in str(info.value)


def test_the_file_and_duration_option_share_one_cap(tmp_path, capsys):
    path = tmp_path / 'long.yaml'
    path.write_text(ADAPTED.replace('duration: 1.0', f'duration: {MAX_DURATION + 1.0}'))
    with pytest.raises(ScenarioError, match=f', {MAX_DURATION:g}]'):
        load_scenario(str(path))
    code = alqg_main(['run', '--scenario', 'adapted', '--duration', str(MAX_DURATION + 1.0),
                      '--out', str(tmp_path / 'out')])
    assert code == 2 and f'{MAX_DURATION:g}' in capsys.readouterr().err
