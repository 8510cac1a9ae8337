"""Run picklable tasks in a pool of worker processes, with clean interrupts.

:func:`run_tasks` yields each task's result as it finishes; closing its generator (or an
exception, Ctrl-C included) terminates the workers at once, so that the caller can remove
what they were writing. The workers come from a fork server, never a plain fork: forking a
process whose numba kernels already started OpenMP threads (TMRP, the simulator) is unsafe and
aborts the child.

With a Dask scheduler (``scheduler="dask-local:N"`` or ``"tcp://host:port"``) the same tasks
run as Dask futures instead (:mod:`transpec3d.pipeline._dask`, imported only then: the
default path needs no Dask and never imports it).

The pool's workers share the cores: each runs its kernels (numba's parallel loops, TMRP,
OpenCV) on ``cores // workers`` threads (at least one), as a Dask worker's threads are its
cores; with one worker per core, more threads would only wait for each other (numba's OpenMP
threads spin meanwhile). The results do not depend on the kernels' thread count.
"""

from __future__ import annotations

import concurrent.futures
import importlib.util
import multiprocessing
import multiprocessing.forkserver
import os
import re
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

from transpec3d.errors import ParameterError
from transpec3d.pipeline._kernel_threads import set_kernel_threads

#: The scheduler that means this machine's process pool.
LOCAL_SCHEDULER = "local"
#: Seconds to reach a ``tcp://`` Dask scheduler, and for its first worker to join.
CONNECT_TIMEOUT_S = 5
_DASK_LOCAL = re.compile(r"dask-local:([1-9][0-9]*)")
#: Imported by the fork server before `preload`: one BLAS thread per worker process.
_ONE_BLAS_THREAD = "transpec3d.pipeline._one_blas_thread"
_DASK_ADDRESS = re.compile(r"(tcp|tls|inproc|ucx)://\S+")


@dataclass
class Placement:
    """Where :func:`run_tasks` ran its tasks (filled while it runs).

    Attributes
    ----------
    scheduler : str
        ``"local"`` (the process pool) or the Dask scheduler's address.
    dashboard : str or None
        The Dask dashboard's address, when the scheduler serves one.
    tasks_per_worker : dict
        ``{worker: tasks finished there}``; a worker is ``"pid <n>"`` in the local pool and
        its Dask address on a cluster.
    """

    scheduler: str = LOCAL_SCHEDULER
    dashboard: str | None = None
    tasks_per_worker: dict = field(default_factory=dict)

    def record(self, worker: str) -> None:
        """Count one task finished on `worker`."""
        self.tasks_per_worker[worker] = self.tasks_per_worker.get(worker, 0) + 1


def scheduler_address(scheduler: str | None) -> str | None:
    """`scheduler` checked: None for the local pool (None or ``"local"``), else the Dask
    address (``"dask-local:N"``, N >= 1 worker processes, or ``"tcp://host:port"``).

    Raises
    ------
    ParameterError
        Any other form (named ``scheduler``).

    Examples
    --------
    >>> scheduler_address("local") is None
    True
    >>> scheduler_address("tcp://10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    >>> scheduler_address("dask-local:0")
    Traceback (most recent call last):
    ...
    transpec3d.errors.ParameterError: scheduler: expected local, ... got 'dask-local:0'
    """
    if scheduler is None or scheduler == LOCAL_SCHEDULER:
        return None
    if not isinstance(scheduler, str) or not (_DASK_LOCAL.fullmatch(scheduler)
                                              or _DASK_ADDRESS.fullmatch(scheduler)):
        raise ParameterError("scheduler", "expected local, dask-local:N (N >= 1) or "
                                          f"tcp://host:port, got {scheduler!r}")
    return scheduler


def worker_count(workers: int | None) -> int:
    """The number of worker processes for `workers` (None: one per core), checked.

    Raises
    ------
    ParameterError
        `workers` is not an integer >= 1 (named ``workers``).

    Examples
    --------
    >>> worker_count(2)
    2
    >>> worker_count(0)
    Traceback (most recent call last):
    ...
    transpec3d.errors.ParameterError: workers: must be an integer >= 1, got 0
    """
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", f"must be an integer >= 1, got {workers!r}")
    return workers


def refuse_unusable_scheduler(address: str | None) -> None:
    """Before anything is written: refuse a Dask `address` (from :func:`scheduler_address`)
    without Dask installed, or a ``tcp://`` scheduler that does not accept a connection
    within :data:`CONNECT_TIMEOUT_S`. None (the local pool) passes.

    Raises
    ------
    ParameterError
        Named ``scheduler``.

    Examples
    --------
    >>> refuse_unusable_scheduler(None)
    """
    if address is None:
        return
    if importlib.util.find_spec("distributed") is None:
        raise ParameterError("scheduler", f"{address} needs Dask: pip install "
                                          "'transpec3d[cluster]'")
    if address.startswith("tcp://"):
        host, _, port = address.removeprefix("tcp://").rpartition(":")
        try:
            socket.create_connection((host.strip("[]"), int(port)), CONNECT_TIMEOUT_S).close()
        except (OSError, ValueError) as error:
            raise ParameterError("scheduler", f"cannot reach the Dask scheduler at {address} "
                                              f"within {CONNECT_TIMEOUT_S} s ({error})") from None


def run_tasks(task: Callable, jobs: Sequence, workers: int, *, preload: str,
              prepare: Callable[[], None] | None = None, scheduler: str | None = None,
              placement: Placement | None = None, shared_paths: Sequence = ()) -> Iterator:
    """Yield ``task(job)`` for every job, in the order they finish.

    Parameters
    ----------
    task : callable
        Picklable (a module-level function or a frozen dataclass with ``__call__``); pickled
        once per job.
    jobs : sequence
        Picklable arguments of `task`.
    workers : int
        Worker processes of the local pool (see :func:`worker_count`); with 1, or a single
        job, the tasks run in this process. Unused with a Dask `scheduler`.
    preload : str
        The module the fork server imports once (the one defining `task`), so that each
        worker starts with it loaded (the local pool's, and a ``dask-local`` cluster's).
    prepare : callable, optional
        Run once here before the workers start (e.g. compiling numba kernels into the cache
        the workers load them from).
    scheduler : str, optional
        None or ``"local"``: the local pool; ``"dask-local:N"`` or ``"tcp://host:port"``:
        Dask (:func:`transpec3d.pipeline._dask.run_dask_tasks`).
    placement : Placement, optional
        Filled with where each task ran.
    shared_paths : sequence of path
        Folders the tasks read or write; with Dask every worker must see them (checked
        before the first task).

    Yields
    ------
    object
        ``task(job)``. Closing the generator early terminates the workers.

    Raises
    ------
    ParameterError
        A malformed `scheduler`, Dask not installed, or its scheduler out of reach.
    InputError
        A Dask worker that cannot see one of `shared_paths`.

    Examples
    --------
    >>> list(run_tasks(abs, [-2, 3], 1, preload="builtins"))
    [2, 3]
    """
    address = scheduler_address(scheduler)
    placement = Placement() if placement is None else placement
    if address is not None:
        from transpec3d.pipeline._dask import run_dask_tasks

        if prepare is not None and len(jobs) > 1:
            prepare()
        yield from run_dask_tasks(task, jobs, address, placement, shared_paths,
                                  timeout=CONNECT_TIMEOUT_S, preload=preload)
        return
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            yield _record(placement, *located(task, job))
        return
    if prepare is not None:
        prepare()
    context = start_fork_server(preload)
    size = min(workers, len(jobs))
    with concurrent.futures.ProcessPoolExecutor(max_workers=size, mp_context=context,
                                                initializer=_start_worker,
                                                initargs=(size,)) as pool:
        futures = [pool.submit(located, task, job) for job in jobs]
        try:
            for future in concurrent.futures.as_completed(futures):
                yield _record(placement, *future.result())
        except BaseException:
            # No future.cancel(): Python 3.11's pool then fails on the cancelled futures when
            # it sees its workers gone; the pending futures just end as BrokenProcessPool.
            _terminate_workers(pool)
            raise


def start_fork_server(preload: str) -> multiprocessing.context.BaseContext:
    """Start the local pool's fork server now, if not running, and return its context.

    The server is a new interpreter that imports `preload` (see :func:`run_tasks`) before it
    forks the first worker; started early, it does so while the caller reads its inputs.
    A server already running keeps the modules it preloaded.
    """
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([_ONE_BLAS_THREAD, preload])
    multiprocessing.forkserver.ensure_running()
    return context


def start_default_pool(preload: str) -> None:
    """Start the fork server of a coming :func:`run_tasks` with one worker per core (its
    `preload`) ahead of it, so that its imports (about a second) overlap the caller's work;
    nothing on a single core, where the tasks run in the caller."""
    if worker_count(None) > 1:
        start_fork_server(preload)


def located(task: Callable, job) -> tuple:
    """``("pid <n>" of the process running this, task(job))``."""
    return f"pid {os.getpid()}", task(job)


def _record(placement: Placement, worker: str, result):
    placement.record(worker)
    return result


def _start_worker(pool_size: int) -> None:
    """Worker initializer: the kernels on this worker's share of the cores (see the module's
    docstring), and Ctrl-C ignored: it reaches the whole process group, but only the parent
    acts on it (it terminates the workers and removes what they wrote), so the workers
    print no traceback."""
    import numba

    set_kernel_threads(max(1, numba.config.NUMBA_NUM_THREADS // pool_size))
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _terminate_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Stop the pool's worker processes now (SIGTERM), not after their current task."""
    # ProcessPoolExecutor has no public way to do this before Python 3.14 (terminate_workers).
    processes = list((pool._processes or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()
