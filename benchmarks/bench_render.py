"""Speed of sensor2's renderer on a full-resolution (1616 × 1240) mixed scene.

Prints wall-clock and CPU seconds (all threads; on a busy machine the CPU time shows what
the wall time would be on idle cores), as medians over the runs, after the first call, which
loads the compiled kernels from numba's cache and is reported on its own:

- one stereo pair for one lighting (target <= 5 s, first call included);
- one stereo pair for seven lightings, and the cost of each lighting beyond the first
  (paths are traced once, only shadow rays and shading repeat per lighting);
- the active-stereo cloud (step 2) and camera3's image.

Usage: ``python benchmarks/bench_render.py [--runs N] [--scale F]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from transpec3d.sim.active_stereo import active_stereo_cloud
from transpec3d.sim.config import build_true_rig, default_sim_config
from transpec3d.sim.generator import generate_scene
from transpec3d.sim.render import emitter_positions, render_camera3, render_stereo_raw
from transpec3d.sim.trace import pack_scene

TARGET_PAIR_S = 5.0


def timed(function) -> tuple[float, float]:
    """Wall-clock and CPU seconds (all threads) of one call."""
    start, start_cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - start, time.process_time() - start_cpu


def median_of(function, runs: int) -> tuple[float, float]:
    wall, cpu = zip(*(timed(function) for _ in range(runs)), strict=True)
    return statistics.median(wall), statistics.median(cpu)


def line(label: str, seconds: tuple[float, float], note: str = "") -> str:
    return f"{label:<52}{seconds[0]:6.2f} s wall {seconds[1]:6.2f} s CPU {note}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--scale", type=float, default=1.0)
    args = parser.parse_args(argv)
    config = default_sim_config()
    rig = build_true_rig(config, args.scale)
    scene = generate_scene("bench", {"top": "mixed", "sub": "overlap_complex"},
                           np.random.default_rng(0), config, rig)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    emitters = emitter_positions(7, rig, np.random.default_rng(1))
    rng = np.random.default_rng(2)

    def pair(lightings):
        return lambda: render_stereo_raw(packed, rig, emitters[:lightings], rng=rng)

    first = timed(pair(1))
    one = median_of(pair(1), args.runs)
    seven = median_of(pair(7), args.runs)
    cloud = median_of(lambda: active_stereo_cloud(packed, rig, rng=rng), args.runs)
    camera3 = median_of(lambda: render_camera3(packed, rig, rng), args.runs)
    width, height = rig.sensor2.raw_size
    extra = ((seven[0] - one[0]) / 6, (seven[1] - one[1]) / 6)
    print(f"scene: {len(scene.objects)} objects, {len(packed.kind)} primitives, "
          f"{width}x{height} raw, {args.runs} runs (medians)")
    print(line("first pair, 1 lighting (kernels from numba's cache)", first,
               f"(target <= {TARGET_PAIR_S:.0f} s wall)"))
    print(line("pair, 1 lighting", one))
    print(line("pair, 7 lightings", seven))
    print(line("  each lighting beyond the first", extra))
    print(line("active-stereo cloud, step 2", cloud))
    print(line("camera3 image", camera3))
    return 0 if first[0] <= TARGET_PAIR_S or args.scale != 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
