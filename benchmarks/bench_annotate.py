"""Speed of ``transpec3d annotate`` on a 20-scene, 6-lighting capture at full resolution.

The capture is simulated once (``transpec3d.pipeline.simulate``, seed 0, scale 1.0) into
``bench_out/annotate_capture`` and reused by later runs; the true rig of its ``truth/``
folder is the rig file (annotation speed does not depend on where the rig came from).
Prints, as medians over the runs:

- a full annotation into an empty data set, every core (target <= 120 s), with the
  seconds per stage summed over the scenes (wall clock in the workers: their CPU time unless
  the machine is overloaded);
- resuming the finished data set (target <= 5 s).

With ``--accuracy`` it also calibrates the rig from the capture's calibration scans
(``transpec3d.pipeline.calibrate``), annotates with the calibrated rig and with the true
rig, and prints the ground truth against the simulator's analytic truth (object pixels
sensor1 saw, 2 px from silhouettes): median and 95th percentile |error| (targets 0.05 and
0.25 px), density (target >= 98 %), and ground-truth pixels on metal/thin film and on the
background (target 0); and what the occluder mask withheld (``withheld0.png``): pixels
truly on metal/thin film (wrong values it kept out) against object pixels sensor1 saw
(valid values it gave up). Then the calibrated-minus-true parameter errors and the error
budget by component (``_error_budget.py``): the same figures on :data:`BUDGET_SCENES`
scenes with each of the rig's components in turn made true.

The capture is simulated with the virtual rig's imperfections on (docs/design.md §5: table
repeatability and wobble, sensor1's material noise, bias and outliers, lens blur,
vignetting, gains, the room), against the wider bounds :data:`IMPERFECT_BOUNDS`. With
``--ideal`` it also simulates the same scenes on the ideal rig (``simulate --ideal``,
``bench_out/annotate_capture_ideal``) and prints its figures beside, against the ideal
pipeline's :data:`IDEAL_BOUNDS`.

With ``--images rectified,undistorted,raw`` (any combination; ``annotate --images``),
``--resolutions full,half,quarter`` and ``--clouds`` the full annotation writes those contents
(into ``bench_out/annotate_dataset_contents``), and is also timed with the default
(rectified images, full resolution, no clouds) in the same runs: the ratio of the medians has
the target <= 1.6, in wall time and in CPU time (this process's and its reaped children's:
all of it with ``--workers 1``, which runs the scenes in this process; the machine is shared,
and CPU time varies less with its load than wall time).

Usage: ``python benchmarks/bench_annotate.py [--runs N] [--scenes N] [--lightings N]
[--workers N] [--images KINDS] [--resolutions NAMES] [--clouds] [--accuracy] [--ideal]``.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import sys
import time
from pathlib import Path

# Before NumPy loads, as every transpec3d command does (cli.main): this process drives the
# pool beside the workers, as annotate's does
import transpec3d.pipeline._one_blas_thread  # noqa: F401, I001
from transpec3d.annotate.params import AnnotateParams
from transpec3d.pipeline.annotate import annotate_capture

from _captures import OUT, ensure_capture
from _error_budget import print_error_budget

TARGETS_S = {"annotate": 120.0, "resume": 5.0}
#: Largest ratio of the annotation time with --images to the rectified-only time.
IMAGES_RATIO_TARGET = 1.6
#: Bounds on median |error| (px), p95 |error| (px) and density of the ground truth. The
#: densities sit half a point below those the occluder mask (``--mask-occluders auto``) was
#: accepted at on these captures (98.50 % ideal, 97.21 % imperfect): it withholds object pixels
#: that metal or thin film may hide (printed below as "withheld"); 99 % / 98 % predate it.
IDEAL_BOUNDS = (0.05, 0.25, 0.98)
IMPERFECT_BOUNDS = (0.08, 0.40, 0.965)
#: Scenes of the error budget by component (``_error_budget.py``) after the accuracy.
BUDGET_SCENES = 3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--lightings", type=int, default=6)
    parser.add_argument("--accuracy", action="store_true")
    parser.add_argument("--ideal", action="store_true",
                        help="with --accuracy: also the ideal rig's figures")
    parser.add_argument("--images", default="rectified",
                        help="annotate --images, comma-separated [rectified]")
    parser.add_argument("--resolutions", default="full",
                        help="annotate --resolutions, comma-separated [full]")
    parser.add_argument("--clouds", action="store_true", help="annotate --clouds")
    parser.add_argument("--workers", type=int, default=None,
                        help="annotate --workers [every core]")
    args = parser.parse_args(argv)
    params = AnnotateParams(images=tuple(args.images.split(",")),
                            resolutions=tuple(args.resolutions.split(",")), clouds=args.clouds)
    capture = ensure_capture(OUT / "annotate_capture", args.scenes, args.lightings)
    rig = capture / "truth" / "rig.yaml"
    contents = params != AnnotateParams()
    dataset = OUT / ("annotate_dataset_contents" if contents else "annotate_dataset")

    def annotate(annotate_params):
        shutil.rmtree(dataset, ignore_errors=True)
        cpu = _cpu_seconds()
        result = annotate_capture(capture, rig, dataset, annotate_params, workers=args.workers)
        return result, _cpu_seconds() - cpu

    full, resume, stages, default, cpu, default_cpu = [], [], [], [], [], []
    for _ in range(args.runs):
        if contents:
            result, seconds = annotate(AnnotateParams())
            default.append(result.seconds["wall"])
            default_cpu.append(seconds)
        result, seconds = annotate(params)
        full.append(result.seconds["wall"])
        cpu.append(seconds)
        stages.append(result.seconds)
        start = time.perf_counter()
        again = annotate_capture(capture, rig, dataset, params, workers=args.workers)
        resume.append(time.perf_counter() - start)
        assert not again.annotated, "resume recomputed scenes"

    median = {"annotate": statistics.median(full), "resume": statistics.median(resume)}
    print(f"{args.scenes} scenes x {args.lightings} lightings, images {','.join(params.images)}"
          f", resolutions {','.join(params.resolutions)}, clouds {params.clouds}, workers "
          f"{args.workers or 'all'}, median of {args.runs} run(s):")
    for name, seconds in median.items():
        verdict = "ok" if seconds <= TARGETS_S[name] else "SLOW"
        print(f"  {name:9s} {seconds:7.2f} s   (target <= {TARGETS_S[name]:.0f} s)  {verdict}")
    print(f"  CPU       {statistics.median(cpu):7.2f} s")
    if default:
        for what, mine, theirs in (("wall", full, default), ("CPU", cpu, default_cpu)):
            ratio = statistics.median(mine) / statistics.median(theirs)
            verdict = "ok" if ratio <= IMAGES_RATIO_TARGET else "SLOW"
            print(f"  against the default contents, {what} ({statistics.median(theirs):.2f} s):"
                  f" {ratio:.2f}x   (target <= {IMAGES_RATIO_TARGET})  {verdict}")
    names = [name for name in stages[0] if name != "wall"]
    print("  wall seconds per stage in the workers (summed over scenes, median over runs): "
          + ", ".join(f"{name} {statistics.median(s.get(name, 0.0) for s in stages):.1f}"
                      for name in names))
    ok = all(median[name] <= TARGETS_S[name] for name in median)
    if args.accuracy:
        ok &= accuracy(capture, dataset)
    if args.accuracy and args.ideal:
        ideal = ensure_capture(OUT / "annotate_capture_ideal", args.scenes, args.lightings,
                               ideal=True)
        ideal_dataset = OUT / "annotate_dataset_ideal"
        if ideal_dataset.exists():
            shutil.rmtree(ideal_dataset)
        annotate_capture(ideal, ideal / "truth" / "rig.yaml", ideal_dataset)
        ok &= accuracy(ideal, ideal_dataset, IDEAL_BOUNDS)
    return 0 if ok else 1


def _cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended."""
    return sum(usage.ru_utime + usage.ru_stime for usage in (
        resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)))


def accuracy(capture: Path, dataset_true_rig: Path, bounds=IMPERFECT_BOUNDS) -> bool:
    """Print the ground truth against the truth, with the calibrated and the true rig."""
    from transpec3d.pipeline.calibrate import calibrate_capture
    from transpec3d.pipeline.demo import compare_with_truth
    from transpec3d.rig.rigfile import load_rig

    rig_path = OUT / f"{capture.name}_rig.yaml"
    start = time.perf_counter()
    calibrated = calibrate_capture(capture, out=rig_path).rig
    print(f"calibrated the rig in {time.perf_counter() - start:.0f} s")
    dataset = OUT / f"{capture.name}_dataset_calibrated"
    annotate_capture(capture, rig_path, dataset)
    ok = True
    max_median, max_p95, min_density = bounds
    print(f"{capture.name}:")
    for name, folder, calib in (("calibrated rig", dataset, calibrated.sensor2),
                                ("true rig", dataset_true_rig,
                                 load_rig(capture / "truth" / "rig.yaml").sensor2)):
        pooled, per_scene = compare_with_truth(capture, folder, calib)
        median, p95 = pooled.quantile(0.5), pooled.quantile(0.95)
        print(f"  {name}: {pooled.scored} scored px, median |error| {median:.4f} px "
              f"(<= {max_median}), p95 {p95:.4f} px (<= {max_p95}), density "
              f"{100 * pooled.density:.2f} % (>= {100 * min_density:g}), "
              f"all object pixels sensor1 saw "
              f"{100 * pooled.object_with_gt / max(pooled.object_pixels, 1):.2f} %, "
              f"GT on metal/thin film {pooled.leaks_invisible} px, on background "
              f"{pooled.leaks_background} px")
        on_unmeasured, on_seen = withheld_breakdown(folder, per_scene)
        print(f"    withheld as possibly hidden: {on_unmeasured} px truly on metal/thin film, "
              f"{on_seen} px on object surfaces sensor1 saw and the camera sees")
        ok &= median <= max_median and p95 <= max_p95 and pooled.density >= min_density
    print_error_budget(capture, calibrated, load_rig(capture / "truth" / "rig.yaml"),
                       BUDGET_SCENES)
    return ok


def withheld_breakdown(dataset: Path, per_scene) -> tuple[int, int]:
    """Withheld pixels (2 px from silhouettes) on metal/thin film, and on object pixels
    that sensor1 saw, summed over the scenes of :func:`compare_with_truth`."""
    import numpy as np

    from transpec3d.dataset.layout import scene_dir
    from transpec3d.dataset.materials import THERMALLY_BLIND
    from transpec3d.sim.truth_compare import away_from_silhouettes
    from transpec3d.io.image import read_image

    on_unmeasured = on_seen = 0
    for entry, (truth, instances, materials, seen, _) in per_scene:
        path = scene_dir(dataset, entry.id) / "withheld0.png"
        if not path.is_file():
            continue
        withheld = read_image(path) == 255
        interior = away_from_silhouettes(instances, np.isfinite(truth), 2)
        unmeasured = np.isin(materials, THERMALLY_BLIND)
        on_unmeasured += int(np.count_nonzero(withheld & interior & unmeasured))
        on_seen += int(np.count_nonzero(withheld & interior & (instances > 0) & ~unmeasured
                                        & seen))
    return on_unmeasured, on_seen


if __name__ == "__main__":
    sys.exit(main())
