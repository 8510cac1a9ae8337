"""Speed of the virtual rig (``transpec3d simulate``).

Prints, as medians over the runs (after one warm-up that fills numba's cache):

- one full-resolution scene: sensor1 cloud, one lighting pair of sensor2 images, and the
  truth (disparity both views, masks) — target <= 10 s; wall and CPU seconds (all threads)
  per part, since on a shared machine the wall time mostly says how busy it is;
- ``transpec3d simulate OUT --scenes 4 --lightings 3 --scale 0.5`` as a fresh process
  (imports, calibration scans, checkerboards, scenes, files) — target <= 60 s.

Usage: ``python benchmarks/bench_simulate.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGETS_S = {"full-resolution scene": 10.0, "simulate --scenes 4 --lightings 3 --scale 0.5": 60.0}


def one_scene_seconds() -> dict[str, float]:
    """Wall time of each part of one full-resolution scene (seconds)."""
    from transpec3d.sim.config import build_true_rig, default_sim_config
    from transpec3d.sim.generator import generate_scenes
    from transpec3d.sim.lighting import emitter_positions
    from transpec3d.sim.render import render_stereo_raw
    from transpec3d.sim.thermal import scan_scene
    from transpec3d.sim.trace import pack_scene
    from transpec3d.sim.truth import scene_truth

    config = default_sim_config()
    rig = build_true_rig(config)
    scene = generate_scenes(8, 0, config, rig)[7]  # mixed, overlap_complex: the busiest kind
    rng = np.random.default_rng(0)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    parts = {
        "sensor1": lambda: scan_scene(scene, rig, config, rng),
        "sensor2 pair": lambda: render_stereo_raw(packed, rig, emitter_positions(1, rig, rng),
                                                  rng=rng),
        "truth": lambda: scene_truth(packed, rig),
    }
    times = {}
    for name, work in parts.items():
        wall, cpu = time.perf_counter(), time.process_time()
        work()
        times[name] = time.perf_counter() - wall
        times[f"{name} (CPU)"] = time.process_time() - cpu
    times["total"] = sum(times[name] for name in parts)
    times["total (CPU)"] = sum(times[f"{name} (CPU)"] for name in parts)
    return times


def cli_seconds() -> float:
    """Wall time of the quick simulate command in a fresh process (seconds)."""
    out = Path(tempfile.mkdtemp(prefix="bench_simulate_"))
    try:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c",
                        "import sys; from transpec3d.cli import main; sys.exit(main(sys.argv[1:]))",
                        "simulate", str(out / "capture"), "--scenes", "4", "--lightings", "3",
                        "--scale", "0.5", "--quiet"], check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    one_scene_seconds()  # warm-up: compiles or loads the numba kernels
    scenes = [one_scene_seconds() for _ in range(args.runs)]
    parts = {key: statistics.median(s[key] for s in scenes) for key in scenes[0]}
    print("full-resolution scene: " + ", ".join(f"{k} {v:.2f} s" for k, v in parts.items()))
    commands = [cli_seconds() for _ in range(args.runs)]
    results = {"full-resolution scene": parts["total"],
               "simulate --scenes 4 --lightings 3 --scale 0.5": statistics.median(commands)}
    failed = False
    for name, seconds in results.items():
        verdict = "ok" if seconds <= TARGETS_S[name] else "SLOW"
        failed |= verdict != "ok"
        print(f"{name}: median {seconds:.2f} s over {args.runs} runs "
              f"(target <= {TARGETS_S[name]:.0f} s) {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
