"""The process helpers of the tests: Ctrl-C for children, output with deadlines, descendants."""

import contextlib
import signal
import subprocess
import sys
import time

from process_helpers import alive, descendants, LineReader, sigint_as_in_a_terminal
import pytest


def _ignored_by_child() -> bool:
    """Return whether a child started now ignores SIGINT (bit 2 of SigIgn in /proc)."""
    status = subprocess.run(['cat', '/proc/self/status'], capture_output=True, text=True,
                            check=True).stdout
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith('SigIgn'))
    return bool(int(mask, 16) & (1 << (signal.SIGINT - 1)))


@contextlib.contextmanager
def _sigint(handler):
    """Set this process's SIGINT handler for the block; restore it after."""
    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture
def sigint_ignored():
    """Ignore SIGINT in this process, as a background job of a script does."""
    with _sigint(signal.SIG_IGN):
        yield


def test_a_child_started_in_the_block_takes_sigint_that_this_process_ignores(sigint_ignored):
    assert _ignored_by_child()   # what a test that sends SIGINT got before
    with sigint_as_in_a_terminal():
        assert not _ignored_by_child()
    assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    assert _ignored_by_child()


@pytest.fixture
def sigint_caught():
    """Catch SIGINT in this process, as a foreground job does."""
    with _sigint(signal.default_int_handler):
        yield


def test_the_block_changes_nothing_where_sigint_is_not_ignored(sigint_caught):
    # the fixture, not the way pytest was started, decides: a suite run in the background
    # (SIGINT ignored, as in CI) must check the same thing
    with sigint_as_in_a_terminal():
        assert signal.getsignal(signal.SIGINT) == signal.default_int_handler
        assert not _ignored_by_child()
    assert signal.getsignal(signal.SIGINT) == signal.default_int_handler
    assert not _ignored_by_child()


def test_line_reader_gives_up_at_its_deadline_while_the_process_is_silent():
    process = subprocess.Popen(
        [sys.executable, '-c', 'import time; print("ready", flush=True); time.sleep(60)'],
        stdout=subprocess.PIPE, text=True)
    try:
        lines = LineReader(process.stdout)
        assert lines.wait_for('ready', timeout=60.0) is not None
        assert lines.wait_for('never printed', timeout=0.2) is None
        assert process.poll() is None   # it returned on its deadline, not at the end
        assert lines.text() == 'ready'
    finally:
        process.kill()
        process.wait()
    lines.join(timeout=30.0)
    assert lines.wait_for('never printed', timeout=60.0) is None   # closed pipe: at once


def test_descendants_finds_a_grandchild_and_alive_follows_it():
    shell = subprocess.Popen(['sh', '-c', 'sleep 60 & wait'])
    try:
        deadline = time.monotonic() + 30.0
        while not descendants(shell.pid) and time.monotonic() < deadline:
            time.sleep(0.01)  # polling /proc with a deadline
        (sleeper,) = descendants(shell.pid)
        assert alive(sleeper)
    finally:
        shell.kill()
        shell.wait()
    signal_sleeper = subprocess.run(['kill', str(sleeper)], check=False)
    assert signal_sleeper.returncode == 0
    deadline = time.monotonic() + 30.0
    while alive(sleeper) and time.monotonic() < deadline:
        time.sleep(0.01)  # polling /proc with a deadline
    assert not alive(sleeper)
