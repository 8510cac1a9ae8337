"""Speed of the virtual rig (``transpec3d simulate``).

Prints, as medians over the runs (after one warm-up that fills numba's cache):

- one full-resolution scene as ``simulate`` makes it — sensor1 cloud, one lighting pair of
  sensor2 images through the lens (blur, vignetting, gains), sensor2's active-stereo cloud
  and the truth (disparity both views, masks) — with the default rig's imperfections (the
  figure that counts) and with ``--ideal`` beside it; target <= 1.5 s (issue 18: 3.1 s at
  67d3911); wall and CPU seconds (all threads) per part, since on a shared machine the wall
  time mostly says how busy it is (the load average is printed). What the cameras see of
  the lab-fixed background is traced once per capture (in the warm-up here), as for every
  scene of a capture after its first; the first scene's figure, with that tracing, is
  printed beside;
- ``transpec3d simulate OUT --scenes 4 --lightings 3 --scale 0.5`` as a fresh process
  (imports, calibration scans, checkerboards, scenes, files) — target <= 60 s.

Usage: ``python benchmarks/bench_simulate.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Before NumPy loads, as every transpec3d command does (pipeline._one_blas_thread): moving a
# scene's active-stereo cloud ((N, 3) @ (3, 3)) cost 0.13 CPU-s on two BLAS threads, 0.01 on one
import transpec3d.pipeline._one_blas_thread  # noqa: F401, I001
import numpy as np

SCENE = "full-resolution scene"
COMMAND = "simulate --scenes 4 --lightings 3 --scale 0.5"
TARGETS_S = {SCENE: 1.5, COMMAND: 60.0}
#: Issue 18's figure for one full-resolution scene (s, at 67d3911, before the imperfections).
ISSUE_SCENE_S = 3.1


def one_scene_seconds(ideal: bool) -> dict[str, float]:
    """Wall and CPU time of each part of one full-resolution scene (seconds)."""
    from transpec3d.sim.active_stereo import active_stereo_cloud
    from transpec3d.sim.config import build_true_rig, merge_sim_config
    from transpec3d.sim.generator import generate_scenes
    from transpec3d.sim.lighting import emitter_positions
    from transpec3d.sim.render import LensEffects, render_stereo_raw
    from transpec3d.sim.thermal import scan_scene
    from transpec3d.sim.trace import pack_scene
    from transpec3d.sim.truth import scene_truth

    config = merge_sim_config({}, ideal=ideal)
    rig = build_true_rig(config)
    scene = generate_scenes(8, 0, config, rig)[7]  # mixed, overlap_complex: the busiest kind
    rng = np.random.default_rng(0)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    lens = LensEffects.from_config(config, rig)
    step = config["calibration"]["active_stereo_step"]
    parts = {
        "sensor1": lambda: scan_scene(scene, rig, config, rng),
        "sensor2 pair": lambda: render_stereo_raw(packed, rig, emitter_positions(1, rig, rng),
                                                  rng=rng, lens=lens),
        "active stereo": lambda: active_stereo_cloud(packed, rig, rng=rng, step=step),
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


def median_parts(runs: int, ideal: bool, *, first_scene: bool = False) -> dict[str, float]:
    """Median of each part's seconds over `runs` scenes; with `first_scene` each one is the
    first of a capture (nothing of the background traced yet)."""
    scenes = []
    for _ in range(runs):
        if first_scene:
            _forget_the_background()
        scenes.append(one_scene_seconds(ideal))
    return {key: statistics.median(s[key] for s in scenes) for key in scenes[0]}


def _forget_the_background() -> None:
    """Empty the simulator's per-capture caches of what its cameras see of the background."""
    from transpec3d.sim import active_stereo, render, truth

    for cache in (active_stereo._BACKGROUND_CACHE, render._SURFACE_CACHE, truth._VIEW_CACHE):
        cache.clear()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    print("load average: " + " ".join(f"{v:.1f}" for v in os.getloadavg())
          + f" on {os.cpu_count()} cores")
    one_scene_seconds(ideal=False)  # warm-up: compiles or loads the numba kernels
    rigs = {"default rig": median_parts(args.runs, ideal=False),
            "--ideal": median_parts(args.runs, ideal=True),
            "default rig, first scene": median_parts(args.runs, ideal=False, first_scene=True)}
    for rig, parts in rigs.items():
        print(f"{SCENE} ({rig}): " + ", ".join(f"{k} {v:.2f} s" for k, v in parts.items()))
    scene_s, ideal_s = rigs["default rig"]["total"], rigs["--ideal"]["total"]
    commands = [cli_seconds() for _ in range(args.runs)]
    first = rigs["default rig, first scene"]
    print(f"{SCENE}: median {scene_s:.2f} s wall, {rigs['default rig']['total (CPU)']:.2f} s "
          f"CPU (--ideal: {ideal_s:.2f} s wall, {rigs['--ideal']['total (CPU)']:.2f} s CPU; "
          f"a capture's first scene: {first['total']:.2f} s wall, {first['total (CPU)']:.2f} s "
          f"CPU) over {args.runs} runs; issue 18: {ISSUE_SCENE_S:.1f} s, today "
          f"{scene_s:.2f} s (target <= {TARGETS_S[SCENE]:.1f} s) {_verdict(scene_s, SCENE)}")
    command_s = statistics.median(commands)
    print(f"{COMMAND}: median {command_s:.2f} s over {args.runs} runs "
          f"(target <= {TARGETS_S[COMMAND]:.0f} s) {_verdict(command_s, COMMAND)}")
    return 0 if _verdict(scene_s, SCENE) == _verdict(command_s, COMMAND) == "ok" else 1


def _verdict(seconds: float, name: str) -> str:
    return "ok" if seconds <= TARGETS_S[name] else "SLOW"


if __name__ == "__main__":
    sys.exit(main())
