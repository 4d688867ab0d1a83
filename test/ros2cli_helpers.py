"""
Helpers of the tests that drive the package with the real ``ros2`` command line.

``tools/env.sh`` installs ros2cli (Jazzy, no wheel on the registry) into the venv from
``../shared/tools/ros2cli`` when that is there; a user with an apt Jazzy has ``ros2`` on PATH.
:func:`require_ros2` skips a test, with the reason, where neither is present.

:func:`ros2_cli` yields a :class:`Ros2Cli` bound to one domain id (reserved here, or the one of
the test's own :class:`ros_helpers.RosGraph`)::

    with ros_graph() as graph, ros2_cli(graph.domain_id) as cli:
        node = cli.start(['run', 'alqg_ros', 'reference'])
        graph.spin_until(lambda: 'reference' in graph.nodes[0].get_node_names())
        result = cli.run(['topic', 'echo', '/alqg/reference', '--once'], timeout=20)

Every command runs with the domain id, localhost discovery, the venv on ``AMENT_PREFIX_PATH``
and ``ROS_DISTRO``, in its own session (so a timeout or :meth:`Ros2Process.stop` reaches the
whole process tree: ``ros2 run`` does not forward signals to its child), with ``--no-daemon
--spin-time DEFAULT_SPIN_TIME`` added to the commands that offer them. On leaving, every
started process is stopped and a daemon that some command started on the domain anyway
(``ros2 doctor``, a command run with ``no_daemon=False``) is shut down.
"""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Callable, Dict, Iterator, List, Mapping, Optional, Sequence

from alqg_ros.ros.domain import release_domain_id, reserve_domain_id
import pytest


#: The ``(command, verb)`` pairs whose parser has ``--no-daemon`` (ros2cli 0.32, NodeStrategy).
NO_DAEMON_VERBS = frozenset([
    ('lifecycle', 'get'), ('lifecycle', 'list'), ('lifecycle', 'nodes'), ('lifecycle', 'set'),
    ('node', 'info'), ('node', 'list'),
    ('param', 'delete'), ('param', 'describe'), ('param', 'dump'), ('param', 'get'),
    ('param', 'list'), ('param', 'load'), ('param', 'set'),
    ('service', 'info'), ('service', 'list'),
    ('topic', 'echo'), ('topic', 'find'), ('topic', 'info'), ('topic', 'list'), ('topic', 'type'),
])
#: Discovery time of those commands without a daemon: ros2cli's default, 0.5 s, is too short
#: for a fresh participant on a loaded machine ("Node not found").
DEFAULT_SPIN_TIME = 3.0
#: The ros2cli daemon of domain ``d`` listens on ``127.0.0.1:DAEMON_BASE_PORT + d``.
DAEMON_BASE_PORT = 11511
#: The verbs whose parser has ``--timeout N``: how long they wait for the node to be discovered
#: (ros2param's default, 1 s, counts from after the spin time; a loaded machine needs more).
NODE_WAIT_VERBS = frozenset(('param', verb) for verb in (
    'delete', 'describe', 'dump', 'get', 'load', 'set'))
#: Their ``--timeout``: a deadline (they go on as soon as the node is there), not a delay.
NODE_WAIT_S = 30


def find_ros2() -> Optional[str]:
    """
    Return the ``ros2`` executable to test with, or None.

    Returns
    -------
    str or None
        ``<sys.prefix>/bin/ros2`` (where tools/env.sh installs it), else ``ros2`` on PATH.

    """
    candidate = os.path.join(sys.prefix, 'bin', 'ros2')
    if os.access(candidate, os.X_OK):
        return candidate
    return shutil.which('ros2')


def require_ros2() -> str:
    """
    Return the ``ros2`` executable, or skip the calling test with the reason.

    Returns
    -------
    str
        Path of ``ros2``.

    """
    found = find_ros2()
    if found is None:
        pytest.skip(f'the ros2 command line is not installed: neither {sys.prefix}/bin/ros2 '
                    '(tools/env.sh installs it from ../shared/tools/ros2cli) nor ros2 on PATH '
                    '(an apt ROS 2 Jazzy)')
    return found


def ros2_environment(domain_id: int, extra: Optional[Mapping[str, str]] = None
                     ) -> Dict[str, str]:
    """
    Return the environment of a ``ros2`` command on ``domain_id``.

    Parameters
    ----------
    domain_id : int
        ROS domain id.
    extra : mapping, optional
        Variables to set on top.

    Returns
    -------
    dict
        This process's environment with the domain id, localhost discovery (unless set),
        ``sys.prefix`` first on ``AMENT_PREFIX_PATH``, ``ROS_DISTRO`` (default ``jazzy``),
        unbuffered Python output and no colours.

    """
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DISTRO', 'jazzy')
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.insert(0, sys.prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes)
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env.update(extra or {})
    return env


def ros2_arguments(args: Sequence[str], no_daemon: bool = True,
                   spin_time: float = DEFAULT_SPIN_TIME) -> List[str]:
    """
    Return ``args`` with ``--no-daemon --spin-time S`` (and ``--timeout``) where the verb has them.

    Parameters
    ----------
    args : sequence of str
        The arguments after ``ros2`` (``['topic', 'echo', '/clock', '--once']``).
    no_daemon : bool
        False to leave the arguments as they are.
    spin_time : float
        Seconds the command's own node discovers the graph before it asks (``--spin-time``;
        ignored where ``args`` already has one).

    Returns
    -------
    list of str
        The arguments; the verbs of ``NODE_WAIT_VERBS`` also get ``--timeout NODE_WAIT_S``
        (unless ``args`` has one), with or without the daemon.

    """
    args = [str(arg) for arg in args]
    added = []
    if no_daemon and tuple(args[:2]) in NO_DAEMON_VERBS:
        added += [] if '--no-daemon' in args else ['--no-daemon']
        if '--spin-time' not in args:
            added += ['--spin-time', str(spin_time)]
    if tuple(args[:2]) in NODE_WAIT_VERBS and '--timeout' not in args:
        added += ['--timeout', str(NODE_WAIT_S)]
    args[2:2] = added
    return args


def _stop_group(process: subprocess.Popen, grace: float = 5.0) -> Optional[int]:
    """Send SIGINT, then SIGTERM, then SIGKILL to the process group until the leader exits."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if process.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=grace)
    # Children of the leader (the node under `ros2 run`) may outlive it: end them too.
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    return process.poll()


class Ros2Process:
    """
    A long-running ``ros2`` command (``ros2 run ...``, ``ros2 topic echo`` without --once).

    Its output (stdout and stderr together) goes to a temporary file, read with
    :meth:`output`; it runs in its own session, so :meth:`stop` reaches its children.

    Parameters
    ----------
    command : list of str
        The full command line.
    env : dict
        Its environment.

    """

    def __init__(self, command: List[str], env: Dict[str, str]) -> None:
        """Start the command."""
        self.command = command
        self._log = tempfile.TemporaryFile(mode='w+b')
        self.process = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL,
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        start_new_session=True)

    @property
    def pid(self) -> int:
        """Return the process id (of the session leader, ``ros2`` itself)."""
        return self.process.pid

    def output(self) -> str:
        """
        Return everything the command printed so far.

        Returns
        -------
        str
            stdout and stderr, decoded as UTF-8 (invalid bytes replaced).

        """
        self._log.flush()
        self._log.seek(0)
        return self._log.read().decode('utf-8', errors='replace')

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        """
        Poll the output until it contains ``text``, the command exits or ``timeout`` passes.

        Parameters
        ----------
        text : str
            The text to wait for.
        timeout : float
            Deadline in wall-clock seconds.

        Returns
        -------
        bool
            Whether the output contains ``text``.

        """
        deadline = time.monotonic() + timeout
        while text not in self.output():
            if self.process.poll() is not None or time.monotonic() > deadline:
                return text in self.output()
            time.sleep(0.05)  # polling a file, not synchronising threads
        return True

    def wait(self, timeout: float) -> Optional[int]:
        """
        Wait until the command exits by itself.

        Parameters
        ----------
        timeout : float
            Deadline in wall-clock seconds.

        Returns
        -------
        int or None
            The exit code, None if it still runs.

        """
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(timeout=timeout)
        return self.process.poll()

    def stop(self, grace: float = 5.0) -> Optional[int]:
        """
        Stop the command and its children: SIGINT (as Ctrl-C), then SIGTERM, then SIGKILL.

        Parameters
        ----------
        grace : float
            Seconds to wait after each signal.

        Returns
        -------
        int or None
            The exit code of ``ros2`` (negative: the signal that ended it).

        """
        code = _stop_group(self.process, grace)
        return code

    def close(self) -> None:
        """Stop the command if it still runs and drop its output file."""
        try:
            self.stop()
        finally:
            self._log.close()


class Ros2Cli:
    """
    The ``ros2`` command line on one domain id.

    Parameters
    ----------
    domain_id : int
        ROS domain id of every command.
    executable : str, optional
        The ``ros2`` executable (default: :func:`require_ros2`, which skips without one).
    extra_env : mapping, optional
        Variables set for every command.

    """

    def __init__(self, domain_id: int, executable: Optional[str] = None,
                 extra_env: Optional[Mapping[str, str]] = None) -> None:
        """Find ``ros2`` (or skip) and prepare the environment."""
        self.domain_id = domain_id
        self.executable = executable or require_ros2()
        self.env = ros2_environment(domain_id, extra_env)
        self.processes: List[Ros2Process] = []

    def command(self, args: Sequence[str], no_daemon: bool = True) -> List[str]:
        """
        Return the full command line of ``ros2 ARGS``.

        Parameters
        ----------
        args : sequence of str
            Arguments after ``ros2``.
        no_daemon : bool
            Add ``--no-daemon`` where the command offers it.

        Returns
        -------
        list of str
            The command line.

        """
        return [self.executable] + ros2_arguments(args, no_daemon)

    def run(self, args: Sequence[str], timeout: float = 30.0, check: bool = True,
            no_daemon: bool = True, spin: Optional[Callable[[], None]] = None
            ) -> subprocess.CompletedProcess:
        """
        Run ``ros2 ARGS`` to its end.

        Parameters
        ----------
        args : sequence of str
            Arguments after ``ros2``.
        timeout : float
            Wall-clock seconds before the command (and its children) is stopped and the call
            fails.
        check : bool
            Fail (AssertionError with the output) on a non-zero exit code.
        no_daemon : bool
            Add ``--no-daemon`` where the command offers it.
        spin : callable, optional
            Called over and over while the command runs, for a command that talks to nodes
            of this test process (``ros2 param get/dump`` query their services): for example
            ``lambda: graph.executor.spin_once(timeout_sec=0.02)``.

        Returns
        -------
        subprocess.CompletedProcess
            With ``stdout`` and ``stderr`` as text.

        Raises
        ------
        AssertionError
            On a timeout, or a non-zero exit code with ``check``.

        """
        command = self.command(args, no_daemon)
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            process = subprocess.Popen(command, env=self.env, stdin=subprocess.DEVNULL,
                                       stdout=out, stderr=err, start_new_session=True)
            deadline = time.monotonic() + timeout
            try:
                while process.poll() is None and time.monotonic() < deadline:
                    if spin is not None:
                        spin()
                    else:
                        with contextlib.suppress(subprocess.TimeoutExpired):
                            process.wait(timeout=0.05)
            finally:
                timed_out = process.poll() is None
                if timed_out:
                    _stop_group(process, grace=2.0)
            out.seek(0)
            err.seek(0)
            stdout = out.read().decode('utf-8', errors='replace')
            stderr = err.read().decode('utf-8', errors='replace')
        if timed_out:
            raise AssertionError(f'{" ".join(command)} did not finish within {timeout} s; '
                                 f'stdout:\n{stdout}\nstderr:\n{stderr}')
        result = subprocess.CompletedProcess(command, process.returncode, stdout, stderr)
        if check and result.returncode != 0:
            raise AssertionError(f'{" ".join(command)} exited with {result.returncode}; '
                                 f'stdout:\n{result.stdout}\nstderr:\n{result.stderr}')
        return result

    def start(self, args: Sequence[str], no_daemon: bool = True) -> Ros2Process:
        """
        Start ``ros2 ARGS`` in the background; :meth:`close` stops it.

        Parameters
        ----------
        args : sequence of str
            Arguments after ``ros2`` (``['run', 'alqg_ros', 'plant', '--ros-args', ...]``).
        no_daemon : bool
            Add ``--no-daemon`` where the command offers it.

        Returns
        -------
        Ros2Process
            The running command.

        """
        process = Ros2Process(self.command(args, no_daemon), self.env)
        self.processes.append(process)
        return process

    def wait_for_node(self, name: str, timeout: float = 60.0) -> None:
        """
        Start the domain's daemon and wait until it has discovered the node ``name``.

        The daemon keeps discovering the graph between commands, so a command run afterwards
        with ``no_daemon=False`` finds the node at once: no ``--spin-time`` to wait per
        command, and no "Node not found" when a fresh command's own discovery is slow (the
        ``lifecycle`` verbs have no ``--timeout`` to wait for the node). :meth:`close` stops
        the daemon.

        Parameters
        ----------
        name : str
            Fully qualified node name (``/controller``).
        timeout : float
            Deadline in wall-clock seconds.

        Raises
        ------
        AssertionError
            If the daemon has not listed the node by the deadline.

        """
        deadline = time.monotonic() + timeout
        self.run(['daemon', 'start'], timeout=timeout)
        listed = ''
        while time.monotonic() < deadline:
            listed = self.run(['node', 'list'], timeout=max(1.0, deadline - time.monotonic()),
                              check=False, no_daemon=False).stdout
            if name in listed.split():
                return
        raise AssertionError(f'the ros2 daemon of domain {self.domain_id} did not discover '
                             f'{name} within {timeout} s; it lists:\n{listed}')

    def daemon_running(self) -> bool:
        """
        Return whether a ros2cli daemon listens for this domain.

        Returns
        -------
        bool
            True if ``127.0.0.1:DAEMON_BASE_PORT + domain_id`` accepts a connection.

        """
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.settimeout(0.5)
            return probe.connect_ex(('127.0.0.1', DAEMON_BASE_PORT + self.domain_id)) == 0

    def close(self) -> None:
        """Stop every started command, then the domain's daemon if one runs."""
        try:
            for process in self.processes:
                process.close()
        finally:
            self.processes.clear()
            if self.daemon_running():
                subprocess.run([self.executable, 'daemon', 'stop'], env=self.env,
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, timeout=30, check=False)


@contextlib.contextmanager
def ros2_cli(domain_id: Optional[int] = None,
             extra_env: Optional[Mapping[str, str]] = None) -> Iterator[Ros2Cli]:
    """
    Yield a :class:`Ros2Cli` (or skip without ``ros2``) and always clean up after it.

    Parameters
    ----------
    domain_id : int, optional
        The domain id (a test graph's ``graph.domain_id``); default: one reserved here and
        released on leaving.
    extra_env : mapping, optional
        Variables set for every command.

    Yields
    ------
    Ros2Cli
        The command line on the domain.

    """
    executable = require_ros2()
    reserved = domain_id is None
    domain = reserve_domain_id() if reserved else domain_id
    cli = Ros2Cli(domain, executable, extra_env)
    try:
        yield cli
    finally:
        try:
            cli.close()
        finally:
            if reserved:
                release_domain_id(domain)
