"""Speed of ``transpec3d annotate`` on a 20-scene, 6-lighting capture at full resolution.

The capture is simulated once (``transpec3d.pipeline.simulate``, seed 0, scale 1.0) into
``bench_out/annotate_capture`` and reused by later runs; the true rig of its ``truth/``
folder is the rig file (annotation speed does not depend on where the rig came from).
Prints, as medians over the runs:

- a full annotation into an empty data set, every core (target <= 120 s), with the CPU
  seconds per stage summed over the scenes;
- resuming the finished data set (target <= 5 s).

Usage: ``python benchmarks/bench_annotate.py [--runs N] [--scenes N] [--lightings N]``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import time
from pathlib import Path

from transpec3d.pipeline.annotate import annotate_capture

TARGETS_S = {"annotate": 120.0, "resume": 5.0}
OUT = Path(__file__).resolve().parents[1] / "bench_out"


def ensure_capture(folder: Path, scenes: int, lightings: int) -> Path:
    """Simulate the benchmark capture unless an earlier run left a matching one."""
    marker = folder / f".complete-{scenes}x{lightings}"
    if marker.is_file():
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    from transpec3d.pipeline.simulate import simulate_capture

    start = time.perf_counter()
    simulate_capture(folder, scenes=scenes, lightings=lightings, seed=0, scale=1.0)
    print(f"simulated the capture in {time.perf_counter() - start:.0f} s (once)", flush=True)
    marker.touch()
    return folder


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--lightings", type=int, default=6)
    args = parser.parse_args(argv)
    capture = ensure_capture(OUT / "annotate_capture", args.scenes, args.lightings)
    rig = capture / "truth" / "rig.yaml"
    dataset = OUT / "annotate_dataset"

    full, resume, stages = [], [], []
    for _ in range(args.runs):
        if dataset.exists():
            shutil.rmtree(dataset)
        result = annotate_capture(capture, rig, dataset)
        full.append(result.seconds["wall"])
        stages.append(result.seconds)
        start = time.perf_counter()
        again = annotate_capture(capture, rig, dataset)
        resume.append(time.perf_counter() - start)
        assert not again.annotated, "resume recomputed scenes"

    median = {"annotate": statistics.median(full), "resume": statistics.median(resume)}
    print(f"{args.scenes} scenes x {args.lightings} lightings, full resolution, "
          f"median of {args.runs} run(s):")
    for name, seconds in median.items():
        verdict = "ok" if seconds <= TARGETS_S[name] else "SLOW"
        print(f"  {name:9s} {seconds:7.2f} s   (target <= {TARGETS_S[name]:.0f} s)  {verdict}")
    names = [name for name in stages[0] if name != "wall"]
    print("  CPU seconds per stage (summed over scenes, median over runs): " + ", ".join(
        f"{name} {statistics.median(s.get(name, 0.0) for s in stages):.1f}" for name in names))
    return 0 if all(median[name] <= TARGETS_S[name] for name in median) else 1


if __name__ == "__main__":
    sys.exit(main())
