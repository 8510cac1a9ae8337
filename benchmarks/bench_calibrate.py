"""Speed of ``transpec3d calibrate`` (issue 18 target 2) and of the calibration fits.

``calibrate`` runs as a user runs it, a ``transpec3d calibrate CAPTURE -o rig.yaml`` process
(start-up, capture check, corner search and specimen fits on the process pool, stereo
calibration, bootstrap, rig file), on the demo's capture (``transpec3d demo``'s settings:
half-size images) and on a full-resolution one (the 20 × 6 capture bench_annotate shares),
both simulated once into ``bench_out/`` and reused. It prints the median wall time of
``--runs`` runs beside the target and the issue's "today" figure (exit status 1 if one is
missed), the CPU seconds of the process and of its pool's workers (sampled from ``/proc``
every 0.2 s: the measure the others' load disturbs least; a worker's last 0.2 s can be
missed) and the load average; then the last run's rig against the capture's true rig (the
demo's figures), which a faster calibration must leave as they are.

Then the median of several runs for: a RANSAC sphere fit on a 20 000-point ball cap with
1 % outliers; segmenting a 0.37 Mpx sensor1-sized cloud (background plane, base plate and
four hemispheres) into its spheres; and the turning axis through 18 ball centres.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from transpec3d.geometry.fit import fit_sphere
from transpec3d.geometry.segment import segment_spheres
from transpec3d.io.yamlio import load_yaml
from transpec3d.pipeline.demo import DemoParams, _volume_points
from transpec3d.rig.axis import turning_axis
from transpec3d.rig.rigfile import load_rig
from transpec3d.sim.truth_compare import rig_errors

from _captures import OUT, ensure_capture
from _timing import median_seconds
from bench_paper_scale import WorkerUsage

RUNS = 5
#: (name, target s, issue 18's "today" figure)
CAPTURES = {"demo": (8.0, "18.5-21.7 s (make demo's stage timing)"),
            "full": (20.0, "219 s under heavy load")}


def ball_cap(rng, centre, radius, count):
    directions = rng.normal(size=(count, 3))
    directions[:, 2] = -np.abs(directions[:, 2])  # the half facing a sensor at the origin
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    points = centre + radius * directions
    points += rng.normal(0.0, 0.02, points.shape)
    outliers = rng.random(count) < 0.01
    points[outliers] += rng.uniform(-3.0, 3.0, (outliers.sum(), 3))
    return points


def specimen_cloud(rng):
    """Background plane, plate and four hemisphere caps, about 370 000 points."""
    grid = np.stack(np.meshgrid(np.linspace(-150, 150, 500), np.linspace(-120, 120, 500)), -1)
    background = np.column_stack([grid.reshape(-1, 2), np.full(250000, 700.0)])
    plate_grid = np.stack(np.meshgrid(np.linspace(-70, 70, 300), np.linspace(-70, 70, 300)), -1)
    plate = np.column_stack([plate_grid.reshape(-1, 2), np.full(90000, 540.0)])
    centres = np.array([[-30.0, 31.0, 540.0], [31.0, 29.5, 540.0], [-28.5, -29.0, 540.0],
                        [30.5, -27.5, 540.0]])
    caps = [ball_cap(rng, c, 20.0, 8000) for c in centres]
    plate = plate[np.min(np.linalg.norm(plate[:, None, :2] - centres[None, :, :2], axis=2),
                         axis=1) > 20.0]
    points = np.vstack([background, plate, *caps])
    return points + rng.normal(0.0, 0.02, points.shape) * [0, 0, 1]


def capture_of(name: str) -> Path:
    if name == "demo":
        demo = DemoParams()
        return ensure_capture(OUT / "calibrate_demo_capture", demo.scenes, demo.lightings,
                              scale=demo.scale, seed=demo.seed)
    return ensure_capture(OUT / "annotate_capture", 20, 6)


def timed_calibrate(capture: Path, rig: Path) -> tuple[float, float]:
    """Wall seconds of one ``transpec3d calibrate`` process writing `rig`, and the CPU
    seconds of it and its descendants (the fork server and the pool's workers) sampled from
    ``/proc``."""
    with WorkerUsage() as usage:
        start = time.perf_counter()
        subprocess.run([str(Path(sys.executable).with_name("transpec3d")), "calibrate",
                        str(capture), "-o", str(rig), "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
    return wall, sum(usage.cpu_seconds.values())


def rig_against_truth(capture: Path, rig: Path) -> str:
    """The calibrated rig's errors against the capture's true rig, as the demo prints them
    (the end-to-end figures at table angle 0)."""
    errors = rig_errors(load_rig(rig), load_rig(capture / "truth" / "rig.yaml"),
                        _volume_points(load_yaml(capture / "capture.yaml")), 0.0)
    return (f"axis direction {errors['axis_direction_deg']:.4f}°, offset "
            f"{1000 * errors['axis_offset_mm']:.1f} µm, Δα {errors['delta_alpha_deg']:+.4f}°, "
            f"wcs in sensor1 {1000 * errors['wcs_gt_mm']:.1f} µm / {errors['wcs_gt_deg']:.4f}°, "
            f"in sensor2 {1000 * errors['wcs_s_mm']:.1f} µm / {errors['wcs_s_deg']:.4f}°, focal "
            f"{errors['focal_px']:+.3f} px, baseline {errors['baseline_mm']:+.4f} mm; end to end "
            f"|Δx| ≤ {errors['x_px']:.3f}, |Δy| ≤ {errors['y_px']:.3f}, "
            f"|Δd| ≤ {errors['disparity_px']:.3f} px")


def bench_capture(name: str, runs: int) -> bool:
    """Print one capture's figures; whether its target was met."""
    capture = capture_of(name)
    target, today = CAPTURES[name]
    with tempfile.TemporaryDirectory() as folder:
        rig = Path(folder) / "rig.yaml"
        walls, cpus = zip(*(timed_calibrate(capture, rig) for _ in range(runs)))
        against_truth = rig_against_truth(capture, rig)
    wall = statistics.median(walls)
    print(f"calibrate, {name} capture: {wall:6.1f} s wall (median of {runs}: "
          f"{', '.join(f'{w:.1f}' for w in walls)}), {statistics.median(cpus):.1f} CPU s "
          "(process and workers); "
          f"target <= {target:.0f} s {'met' if wall <= target else 'MISSED'}; "
          f"issue 18 today {today}; load average {os.getloadavg()[0]:.1f}", flush=True)
    print(f"  rig vs the true rig: {against_truth}", flush=True)
    return wall <= target


def bench_fits() -> None:
    rng = np.random.default_rng(0)
    cap = ball_cap(rng, np.array([0.0, 0.0, 500.0]), 15.0, 20000)
    sphere_ms = 1000 * median_seconds(lambda: fit_sphere(cap, ransac_threshold=0.1), RUNS)
    print(f"sphere fit, RANSAC, 20k points:         {sphere_ms:8.1f} ms")
    cloud = specimen_cloud(rng)
    segment_ms = 1000 * median_seconds(lambda: segment_spheres(cloud, 20.0, fit_threshold=0.1), 3)
    print(f"segment {len(cloud) / 1e3:.0f}k-point specimen cloud:    {segment_ms:8.1f} ms")
    angles = np.deg2rad(np.arange(0, 360, 20))
    centres = np.column_stack([50 * np.cos(angles), 50 * np.sin(angles), np.zeros(18)])
    axis_ms = 1000 * median_seconds(lambda: turning_axis(centres), RUNS)
    print(f"turning axis, 18 centres:               {axis_ms:8.1f} ms")


def main(argv=None) -> int:
    """Exit status 1 when a capture misses its target (``make bench`` names the script)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="calibrate runs per capture")
    parser.add_argument("--captures", nargs="*", choices=sorted(CAPTURES),
                        default=sorted(CAPTURES), help="which captures (default both)")
    parser.add_argument("--no-fits", action="store_true", help="skip the fit timings")
    args = parser.parse_args(argv)
    met = [bench_capture(name, args.runs) for name in args.captures]
    if not args.no_fits:
        bench_fits()
    return 0 if all(met) else 1


if __name__ == "__main__":
    sys.exit(main())
