"""Speed of sensor2's renderer on a full-resolution (1616 × 1240) mixed scene.

Prints, as medians over the runs (after the first call, which loads the compiled kernels
from numba's cache and is reported on its own):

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


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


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
    one = statistics.median(timed(pair(1)) for _ in range(args.runs))
    seven = statistics.median(timed(pair(7)) for _ in range(args.runs))
    cloud = statistics.median(timed(lambda: active_stereo_cloud(packed, rig, rng=rng))
                              for _ in range(args.runs))
    camera3 = statistics.median(timed(lambda: render_camera3(packed, rig, rng))
                                for _ in range(args.runs))
    width, height = rig.sensor2.raw_size
    print(f"scene: {len(scene.objects)} objects, {len(packed.kind)} primitives, "
          f"{width}x{height} raw, {args.runs} runs")
    print(f"first pair, 1 lighting (kernels loaded from cache): {first:6.2f} s "
          f"(target <= {TARGET_PAIR_S:.0f} s)")
    print(f"pair, 1 lighting:                                   {one:6.2f} s")
    print(f"pair, 7 lightings:                                  {seven:6.2f} s "
          f"({(seven - one) / 6:.2f} s per extra lighting)")
    print(f"active-stereo cloud, step 2:                        {cloud:6.2f} s")
    print(f"camera3 image:                                      {camera3:6.2f} s")
    return 0 if first <= TARGET_PAIR_S or args.scale != 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
