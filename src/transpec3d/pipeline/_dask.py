"""The Dask backend of :func:`transpec3d.pipeline._pool.run_tasks`: one future per task.

Imported only when a Dask scheduler is asked for (``dask-local:N`` starts a
``distributed.LocalCluster`` of N single-threaded worker processes here; ``tcp://host:port``
connects to a running ``dask scheduler``). The workers read and write the same paths as this
process, so they need a file system shared with it: every worker is asked, before the first
task, whether it sees the folders the tasks use.

A worker that dies in the middle of a task (killed, out of memory, its machine gone) loses
only that task: the scheduler runs it again on another worker, up to
:data:`ALLOWED_FAILURES` times (the scheduler's ``distributed.scheduler.allowed-failures``;
set here for ``dask-local``, the scheduler's own configuration for ``tcp://``). The tasks
must therefore be safe to run twice, as annotate's are: each writes a temporary folder of its
own that only the client moves into place.

A ``dask-local`` cluster is set up to cost what the local pool costs (docs/design.md §11,
``benchmarks/bench_cluster.py``): its workers are forked from a fork server that imported Dask
and the tasks' module once, as the pool's are, rather than spawned as fresh interpreters that
each import both (about 2.5 s of CPU per worker); they run one task at a time on one thread;
they keep this process's environment; and Dask's statistical profiler (a stack sample every
10 ms) is off and its monitors poll less often, which together halve the CPU the cluster
itself uses between tasks.

On any cluster a task's kernels (numba's parallel loops, TMRP, OpenCV) run on the one thread
Dask gives the task, as Dask's convention has it (a worker's threads are its cores; its
nanny sets ``OMP_NUM_THREADS=1`` for the same reason): N single-threaded workers use N cores,
not N times every core. The results do not depend on the kernels' thread count.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence

from transpec3d.errors import InputError, ParameterError
from transpec3d.pipeline._kernel_threads import set_kernel_threads

_LOCAL_PREFIX = "dask-local:"
#: Times a task may lose its worker before Dask gives up on it.
ALLOWED_FAILURES = 3
#: The configuration of a ``dask-local`` cluster (see the module's docstring). The workers
#: get this process's environment, as the pool's do: Dask's default MALLOC_TRIM_THRESHOLD_
#: (large NumPy arrays mapped and unmapped again each time) slows annotate, and the kernels'
#: threads are set per task (:func:`_kernels_on_one_thread`).
LOCAL_CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
    "distributed.nanny.pre-spawn-environ": {},
    "distributed.worker.multiprocessing-method": "forkserver",
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "500ms",
}


def run_dask_tasks(task: Callable, jobs: Sequence, address: str, placement,
                   shared_paths: Sequence = (), *, timeout: float = 5,
                   preload: str | None = None) -> Iterator:
    """Yield ``task(job)`` for every job as its Dask future finishes.

    Parameters
    ----------
    task : callable
        Picklable (by cloudpickle); sent once per job.
    jobs : sequence
        Its arguments.
    address : str
        ``"dask-local:N"`` or a scheduler address such as ``"tcp://10.0.0.5:8786"``.
    placement : transpec3d.pipeline._pool.Placement
        Filled with the scheduler, its dashboard and the worker of each finished task.
    shared_paths : sequence of path
        Absolute folders every worker must see.
    timeout : float
        Seconds to reach a ``tcp://`` scheduler, and for its first worker to join.
    preload : str, optional
        The module (the one defining `task`) that a ``dask-local`` cluster's fork server
        imports once for all its workers.

    Yields
    ------
    object
        ``task(job)``; closing the generator cancels the futures not yet finished (and, for
        ``dask-local``, stops its workers).

    Raises
    ------
    ParameterError
        The scheduler (or any worker) not reached within `timeout` (named ``scheduler``).
    InputError
        A worker that does not see one of `shared_paths`.
    """
    import distributed  # refuse_unusable_scheduler checked that it is there
    with _client(distributed, address, timeout, preload) as client:
        placement.scheduler = client.scheduler.address
        placement.dashboard = _dashboard(client)
        _refuse_unseen_paths(client, address, shared_paths)
        futures = [client.submit(_on_worker, task, job, pure=False) for job in jobs]
        try:
            for future in distributed.as_completed(futures):
                worker, result = future.result()
                placement.record(worker)
                yield result
        finally:
            client.cancel(futures)


@contextlib.contextmanager
def local_cluster(workers: int, preload: str | None = None):
    """A client of a new ``distributed.LocalCluster`` of `workers` single-threaded worker
    processes set up as :data:`LOCAL_CLUSTER_CONFIG` says (closed afterwards), its dashboard
    on a free port.

    Parameters
    ----------
    workers : int
        Worker processes (>= 1).
    preload : str, optional
        The module the workers' fork server imports once (the one defining the tasks).

    Yields
    ------
    distributed.Client

    Examples
    --------
    >>> with local_cluster(1) as client:
    ...     client.submit(abs, -2).result()
    2
    """
    import dask
    import distributed

    # a free dashboard port: a second run beside the first, or another user's cluster, is no
    # clash
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        _preload_fork_server(preload)
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address=":0",
                                      silence_logs=logging.ERROR) as cluster, \
                distributed.Client(cluster) as client:
            yield client


@contextlib.contextmanager
def _client(distributed, address: str, timeout: float, preload: str | None = None):
    """A client of `address`: a new local cluster (closed afterwards) or a running scheduler."""
    if address.startswith(_LOCAL_PREFIX):
        with local_cluster(int(address.removeprefix(_LOCAL_PREFIX)), preload) as client:
            yield client
        return
    try:
        client = distributed.Client(address, timeout=timeout)
    except (OSError, TimeoutError) as error:
        raise ParameterError("scheduler", f"cannot reach the Dask scheduler at {address} "
                                          f"within {timeout} s ({error})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise ParameterError("scheduler", f"no Dask worker joined the scheduler at "
                                              f"{address} within {timeout} s") from None
        yield client


def _preload_fork_server(module: str | None) -> None:
    """Have the fork server that Dask's nannies fork their workers from import Dask and
    `module` once, when it starts (it is this process's only one, shared with the local
    pool: one started earlier keeps what it imported)."""
    from distributed.utils import get_mp_context

    get_mp_context()  # Dask sets its own list on its first call: now, not over ours later
    # One BLAS thread per worker, as the pool's fork server has it (named, not imported:
    # _pool imports this module) and as a Dask nanny's OMP_NUM_THREADS=1 is meant to.
    modules = ["transpec3d.pipeline._one_blas_thread", "distributed"] + ([module] if module
                                                                          else [])
    multiprocessing.get_context("forkserver").set_forkserver_preload(modules)


def _on_worker(task: Callable, job) -> tuple:
    """``(this Dask worker's address, task(job))``, the task's kernels on its own thread."""
    import distributed

    _kernels_on_one_thread()
    return distributed.get_worker().address, task(job)


def _kernels_on_one_thread() -> None:
    """Run the kernels of the task on the calling thread only (see the module's docstring;
    OpenCV's count is the whole worker's, whose every thread runs a task of its own)."""
    set_kernel_threads(1)


def _dashboard(client) -> str | None:
    """The dashboard's address, when the scheduler serves one (its plots need bokeh)."""
    services = client.scheduler_info().get("services", {})
    return client.dashboard_link if "dashboard" in services else None


def _refuse_unseen_paths(client, address: str, paths: Sequence) -> None:
    """Raise InputError for the first of `paths` that a worker of `client` does not see."""
    if not paths:
        return
    missing = client.run(_missing, [os.fspath(path) for path in paths])
    for worker, unseen in sorted(missing.items()):
        if unseen:
            raise InputError(unseen[0], f"not found on the Dask worker {worker} of {address}; "
                                        "the workers need a file system shared with this "
                                        "machine, under the same paths")


def _missing(paths: list[str]) -> list[str]:
    """Those of `paths` that this process (a worker) does not see as folders."""
    return [path for path in paths if not os.path.isdir(path)]
