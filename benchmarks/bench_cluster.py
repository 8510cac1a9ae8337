"""``annotate --scheduler``: the overhead of Dask against the local pool, and the scaling.

The workload is the issue's 40 scenes as a data set is made of them: full resolution and 7
lightings per scene (the paper's captures average 7), 280 image sets. The earlier default, 2
lightings at half size (80 small image sets, 8.2 s with the pool on a quiet 2-core
machine), measured mostly the fixed costs a run pays once (a LocalCluster of 2 took 3.8 s
to start there) rather than the work a cluster is for. The capture,
``bench_out/cluster_capture_x<scale>``, is made of hard links to the 10 scenes of 8
lightings that bench_paper_scale simulates once (seed 0, imperfect rig,
``bench_out/paper_scale_sources``; at another ``--scale`` its own sources), scene ``i`` a
copy of source ``i mod 10`` under its own id, cut to ``--lightings``; its true rig is the rig
file. Each run annotates it, into an empty data set every time, these ways, interleaved so
that a change in the machine's load hits all alike:

- the local pool of 2 workers;
- ``dask-local:2`` and ``dask-local:1`` (a ``distributed.LocalCluster`` of 2 or 1 worker
  processes, its start-up and shut-down included: what a user of the option waits for);
- ``tcp://`` to a cluster of 2 and to one of 1 worker process, started before the way
  (untimed) with its workers' kernels loaded (as a running ``dask scheduler`` with its
  workers has them after its first work; set up as ``dask-local``) and closed after it, so
  that no idle cluster ticks beside the other ways: the tasks on Dask alone;
- one worker in this process (``--workers 1``), its kernels on every core as by default, and
  the same with its kernels on one thread.

Each way is timed in wall-clock seconds and in CPU seconds (user + system of this process
and of every process below it, polled: the workers, the fork server, the cluster; and of
this process alone: the client, with a LocalCluster's scheduler and nannies), and the
load average is read before each run. Prints the medians, the ratios Dask / pool (target
<= 1.10), the speed-ups from 1 to 2 workers (target >= 1.7) and checks that the Dask data
sets are byte for byte the pool's.

What "1 -> 2 workers" measures, so that it is the workers' scaling and nothing else:

- **Dask**: ``tcp`` to the running cluster of 1 worker over the one of 2. A LocalCluster's
  start-up (a scheduler, nannies, workers: seconds, paid once per run whatever the work)
  would otherwise count as if it were work that did not scale; ``dask-local:1 -> 2`` is
  printed too, start-up included, beside the start-up itself.
- **The pool**: its one worker on one kernel thread (numba's and OpenCV's, as a Dask task's
  kernels run on their task's one thread: a worker's threads are its cores) over the pool of
  2 (whose workers run theirs on their share of the cores: one thread each). By default
  ``--workers 1`` means one process, not one core: its TMRP and numba loops run on every
  core and keep part of the second busy, so that speed-up (printed too) is bounded by 2
  cores over the cores one worker already uses, not by how the workers scale.
  The one-thread run changes only this benchmark's process, not the default path (whose
  workers keep their kernels on every core when they are alone).

Both 1-worker runs leave this process's own work (the capture check, the manifest) beside
the worker, as a real run has it. On a loaded machine the wall-clock ratios mostly measure
the other processes; the CPU seconds much less so.

Usage: ``python benchmarks/bench_cluster.py [--runs 3] [--scenes 40] [--lightings 7]
[--scale 1]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import statistics
import threading
import time
from pathlib import Path

import psutil  # a dependency of Dask's distributed

# Before NumPy loads, as the annotate command does: the one-worker ways run in this process
import transpec3d.pipeline._one_blas_thread  # noqa: F401, I001
from transpec3d.dataset.layout import sha256_file
from transpec3d.pipeline import _dask
from transpec3d.pipeline.annotate import annotate_capture, compile_kernels

from _captures import OUT, ensure_capture
from bench_paper_scale import SOURCE_LIGHTINGS, SOURCE_SCENES, ensure_copied_capture

TARGETS = {"dask_over_pool": 1.10, "speed_up_1_to_2": 1.7}
#: Seconds between two polls of the processes' CPU times (a worker's last ones are lost).
POLL_S = 0.1
#: Seconds between two listings of the processes below this one.
DISCOVER_S = 1.0


def tree(root: Path) -> dict:
    """Every file below `root` with its SHA-256 (a data set at full size is gigabytes)."""
    return {str(p.relative_to(root)): sha256_file(p) for p in sorted(root.rglob("*"))
            if p.is_file()}


def ensure_bench_capture(scenes: int, lightings: int, scale: float) -> Path:
    """The capture of `scenes` scenes of `lightings` lightings at `scale`, linked to
    :data:`~bench_paper_scale.SOURCE_SCENES` simulated ones (see the module docstring)."""
    # at full size the sources are bench_paper_scale's: the same scenes, simulated once
    sources = OUT / ("paper_scale_sources" if scale == 1 else f"cluster_sources_x{scale:g}")
    ensure_capture(sources, SOURCE_SCENES, SOURCE_LIGHTINGS, scale=scale)
    return ensure_copied_capture(sources, OUT / f"cluster_capture_x{scale:g}",
                                 [lightings] * scenes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--lightings", type=int, default=7,
                        choices=range(1, SOURCE_LIGHTINGS + 1))
    parser.add_argument("--scale", type=float, default=1.0)
    args = parser.parse_args(argv)
    capture = ensure_bench_capture(args.scenes, args.lightings, args.scale)
    rig = capture / "truth" / "rig.yaml"
    timings, startups = time_ways(capture, rig, args.runs, {
        "pool of 2": {"workers": 2}, "dask-local:2": {"scheduler": "dask-local:2"},
        "tcp, running": {"running": 2}, "tcp, running 1": {"running": 1},
        "1 worker": {"workers": 1}, "1 worker, 1 thread": {"workers": 1, "one_thread": True},
        "dask-local:1": {"scheduler": "dask-local:1"}})
    pool_tree = tree(OUT / "cluster_dataset_pool_of_2")
    identical = all(pool_tree == tree(OUT / f"cluster_dataset_{name}")
                    for name in ("dask_local_2", "tcp_running", "tcp_running_1",
                                 "1_worker_1_thread", "dask_local_1"))
    wall = {way: statistics.median(t["wall"] for t in runs) for way, runs in timings.items()}
    cpu = {way: statistics.median(t["cpu"] for t in runs) for way, runs in timings.items()}
    own = {way: statistics.median(t["own"] for t in runs) for way, runs in timings.items()}
    loads = [t["load"] for runs in timings.values() for t in runs]
    print(f"{args.scenes} scenes x {args.lightings} lightings at scale {args.scale}, "
          f"median of {args.runs} run(s), {os.cpu_count()} cores, load average (1 min) "
          f"{min(loads):.1f}-{max(loads):.1f} before the runs:")
    for way in timings:
        print(f"  {way:18s} wall {wall[way]:7.2f} s   CPU {cpu[way]:7.2f} s   of which this "
              f"process {own[way]:5.2f} s")
    print(f"  a LocalCluster started in {statistics.median(startups[2]):.2f} s (2 workers), "
          f"{statistics.median(startups[1]):.2f} s (1 worker), once per dask-local run")
    verdicts = {}
    for key, label, slow, fast in (("dask_over_pool", "dask-local:2 / pool", "dask-local:2",
                                    "pool of 2"),
                                   ("running_over_pool", "tcp running / pool", "tcp, running",
                                    "pool of 2")):
        verdicts[key] = wall[slow] / wall[fast] <= TARGETS["dask_over_pool"]
        print(f"  {label:19s} wall {wall[slow] / wall[fast]:.3f}, CPU "
              f"{cpu[slow] / cpu[fast]:.3f}  (target <= 1.10)  "
              f"{'ok' if verdicts[key] else 'SLOW'}")
    for key, label, one, two in (("speed_up_1_to_2", "pool: 1 -> 2", "1 worker, 1 thread",
                                  "pool of 2"),
                                 ("dask_speed_up_1_to_2", "dask running: 1 -> 2",
                                  "tcp, running 1", "tcp, running")):
        verdicts[key] = wall[one] / wall[two] >= TARGETS["speed_up_1_to_2"]
        print(f"  {label:22s} {wall[one] / wall[two]:.2f}x  (target >= 1.7x)  "
              f"{'ok' if verdicts[key] else 'SLOW'}; CPU {cpu[one]:.1f} -> {cpu[two]:.1f} s")
    for label, one, two, why in (
            ("pool, every thread", "1 worker", "pool of 2",
             "its one worker's kernels on every core"),
            ("dask-local: 1 -> 2", "dask-local:1", "dask-local:2",
             "a LocalCluster's start-up in each")):
        print(f"  {label:22s} {wall[one] / wall[two]:.2f}x  ({why}); "
              f"CPU {cpu[one]:.1f} -> {cpu[two]:.1f} s")
    print(f"  Dask data sets byte-identical to the pool's: {identical}")
    return 0 if identical and all(verdicts.values()) else 1


@contextlib.contextmanager
def running_cluster(workers: int):
    """A LocalCluster of `workers` single-threaded workers, set up as ``dask-local`` is, its
    workers' kernels loaded as a running cluster's are after its first work:
    ``(its address, seconds it took to start)``."""
    start = time.perf_counter()
    with _dask.local_cluster(workers, preload="transpec3d.pipeline.annotate") as client:
        client.wait_for_workers(workers)
        startup = time.perf_counter() - start
        client.run(compile_kernels)
        yield client.scheduler.address, startup


@contextlib.contextmanager
def kernels_on_one_thread():
    """Inside, this process's kernels (numba's loops, TMRP, OpenCV) run on one thread, as a
    Dask task's do (``_dask._kernels_on_one_thread``); their thread counts restored after."""
    import cv2
    import numba

    threads, cv2_threads = numba.get_num_threads(), cv2.getNumThreads()
    _dask._kernels_on_one_thread()
    try:
        yield
    finally:
        numba.set_num_threads(threads)
        cv2.setNumThreads(cv2_threads)


def time_ways(capture: Path, rig: Path, runs: int, ways: dict) -> tuple[dict, dict]:
    """Each way's annotation per run, interleaved: ``({way: [{"wall", "cpu", "own",
    "load"}, ...]}, {workers: [start-up seconds of each running cluster]})``.

    A way with ``"running": N`` annotates over ``tcp://`` on a cluster of N workers started
    before it (untimed) and closed after it, so that no idle cluster (its scheduler's and
    workers' ticks, heartbeats and monitors: 0.03 CPU-s a second for the two of the earlier
    benchmark) runs beside the other ways.
    """
    timings = {way: [] for way in ways}
    startups: dict = {}
    for _ in range(runs):
        for way, options in ways.items():
            dataset = OUT / f"cluster_dataset_{re.sub('[^a-z0-9]+', '_', way)}"
            if dataset.exists():
                shutil.rmtree(dataset)
            options = dict(options)
            threads = (kernels_on_one_thread() if options.pop("one_thread", False)
                       else contextlib.nullcontext())
            running = options.pop("running", None)
            with (running_cluster(running) if running else contextlib.nullcontext((None, 0))
                  ) as (address, startup):
                if running:
                    options["scheduler"] = address
                    startups.setdefault(running, []).append(startup)
                load = os.getloadavg()[0]
                with cpu_seconds() as cpu, threads:
                    start = time.perf_counter()
                    annotate_capture(capture, rig, dataset, **options)
                    wall = time.perf_counter() - start
            timings[way].append({"wall": wall, "cpu": cpu["all"], "own": cpu["own"],
                                 "load": load})
            print(f"  {way:18s} wall {wall:7.2f} s   CPU {cpu['all']:7.2f} s   this process "
                  f"{cpu['own']:5.2f} s   load {load:.1f}", flush=True)
    return timings, startups


@contextlib.contextmanager
def cpu_seconds():
    """Yield a dict that gets, when the block ends, the CPU seconds (user + system) spent
    inside it: ``"all"`` by this process and the processes below it (those alive before
    included), ``"own"`` by this process alone (the client, and a LocalCluster's scheduler
    and nannies, which run in it), both less what the polls cost.

    The processes below are listed every :data:`DISCOVER_S` (listing them reads every
    process's /proc entry: about 3 ms on the shared machine) and their times read every
    :data:`POLL_S` (0.2 ms): polled at once every 0.1 s, the polls took 3-5 % of a core,
    which a run of two workers on two cores loses and a run of one does not.
    """
    me = psutil.Process()
    below: dict = {}
    seen: dict = {}
    polling = [0.0]

    def poll(discover: bool) -> None:
        start = time.thread_time()
        if discover:
            with contextlib.suppress(psutil.Error):
                for process in me.children(recursive=True):
                    with contextlib.suppress(psutil.Error):
                        below.setdefault((process.pid, process.create_time()), process)
        for key, process in below.items():
            with contextlib.suppress(psutil.Error):
                times = process.cpu_times()
                seen[key] = times.user + times.system
        polling[0] += time.thread_time() - start

    def own() -> float:
        times = me.cpu_times()
        return times.user + times.system

    poll(True)
    before, own_before = dict(seen), own()
    polling[0] = 0.0
    stop = threading.Event()

    def keep_polling() -> None:
        last = time.monotonic()
        while not stop.wait(POLL_S):
            discover = time.monotonic() - last >= DISCOVER_S
            last = time.monotonic() if discover else last
            poll(discover)

    poller = threading.Thread(target=keep_polling, daemon=True)
    poller.start()
    seconds: dict = {}
    try:
        yield seconds
    finally:
        stop.set()
        poller.join()
        poll(True)
        seconds["own"] = own() - own_before - polling[0]
        seconds["all"] = seconds["own"] + sum(value - before.get(key, 0.0)
                                              for key, value in seen.items())


if __name__ == "__main__":
    raise SystemExit(main())
