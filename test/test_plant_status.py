"""plant_status_level: the level reflects a recent window, failures and the watchdog win."""

from alqg_ros.ros.conversions import LEVEL_ERROR, LEVEL_OK, LEVEL_WARN
from alqg_ros.ros.plant_status import plant_status_level


def _level(step, **changes):
    state = {'started': True, 'done': False, 'failure': None, 'in_timeout': False,
             'last_problem_step': None, 'window_steps': 10}
    state.update(changes)
    return plant_status_level(step, **state)


def test_a_problem_warns_for_the_window_then_ok_again():
    assert _level(5) == (LEVEL_OK, 'running')
    assert _level(20, last_problem_step=20)[0] == LEVEL_WARN
    assert 'step 20' in _level(30, last_problem_step=20)[1]
    assert _level(30, last_problem_step=20)[0] == LEVEL_WARN
    assert _level(31, last_problem_step=20) == (LEVEL_OK, 'running')
    assert _level(0, last_problem_step=0, window_steps=0)[0] == LEVEL_WARN
    assert _level(1, last_problem_step=0, window_steps=0)[0] == LEVEL_OK


def test_failure_and_watchdog_take_precedence():
    assert _level(3, failure='boom', in_timeout=True) == (LEVEL_ERROR, 'boom')
    assert _level(3, in_timeout=True)[0] == LEVEL_WARN
    assert 'watchdog' in _level(500, in_timeout=True, last_problem_step=1)[1]
    assert _level(9, done=True) == (LEVEL_OK, 'done')
    assert _level(0, started=False) == (LEVEL_OK, 'waiting for the controller')
