"""TMRP speed and memory on the paper's sizes: a 696 x 534 raster into 1680 x 1304, max filter.

Prints
- the load average (on a shared machine the wall times mostly say how busy it is);
- the median in-process time of :func:`transpec3d.raster.tmrp.tmrp` over several calls after
  the first (compiling or cache-loading) one, wall and CPU time (CPU time is what the kernel
  costs when other processes share the machine), with the default threads and with one;
- the whole ``transpec3d project`` process (PLY read, TMRP, PFM write): median wall time over
  several runs (bytecode and numba caches filled, as after a first run) and the peak RSS;
- the comparison with ``scipy.interpolate.griddata(..., method='linear')`` on the same points
  (run once): its time, the ratio, and how many pixels griddata fills that TMRP leaves empty
  (the gaps that Delaunay triangulation bridges: dropouts, the region behind the box).
"""

from __future__ import annotations

import compileall
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import transpec3d
from transpec3d.io.ply import write_ply
from transpec3d.raster._aot import tmrp_kernels
from transpec3d.raster.example import example_cloud
from transpec3d.raster.tmrp import tmrp

RASTER = (696, 534)
IMAGE = (1680, 1304)
CALLS = 9
PROCESS_RUNS = 5
TARGET_CALL_S = 0.040
TARGET_PROCESS_S = 0.40
TARGET_RSS_MB = 300
# What issue 18 measured: the call (default threads, one thread); the reference program's
# whole process.
ISSUE_CALL_S = 0.0577
ISSUE_ONE_THREAD_S = 0.0985
PLY2IMAGE_PROCESS_S = "0.69-1.2 s"

# Runs one command and prints its peak RSS in kB (ru_maxrss of the only child).
_RSS_WRAPPER = (
    "import resource, subprocess, sys; "
    "status = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode; "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(status)"
)


def in_process(cloud, shape):
    tmrp(cloud.positions, cloud.values, cloud.raster_index, shape, "max")  # compile or load
    walls, cpus = [], []
    for _ in range(CALLS):
        wall, cpu = time.perf_counter(), time.process_time()
        image = tmrp(cloud.positions, cloud.values, cloud.raster_index, shape, "max")
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return image, statistics.median(walls), statistics.median(cpus)


def whole_process(folder: Path):
    ply = folder / "example_cloud.ply"
    command = [str(Path(sys.executable).with_name("transpec3d")), "project", str(ply),
               "-W", str(IMAGE[0]), "-H", str(IMAGE[1]), "-o", str(folder / "out.pfm"),
               "--raster-filter", "max"]
    # The caches a process finds after its first run: numba's (JIT kernels only) and the
    # package's bytecode, written here explicitly because imports do not write it under
    # PYTHONDONTWRITEBYTECODE (every run would then compile the modules anew, ~40 ms).
    compileall.compile_dir(Path(transpec3d.__file__).parent, quiet=1)
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    walls, peaks_kb = [], []
    for _ in range(PROCESS_RUNS):
        start = time.perf_counter()
        result = subprocess.run([sys.executable, "-c", _RSS_WRAPPER, *command], check=True,
                                capture_output=True, text=True)
        walls.append(time.perf_counter() - start)
        peaks_kb.append(int(result.stdout.split()[-1]))
    return statistics.median(walls), max(peaks_kb) / 1024


def griddata_comparison(cloud, shape, tmrp_image):
    from scipy.interpolate import griddata

    rows, columns = np.mgrid[0:shape[0], 0:shape[1]]
    start = time.perf_counter()
    filled = griddata(cloud.positions, cloud.values, (columns, rows), method="linear")
    seconds = time.perf_counter() - start
    bridged = int(np.count_nonzero(~np.isnan(filled) & np.isnan(tmrp_image)))
    return seconds, bridged


def one_thread(cloud, shape):
    """in_process with the kernel on one thread (NUMBA_NUM_THREADS=1 for these calls)."""
    setting = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        return in_process(cloud, shape)
    finally:
        if setting is None:
            del os.environ["NUMBA_NUM_THREADS"]
        else:
            os.environ["NUMBA_NUM_THREADS"] = setting


def verdict(seconds: float, target: float) -> str:
    return "ok" if seconds <= target else "SLOW"


def main() -> int:
    print("load average: " + " ".join(f"{v:.1f}" for v in os.getloadavg())
          + f" on {os.cpu_count()} cores")
    cloud = example_cloud(raster=RASTER, image=IMAGE)
    shape = IMAGE[::-1]
    kernels = tmrp_kernels().__name__.rpartition("._")[2]
    print(f"example cloud: {len(cloud.values)} points on a {RASTER[0]}x{RASTER[1]} raster "
          f"-> {IMAGE[0]}x{IMAGE[1]}, max filter; kernels: {kernels}")
    image, wall, cpu = in_process(cloud, shape)
    valid = np.count_nonzero(~np.isnan(image))
    print(f"tmrp() median of {CALLS} calls: {wall * 1000:.1f} ms wall, {cpu * 1000:.1f} ms CPU; "
          f"issue 18: {ISSUE_CALL_S * 1000:.1f} ms (target <= {TARGET_CALL_S * 1000:.0f} ms) "
          f"{verdict(wall, TARGET_CALL_S)}; {100 * valid / image.size:.1f} % valid")
    _, one_wall, one_cpu = one_thread(cloud, shape)
    print(f"tmrp() on one thread, median of {CALLS} calls: {one_wall * 1000:.1f} ms wall, "
          f"{one_cpu * 1000:.1f} ms CPU; issue 18: {ISSUE_ONE_THREAD_S * 1000:.1f} ms")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_ply(folder / "example_cloud.ply", cloud.properties())
        process_wall, peak_mb = whole_process(folder)
    print(f"transpec3d project process, median of {PROCESS_RUNS}: {process_wall:.2f} s wall "
          f"(target <= {TARGET_PROCESS_S} s) {verdict(process_wall, TARGET_PROCESS_S)}; "
          f"ply2image {PLY2IMAGE_PROCESS_S}; peak RSS {peak_mb:.0f} MB "
          f"(target <= {TARGET_RSS_MB} MB)")

    griddata_seconds, bridged = griddata_comparison(cloud, shape, image)
    print(f"scipy griddata linear, once: {griddata_seconds:.2f} s = {griddata_seconds / wall:.0f}x "
          f"the TMRP call; it fills {bridged} pixels ({100 * bridged / image.size:.2f} %) that "
          "TMRP leaves empty")
    met = (wall <= TARGET_CALL_S and process_wall <= TARGET_PROCESS_S
           and peak_mb <= TARGET_RSS_MB)
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
