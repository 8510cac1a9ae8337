"""Speed of ``transpec3d annotate`` on a capture of the paper's size: 148 scenes, 1 037 image
sets (lightings), full resolution, every core (issue 18, target 1: <= 75 s, <= 1.5 GB peak
memory per worker; 151 s estimated at ``67d3911`` from 0.146 s per image set).

Simulating 148 full-resolution scenes would take 12-25 minutes (5-10 s each), so the capture
is made from copies: :data:`SOURCE_SCENES` distinct scenes with :data:`SOURCE_LIGHTINGS`
lightings are simulated once (``transpec3d.pipeline.simulate``, seed 0, imperfect rig) into
``bench_out/paper_scale_sources``, and ``bench_out/paper_scale_capture`` holds 148 scene
folders ``scene_000`` ... ``scene_147`` whose files are hard links to those of source scene
``i mod SOURCE_SCENES`` (no disk space of their own; a copy where the file system refuses a
link), with ``scene.yaml``'s ``lightings`` cut to :func:`lighting_counts` (147 scenes of 7,
one of 8: 1 037 in all). Both are kept for later runs. Annotating a scene costs the same
whether its files are another scene's copy: each copy is its own scene id, so the data set
(made empty before every run) has nothing to resume, which the script checks (148 scenes
annotated, none kept).

Prints, as medians over the runs (``annotate_capture`` alone, the capture check included):
the wall time beside the target and the estimate (with the load average: the machine is
shared, and wall time follows how much of the cores the others leave), the CPU seconds of the
worker processes (the measure that the others' load disturbs least), that figure over 2
cores and per image set beside :data:`CPU_TARGET_MS` (the CPU per image set that two free
cores turn into the target), the CPU seconds of this process (the capture check and the
manifest; the sampling's own left out), the wall-clock seconds and this process's CPU
seconds before the tasks go to the pool (the capture check, the rig, the manifest; the
pool's fork server imports meanwhile; the pool's start follows), the seconds per stage in
the workers summed over the scenes (wall clock in each worker: close to its CPU time unless
the machine is overloaded), the largest peak resident memory (``VmHWM``) of a worker and the
data set's size. CPU time and memory are sampled from ``/proc`` while the workers run (every
0.2 s; a worker's last 0.2 s can be missed), the processes below this one listed every second
(a listing reads every process's ``/proc`` entry, a few milliseconds on the shared machine,
which the two workers on two cores would lose every 0.2 s).

``--scenes N`` annotates the first N scenes of such a capture instead (their lightings as in
the full one, in ``bench_out/paper_scale_capture_<N>``), to try a change quickly: compare the
CPU per image set; the targets are the full capture's.

Usage: ``python benchmarks/bench_paper_scale.py [--runs N] [--workers N] [--scenes N]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import sys
import threading
import time
from pathlib import Path

# Before NumPy loads, as the annotate command does: this process checks the capture and
# drives the pool beside the workers, where a second BLAS thread only spins
import transpec3d.pipeline._one_blas_thread  # noqa: F401, I001
from transpec3d.io.yamlio import load_yaml, save_yaml
from transpec3d.pipeline.annotate import annotate_capture

from _captures import OUT, ensure_capture

SCENES = 148
IMAGE_SETS = 1037
SOURCE_SCENES = 10
SOURCE_LIGHTINGS = 8
TARGET_S = 75.0
#: The issue's estimate at 67d3911: 1 037 x 0.146 s.
ESTIMATE_S = 151.0
TARGET_PEAK_MB = 1536.0
#: CPU per image set at which two free cores annotate the paper's data set in TARGET_S.
CPU_TARGET_MS = 2 * 1000 * TARGET_S / IMAGE_SETS
_SAMPLE_S = 0.2
_LIST_S = 1.0


def lighting_counts(scenes: int = SCENES, image_sets: int = IMAGE_SETS) -> list[int]:
    """Lightings per scene: as even as they go, the larger counts first (sum `image_sets`)."""
    base, extra = divmod(image_sets, scenes)
    return [base + 1] * extra + [base] * (scenes - extra)


def ensure_copied_capture(sources: Path, folder: Path, counts: list[int]) -> Path:
    """The capture of ``len(counts)`` scenes made of links to the scenes of `sources`
    (see the module docstring), unless an earlier run left it complete."""
    marker = folder / f".complete-{len(counts)}-{sum(counts)}"
    if marker.is_file():
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for entry in sources.iterdir():
        if entry.name != "scenes" and not entry.name.startswith("."):
            _link_tree(entry, folder / entry.name)
    originals = sorted(p for p in (sources / "scenes").iterdir() if p.is_dir())
    for i, count in enumerate(counts):
        source = originals[i % len(originals)]
        target = folder / "scenes" / f"scene_{i:03d}"
        config = load_yaml(source / "scene.yaml")
        if count > len(config["lightings"]):
            raise ValueError(f"{source} has {len(config['lightings'])} lightings, not {count}")
        kept = {f"{side}_{k:02d}.png" for k in config["lightings"][:count]
                for side in ("left", "right")}
        _link_tree(source, target, keep=lambda path: path.parent.name != "sensor2"
                   or path.name in kept)
        save_yaml(target / "scene.yaml", {**config, "lightings": config["lightings"][:count]})
    marker.touch()
    return folder


def _link_tree(source: Path, target: Path, keep=lambda path: True) -> None:
    """Hard-link (or copy) the files of `source` that `keep` accepts to `target`."""
    if source.is_file():
        _link(source, target)
        return
    for path in sorted(source.rglob("*")):
        if path.is_file() and keep(path):
            (target / path.relative_to(source)).parent.mkdir(parents=True, exist_ok=True)
            _link(path, target / path.relative_to(source))


def _link(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


class WorkerUsage:
    """Largest ``VmHWM`` (MB) and CPU seconds of every descendant process seen while
    running, by pid, and the CPU seconds the sampling took (``own_cpu_seconds``)."""

    def __init__(self):
        self.peaks: dict[int, float] = {}
        self.cpu_seconds: dict[int, float] = {}
        self.own_cpu_seconds = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        pids, listed = [], -_LIST_S
        while not self._stop.wait(_SAMPLE_S):
            if time.monotonic() - listed >= _LIST_S:
                pids, listed = _descendants(os.getpid()), time.monotonic()
            for pid in pids:
                peak, cpu = _vm_hwm_mb(pid), _cpu_seconds(pid)
                if peak is not None:
                    self.peaks[pid] = max(peak, self.peaks.get(pid, 0.0))
                if cpu is not None:
                    self.cpu_seconds[pid] = max(cpu, self.cpu_seconds.get(pid, 0.0))
            self.own_cpu_seconds = time.thread_time()


class BeforeTheTasks:
    """A ``progress`` callback of ``annotate_capture`` that notes the wall-clock seconds since
    it was made and this process's CPU seconds when the tasks are about to be handed out."""

    def __init__(self):
        self._start = time.perf_counter()
        self.wall = self.cpu = float("nan")

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage.startswith("annotating "):
            self.wall, self.cpu = time.perf_counter() - self._start, _own_cpu_seconds()


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a process so far (``/proc/<pid>/stat``)."""
    try:
        with open(f"/proc/{pid}/stat") as file:
            fields = file.read().rpartition(")")[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _descendants(root: int) -> list[int]:
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as file:
                    parents[int(entry)] = int(file.read().rpartition(")")[2].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    found, frontier = [], [root]
    while frontier:
        children = [pid for pid, parent in parents.items() if parent in frontier]
        found += children
        frontier = children
    return found


def _vm_hwm_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as file:
            for line in file:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None, help="default: every core")
    parser.add_argument("--scenes", type=int, default=SCENES,
                        help=f"annotate the first N scenes only [{SCENES}]")
    args = parser.parse_args(argv)
    if not 1 <= args.scenes <= SCENES:
        parser.error(f"--scenes must be 1 to {SCENES}")
    sources = ensure_capture(OUT / "paper_scale_sources", SOURCE_SCENES, SOURCE_LIGHTINGS)
    counts = lighting_counts()[:args.scenes]
    suffix = "" if args.scenes == SCENES else f"_{args.scenes}"
    capture = ensure_copied_capture(sources, OUT / f"paper_scale_capture{suffix}", counts)
    rig = sources / "truth" / "rig.yaml"
    dataset = OUT / "paper_scale_dataset"

    walls, stages, peaks, loads, cpus, main_cpus, sizes = [], [], [], [], [], [], []
    befores = []
    for _ in range(args.runs):
        shutil.rmtree(dataset, ignore_errors=True)
        main_cpu = _own_cpu_seconds()
        before = BeforeTheTasks()
        with WorkerUsage() as usage:
            result = annotate_capture(capture, rig, dataset, workers=args.workers,
                                      progress=before)
        main_cpus.append(_own_cpu_seconds() - main_cpu - usage.own_cpu_seconds)
        befores.append((before.wall, before.cpu - main_cpu))
        loads.append(os.getloadavg()[0])
        assert len(result.annotated) == len(counts) and not result.skipped, "scenes were kept"
        workers = {int(name.split()[1]) for name in result.placement.tasks_per_worker}
        peaks.append(max(usage.peaks.get(pid, 0.0) for pid in workers))
        cpus.append(sum(usage.cpu_seconds.get(pid, 0.0) for pid in workers))
        walls.append(result.seconds["wall"])
        stages.append(result.seconds)
        sizes.append(sum(path.stat().st_size for path in dataset.rglob("*") if path.is_file()))

    wall = statistics.median(walls)
    peak = statistics.median(peaks)
    cpu_total = statistics.median(cpus)
    image_sets = sum(counts)
    cpu_ms = 1000 * cpu_total / image_sets
    print(f"{len(counts)} scenes, {image_sets} image sets, full resolution, "
          f"{len(workers)} worker(s), median of {args.runs} run(s) "
          f"(1-minute load average {', '.join(f'{load:.1f}' for load in loads)}):")
    if len(counts) == SCENES:
        print(f"  annotate  {wall:7.1f} s   (target <= {TARGET_S:.0f} s; estimate at 67d3911 "
              f"{ESTIMATE_S:.0f} s)  {'ok' if wall <= TARGET_S else 'SLOW'}")
    else:
        print(f"  annotate  {wall:7.1f} s   (the targets are the {SCENES} scenes')")
    print(f"  per image set {1000 * wall / image_sets:.0f} ms (146 ms at 67d3911)")
    print(f"  CPU of the workers {cpu_total:.0f} s ({cpu_ms:.0f} ms per image set; "
          f"<= {CPU_TARGET_MS:.0f} ms meets the target on 2 free cores), "
          f"{cpu_total / 2:.0f} s over 2 cores; this process {statistics.median(main_cpus):.1f} s "
          "(without the sampling)")
    print(f"  before the tasks go to the pool (the capture check, the rig, the manifest): "
          f"{statistics.median(wall for wall, _ in befores):.2f} s, this process's CPU "
          f"{statistics.median(cpu for _, cpu in befores):.2f} s")
    print(f"  peak memory per worker {peak:.0f} MB   (target <= {TARGET_PEAK_MB:.0f} MB)  "
          f"{'ok' if peak <= TARGET_PEAK_MB else 'HIGH'}")
    print(f"  data set {statistics.median(sizes) / 1e9:.2f} GB")
    names = [name for name in stages[0] if name != "wall"]
    cpu = {name: statistics.median(s.get(name, 0.0) for s in stages) for name in names}
    print(f"  wall seconds per stage in the workers (summed over scenes, median over runs; "
          f"{sum(cpu.values()):.0f} in all): " + ", ".join(
              f"{name} {seconds:.1f}" for name, seconds in
              sorted(cpu.items(), key=lambda item: -item[1])))
    fast = wall <= TARGET_S if len(counts) == SCENES else cpu_ms <= CPU_TARGET_MS
    return 0 if fast and peak <= TARGET_PEAK_MB else 1


def _own_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


if __name__ == "__main__":
    sys.exit(main())
