"""
Run a sweep on Dask distributed: a LocalCluster sized to the machine, or a running scheduler.

Each Dask task runs a batch of runs (:func:`alqg_ros.sweep.runner.run_batch`, pure core, no
ROS) so that the per-task overhead does not dominate. Unless the spec or the caller fixes it,
the batch size comes from the measured cost: the first task on each worker thread is a single
run (a probe), and the other batches hold ``target_task_seconds / median probe time`` runs, but
never so many that there are fewer than :data:`BATCHES_PER_THREAD` batches per worker thread
(the last batches would otherwise keep one worker busy while the others idle).

Nothing is lost: the client writes every batch to ``DIR/batches/`` as it completes; a dead
worker's tasks are re-run by the Dask scheduler on the others; a task that fails outright
(Dask gives up after its ``allowed-failures``) leaves its runs missing and is reported, and
the same command resumes, skipping every run that has a row. Ctrl-C cancels what is in
flight and keeps what is written.
"""

from dataclasses import dataclass
import fcntl
import logging
import math
import os
from pathlib import Path
import statistics
import sys
import time
from typing import Any, Callable, Iterator, List, Optional, Sequence, Set, Union

from alqg_ros.core.errors import ParameterError, ScenarioError
from alqg_ros.sweep.runner import BatchTask, run_batch
from alqg_ros.sweep.spec import SweepSpec
from alqg_ros.sweep.table import (done_runs, merge_batches, prepare_out_dir, rows_to_table,
                                  table_schema, write_batch)
import pyarrow as pa


#: Wanted wall time of one task, s (with the measured cost of one run: the batch size).
TARGET_TASK_SECONDS = 2.0
#: At least this many batches per worker thread, for the balance at the end of a sweep.
BATCHES_PER_THREAD = 4

#: Modules every worker imports when it starts (``dask worker --preload`` does the same on a
#: cluster): the import of numpy, scipy and the core then belongs to the cluster's start, not
#: to the first task.
WORKER_PRELOAD = ('alqg_ros.sweep.runner',)
#: Dask settings of the clusters this module starts (and of its client), against the periodic
#: work that competes with the runs for the cores (measured here: an idle LocalCluster of one
#: worker cost its client process 24 ms of CPU per second with Dask's defaults, 10 with
#: these). No dashboard (bokeh is not installed), so the statistical profiler, which interrupts
#: the task thread every 10 ms to sample its stack, serves nobody; the event-loop tick and the
#: system monitor run less often; work stealing is off (equal tasks on one thread per worker
#: are balanced by the scheduler's queue). A ``dask worker`` of a running cluster takes the
#: same from ``DASK_DISTRIBUTED__...`` environment variables (docs/sweeps.md).
QUIET_CLUSTER = {
    'distributed.worker.profile.enabled': False,
    'distributed.admin.tick.interval': '1s',
    'distributed.admin.system-monitor.interval': '5s',
    'distributed.scheduler.work-stealing': False,
}
#: ``progress(done, total)`` after every written batch.
ProgressCallback = Callable[[int, int], None]
PathLike = Union[str, os.PathLike]


@dataclass(frozen=True)
class SweepOutcome:
    """
    What one ``alqg sweep`` invocation did.

    Attributes
    ----------
    out_dir : pathlib.Path
        The out dir.
    table : pyarrow.Table
        Every row written so far, merged (``results.parquet``).
    n_runs : int
        Runs of the spec.
    skipped : int
        Runs found done when this invocation started (resume).
    ran : int
        Runs written by this invocation.
    missing : list of int
        Runs without a row at the end (tasks that failed for good); empty when complete.
    batch_size : int
        Runs per task after the probes.
    workers : int
        Worker threads of the cluster.
    seconds : float
        Wall time of the computing part (from the cluster being ready to the last batch).
    client_cpu_seconds : float
        CPU time of this process over the same part (the client, the Parquet writes and, with
        a LocalCluster, the scheduler): what the engine costs beside the runs.

    """

    out_dir: Path
    table: pa.Table
    n_runs: int
    skipped: int
    ran: int
    missing: List[int]
    batch_size: int
    workers: int
    seconds: float
    client_cpu_seconds: float = 0.0

    @property
    def complete(self) -> bool:
        """Return whether every run of the spec has a row."""
        return not self.missing and self.table.num_rows == self.n_runs


class _DirectoryLock:
    """An exclusive lock on an out dir, so two sweeps never write into one directory."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / '.lock'
        self.handle: Any = None

    def __enter__(self) -> '_DirectoryLock':
        self.handle = open(self.path, 'a', encoding='utf-8')
        try:
            fcntl.flock(self.handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.handle.close()
            raise ScenarioError(f'{self.path.parent}: another sweep is writing here') from None
        return self

    def __exit__(self, *exc: Any) -> None:
        fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()


def choose_batch_size(run_seconds: float, remaining: int, threads: int,
                      target_task_seconds: float = TARGET_TASK_SECONDS) -> int:
    """
    Choose the runs per task from the measured cost of one run.

    Parameters
    ----------
    run_seconds : float
        Measured wall time of one run, s (> 0).
    remaining : int
        Runs still to do (>= 0).
    threads : int
        Worker threads of the cluster (>= 1).
    target_task_seconds : float
        Wanted wall time of one task, s (> 0).

    Returns
    -------
    int
        ``ceil(target / run_seconds)``, at most ``ceil(remaining / (4 threads))``, at least 1.

    Raises
    ------
    ParameterError
        If an argument is out of range.

    """
    if not (run_seconds > 0.0 and math.isfinite(run_seconds)):
        raise ParameterError(f'run_seconds must be a finite number > 0, got {run_seconds!r}')
    if remaining < 0 or threads < 1 or not target_task_seconds > 0.0:
        raise ParameterError(f'need remaining >= 0, threads >= 1, target > 0; got {remaining}, '
                             f'{threads}, {target_task_seconds}')
    by_cost = math.ceil(target_task_seconds / run_seconds)
    by_balance = math.ceil(remaining / (BATCHES_PER_THREAD * threads)) if remaining else 1
    return max(1, min(by_cost, by_balance))


def chunks(ids: Sequence[int], size: int) -> Iterator[List[int]]:
    """
    Split run ids into consecutive batches.

    Parameters
    ----------
    ids : sequence of int
        Run ids.
    size : int
        Batch size (>= 1).

    Yields
    ------
    list of int
        Up to ``size`` ids each.

    """
    for start in range(0, len(ids), size):
        yield list(ids[start:start + size])


def guided_chunks(ids: Sequence[int], size: int, threads: int) -> Iterator[List[int]]:
    """
    Split run ids into batches of ``size`` that shrink towards the end (guided scheduling).

    Each batch holds ``min(size, ceil(left / (2 threads)))`` runs, where ``left`` is the
    number of runs not yet in a batch: the long middle of a sweep runs in batches of
    ``size``, and the last ones get smaller and smaller, so that when the runs run out no
    worker is still busy with a whole batch while the others wait. Dask starts tasks in the
    order of submission, so the small batches run last.

    Parameters
    ----------
    ids : sequence of int
        Run ids.
    size : int
        Largest batch (>= 1).
    threads : int
        Worker threads (>= 1).

    Yields
    ------
    list of int
        Consecutive batches covering ``ids`` in order.

    """
    start = 0
    while start < len(ids):
        left = len(ids) - start
        count = max(1, min(size, math.ceil(left / (2 * threads))))
        yield list(ids[start:start + count])
        start += count


def _measured_batch_size(rows: List[dict], remaining: int, threads: int, target: float,
                         log: Callable[[str], None]) -> int:
    """Batch size from the probe's rows (or for balance alone when the probe task failed)."""
    if not rows:
        return max(1, math.ceil(remaining / (BATCHES_PER_THREAD * threads)))
    cost = statistics.median(row['elapsed_s'] for row in rows)
    size = choose_batch_size(max(cost, 1e-6), remaining, threads, target)
    log(f'batch size {size} (one run took {cost:.3g} s on a worker; {threads} worker threads)')
    return size


def _client(scheduler: Optional[str], workers: Optional[int]) -> Any:
    """Connect to a running scheduler, or start a LocalCluster of process workers."""
    import dask
    from dask.distributed import Client, LocalCluster
    with dask.config.set(QUIET_CLUSTER):
        if scheduler:
            return Client(scheduler, timeout='30s')
        count = workers if workers else (os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               preload=list(WORKER_PRELOAD))
        return Client(cluster)


def _close(client: Any) -> None:
    cluster = getattr(client, 'cluster', None)
    client.close()
    if cluster is not None:
        cluster.close()


def run_sweep(spec: SweepSpec, out_dir: PathLike, scheduler: Optional[str] = None,
              workers: Optional[int] = None, batch_size: Optional[int] = None,
              progress: Optional[ProgressCallback] = None,
              target_task_seconds: float = TARGET_TASK_SECONDS,
              log: Callable[[str], None] = lambda text: print(text, file=sys.stderr)
              ) -> SweepOutcome:
    """
    Run (or resume) a sweep and merge its table.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    out_dir : str or os.PathLike
        Where the batches, the table and the report go; a directory that already holds part
        of this sweep is resumed.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default: a LocalCluster.
    workers : int, optional
        Process workers of the LocalCluster (default: one per core); ignored with
        ``scheduler``.
    batch_size : int, optional
        Runs per task; default: the spec's, else chosen from the measured cost.
    progress : callable, optional
        Called as ``progress(done, total)`` once at the start and after every written batch.
    target_task_seconds : float
        Wanted task duration when the batch size is measured.
    log : callable
        Where one-line notes go (default: stderr).

    Returns
    -------
    SweepOutcome
        What was done; ``outcome.complete`` tells whether every run has a row.

    Raises
    ------
    ScenarioError
        If the out dir holds another sweep or is being written by another one.
    KeyboardInterrupt
        On Ctrl-C, after cancelling the tasks in flight (what was written stays).

    """
    from dask.distributed import as_completed
    directory = prepare_out_dir(spec, out_dir)
    schema = table_schema(spec)
    with _DirectoryLock(directory):
        done, session = done_runs(directory)
        remaining = [run_id for run_id in range(spec.n_runs) if run_id not in done]
        skipped = len(done)
        if skipped:
            log(f'resuming {directory}: {skipped} of {spec.n_runs} runs done, '
                f'{len(remaining)} to go (session {session})')
        fixed = batch_size or spec.batch_size
        chosen = fixed or 1
        written: Set[int] = set()
        failed: List[str] = []
        threads = 0
        seconds = client_cpu = 0.0
        if remaining:
            client = _client(scheduler, workers)
            futures: List[Any] = []
            try:
                threads = max(1, sum(client.nthreads().values()))
                if progress is not None:
                    progress(skipped, spec.n_runs)
                task = BatchTask(design=spec.design, failure=spec.failure, session=session)
                started = time.perf_counter()
                cpu_started = time.process_time()
                counter = iter(range(sys.maxsize))
                queue = as_completed()

                def submit(ids: List[int]) -> None:
                    future = client.submit(run_batch, task, ids, pure=False,
                                           key=f'alqg-sweep-{session}-{next(counter)}')
                    futures.append(future)
                    queue.add(future)

                if fixed:
                    todo: List[int] = []
                    for ids in chunks(remaining, fixed):   # exactly the size asked for
                        submit(ids)
                else:
                    probes = remaining[:threads]
                    todo = remaining[threads:]
                    for run_id in probes:
                        submit([run_id])
                for future in queue:
                    rows: List[dict] = []
                    try:
                        rows = future.result()
                    except Exception as error:  # noqa: B902 (a task Dask gave up on)
                        failed.append(f'{type(error).__name__}: {error}')
                    finally:
                        future.release()
                    if rows:
                        name = f's{session:03d}-{rows[0]["run_id"]:09d}-{len(rows)}'
                        write_batch(directory, rows_to_table(rows, schema), name)
                        written.update(row['run_id'] for row in rows)
                    if progress is not None:
                        progress(skipped + len(written), spec.n_runs)
                    if todo:
                        chosen = _measured_batch_size(rows, len(todo), threads,
                                                      target_task_seconds, log)
                        for ids in guided_chunks(todo, chosen, threads):
                            submit(ids)
                        todo = []
                seconds = time.perf_counter() - started
                client_cpu = time.process_time() - cpu_started
            except KeyboardInterrupt:
                log(f'interrupted: {len(written)} runs written this session; the same command '
                    'resumes')
                for future in futures:
                    future.cancel()
                raise
            finally:
                _close(client)
        table = merge_batches(directory, schema)
    present = set(table.column('run_id').to_pylist())
    missing = [run_id for run_id in range(spec.n_runs) if run_id not in present]
    for text in failed[:5]:
        log(f'a task failed for good: {text}')
    return SweepOutcome(out_dir=directory, table=table, n_runs=spec.n_runs, skipped=skipped,
                        ran=len(written), missing=missing, batch_size=chosen, workers=threads,
                        seconds=seconds, client_cpu_seconds=client_cpu)
