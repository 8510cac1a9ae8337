"""Speed of the calibration fits on the sizes of a real capture.

Prints the median of several runs for: a RANSAC sphere fit on a 20 000-point ball cap with
1 % outliers; segmenting a 0.37 Mpx sensor1-sized cloud (background plane, base plate and
four hemispheres) into its spheres; and the turning axis through 18 ball centres.
"""

from __future__ import annotations

import numpy as np

from transpec3d.geometry.fit import fit_sphere
from transpec3d.geometry.segment import segment_spheres
from transpec3d.rig.axis import turning_axis

from _timing import median_seconds

RUNS = 5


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


def main() -> None:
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


if __name__ == "__main__":
    main()
