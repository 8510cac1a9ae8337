"""A built-in raster point cloud for demos and benchmarks: no hardware or data files needed.

A raster sensor (the "reference sensor", pinhole, looking along +z) sees a tilted plane, a
sphere in front of it and a box overlapping both. Every raster pixel's ray is intersected
with the scene; the hit points are moved into a second camera 150 mm to the side that
looks at the same scene centre, projected into its image, and given a disparity-like value
``f · b / Z`` (a stereo baseline ``b`` of 60 mm). The parallax makes foreground and
background meet in some target pixels, which is what TMRP's reference filter is for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_PLANE_POINT = np.array([0.0, 0.0, 1000.0])  # mm, in the raster sensor's frame
_PLANE_NORMAL = np.array([0.25, 0.12, -1.0]) / np.linalg.norm([0.25, 0.12, -1.0])
_SPHERE_CENTRE = np.array([-90.0, 30.0, 860.0])
_SPHERE_RADIUS = 120.0
_BOX_LOW = np.array([10.0, -170.0, 760.0])
_BOX_HIGH = np.array([200.0, 40.0, 880.0])
_TARGET_OFFSET = np.array([150.0, 0.0, 0.0])  # target camera centre in the sensor frame
_STEREO_BASELINE = 60.0  # mm, makes the value a disparity in target pixels
_RASTER_HALF_FOV = np.radians(20.0)
_DROPOUT_FRACTION = 0.005
_DEPTH_NOISE = 0.02  # mm, standard deviation along the ray


@dataclass(frozen=True)
class RasterCloud:
    """A point cloud with raster indices, as TMRP consumes it.

    Attributes
    ----------
    positions : ndarray, shape (N, 2)
        Target image positions ``(x, y)`` in pixels.
    values : ndarray, shape (N,)
        Disparity-like values in pixels.
    raster_index : ndarray, shape (N, 2), int32
        Raster index ``(rx, ry)`` of each point.
    """

    positions: np.ndarray
    values: np.ndarray
    raster_index: np.ndarray

    def properties(self) -> dict[str, np.ndarray]:
        """The columns under ``ply2image``'s default PLY property names."""
        return {
            "x": self.positions[:, 0],
            "y": self.positions[:, 1],
            "z": self.values,
            "raster_x": self.raster_index[:, 0],
            "raster_y": self.raster_index[:, 1],
        }


def example_cloud(raster=(696, 534), image=(1680, 1304), seed=0) -> RasterCloud:
    """Generate the built-in example cloud.

    Parameters
    ----------
    raster : tuple of int
        Raster sensor size ``(width, height)``.
    image : tuple of int
        Target image size ``(width, height)``; the focal length scales with it so the
        scene fills the image.
    seed : int
        Seed of the dropouts and the depth noise.

    Returns
    -------
    RasterCloud
        About ``raster[0] * raster[1] * 0.995`` points.
    """
    rng = np.random.default_rng(seed)
    raster_width, raster_height = raster
    image_width, image_height = image
    focal = (raster_width / 2) / np.tan(_RASTER_HALF_FOV)
    rx, ry = np.meshgrid(np.arange(raster_width, dtype=np.int32),
                         np.arange(raster_height, dtype=np.int32))
    rx = rx.ravel()
    ry = ry.ravel()
    rays = np.stack([(rx - (raster_width - 1) / 2) / focal,
                     (ry - (raster_height - 1) / 2) / focal,
                     np.ones(rx.size)], axis=1)
    distance = np.minimum.reduce([_plane_hit(rays), _sphere_hit(rays), _box_hit(rays)])
    distance = distance + rng.normal(0.0, _DEPTH_NOISE, distance.size)
    keep = np.isfinite(distance) & (rng.random(distance.size) >= _DROPOUT_FRACTION)
    points = rays[keep] * distance[keep, None]

    # Target camera: 150 mm to the side, turned to look at the plane's centre point.
    forward = _PLANE_POINT - _TARGET_OFFSET
    forward /= np.linalg.norm(forward)
    right = np.cross([0.0, 1.0, 0.0], forward)
    right /= np.linalg.norm(right)
    R_sensor_to_target = np.stack([right, np.cross(forward, right), forward])
    in_target = (points - _TARGET_OFFSET) @ R_sensor_to_target.T
    target_focal = focal * image_width / raster_width
    depth = in_target[:, 2]
    positions = np.stack([target_focal * in_target[:, 0] / depth + (image_width - 1) / 2,
                          target_focal * in_target[:, 1] / depth + (image_height - 1) / 2],
                         axis=1)
    values = target_focal * _STEREO_BASELINE / depth
    return RasterCloud(positions, values, np.stack([rx[keep], ry[keep]], axis=1))


def _plane_hit(rays):
    """Ray parameter of the plane hit (the rays have z = 1, so it is the depth)."""
    return (_PLANE_POINT @ _PLANE_NORMAL) / (rays @ _PLANE_NORMAL)


def _sphere_hit(rays):
    a = np.einsum("ij,ij->i", rays, rays)
    b = rays @ _SPHERE_CENTRE
    c = _SPHERE_CENTRE @ _SPHERE_CENTRE - _SPHERE_RADIUS**2
    discriminant = b * b - a * c
    with np.errstate(invalid="ignore"):
        t = (b - np.sqrt(discriminant)) / a
    return np.where(discriminant >= 0, t, np.inf)


def _box_hit(rays):
    """Slab test against the axis-aligned box; entry parameter or inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = _BOX_LOW / rays
        t2 = _BOX_HIGH / rays
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_near <= t_far) & (t_far > 0), t_near, np.inf)
