"""Analytic truth of a simulated scene in sensor2's rectified views (and camera3).

For every pixel centre of the rectified left (right) view a ray is cast from the camera
centre; the first surface it meets — every object treated as opaque, thin film included,
background included — gives the depth Z in the rectified left frame and the disparity
``d = x_l - x_r = f·B/Z - doffs`` (docs/design.md §4.6), which is where the matcher's left-view
(right-view) disparity should be. Pixels without a surface, or with ``d < 0``, are invalid
(NaN in memory, +inf in the PFM files).

Every scene of a capture has the same lab-fixed background and views: what each view sees of
the background alone is computed once, and per scene only the rays that may meet an object
(:func:`~transpec3d.sim.trace.rays_near_objects`) are cast; the others meet the background
first, so the maps are the same as casting every ray.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from transpec3d.io.atomic import write_text_atomic
from transpec3d.io.image import write_image
from transpec3d.io.pfm import write_pfm
from transpec3d.sim.trace import (PackedScene, background_key, background_only, camera_rays,
                                  cast_rays, object_spheres, rays_near_objects, remember)

#: What the views of a capture (sensor2's rectified left and right, camera3) see of its
#: background (:class:`_ViewHits`), per background and view.
_VIEW_CACHE: dict[bytes, _ViewHits] = {}
_VIEW_CACHE_SIZE = 3

TRUTH_README = """\
# Simulator truth

Written by `transpec3d simulate`; the virtual rig's analytic ground truth. Nothing here is
read by `calibrate` or `annotate`: it is what their output is checked against.

- `rig.yaml` — the true rig (same schema as `transpec3d calibrate` writes, plus `sensor1`
  and, with `--camera3`, `camera3`): true stereo calibration and rectification of sensor2,
  true turning axis, Δα, T_wcs_to_gt and T_wcs_to_s.
- `scenes/<id>/disp0.pfm` — left-view disparity (px, float32) in sensor2's rectified left
  image (`rect_size` of the rig file): for each pixel centre the ray's first surface hit,
  every object treated as opaque (thin film included) and the background plane included;
  `d = x_left - x_right = f·B/Z - doffs`. +inf where no surface is hit or d < 0.
- `scenes/<id>/disp1.pfm` — the same for the rectified right view (`x_left = x_right + d`).
- `scenes/<id>/instances.png` — 16-bit, rectified left view: 0 background or nothing,
  i ≥ 1 the i-th object of `scenes/<id>/scene.yaml` (`objects[i-1]`).
- `scenes/<id>/materials.png` — 8-bit, rectified left view: 0 background or nothing,
  1 diffuse, 2 transparent, 3 translucent, 4 specular, 5 metal, 6 thin_film.
- `scenes/<id>/depth_cam3.pfm` — with `--camera3` only: depth Z (mm, along camera3's
  optical axis) of the first surface hit per pixel of camera3's *undistorted* image
  (camera matrix K of `rig.yaml` camera3, no distortion), +inf where nothing is hit.

Pixel (0, 0)'s centre is at (0.0, 0.0). Disparity maps and masks are computed at the scene's
`table_angle_deg`; the sensor1 cloud `scenes/<id>/sensor1.ply` is at table angle 0.
"""


@dataclass(frozen=True, eq=False)
class SceneTruth:
    """Truth maps of one scene.

    Attributes
    ----------
    disp0, disp1 : float32 (H, W)
        Left- and right-view disparity in the rectified images (px), NaN invalid.
    instances : uint16 (H, W)
        Instance ids (1-based object index, 0 background/none), rectified left view.
    materials : uint8 (H, W)
        Material codes (0 background/none), rectified left view.
    primitives : int32 (H, W)
        Packed primitive index hit in the rectified left view (-1 none); kept in memory
        only, to tell smooth surface patches from edges.
    depth_cam3 : float32 (H3, W3) or None
        Camera3 depth (mm) in its undistorted image, NaN invalid.
    """

    disp0: np.ndarray
    disp1: np.ndarray
    instances: np.ndarray
    materials: np.ndarray
    primitives: np.ndarray
    depth_cam3: np.ndarray | None = None


def scene_truth(packed: PackedScene, rig, *, camera3: bool = False) -> SceneTruth:
    """Truth maps of a scene packed at its table angle (``pack_scene(scene, α, rig)``)."""
    calib = rig.sensor2
    width, height = calib.rect_size
    T_right_rect_to_wcs = rig.T_s_to_wcs @ calib.T_right_to_s @ calib.T_right_rect_to_right

    def disparity(points):
        return disparity_of_points(points, rig.T_wcs_to_s_rect, calib)

    key = (rig.T_wcs_to_s_rect, calib.focal, calib.baseline, calib.doffs)
    left = _view_hits(packed, calib.P1[:, :3], calib.rect_size, rig.T_s_rect_to_wcs, disparity,
                      key)
    right = _view_hits(packed, calib.P2[:, :3], calib.rect_size, T_right_rect_to_wcs,
                       disparity, key)
    on_object = left.instance > 0
    instances = np.where(on_object, left.instance, 0).astype(np.uint16).reshape(height, width)
    materials = np.where(on_object, left.code, 0).astype(np.uint8).reshape(height, width)
    depth = _camera3_depth(packed, rig) if camera3 else None
    return SceneTruth(disp0=left.value.reshape(height, width),
                      disp1=right.value.reshape(height, width), instances=instances,
                      materials=materials, primitives=left.primitive.reshape(height, width),
                      depth_cam3=depth)


def write_truth(folder: str | os.PathLike, truth: SceneTruth) -> None:
    """Write a scene's truth maps into `folder` (which must exist), each file atomically."""
    folder = Path(folder)
    write_pfm(folder / "disp0.pfm", truth.disp0)
    write_pfm(folder / "disp1.pfm", truth.disp1)
    write_image(folder / "instances.png", truth.instances)
    write_image(folder / "materials.png", truth.materials)
    if truth.depth_cam3 is not None:
        write_pfm(folder / "depth_cam3.pfm", truth.depth_cam3)


def write_truth_readme(folder: str | os.PathLike) -> None:
    """The README.md explaining the truth folder."""
    write_text_atomic(Path(folder) / "README.md", TRUTH_README)


def disparity_of_points(points_wcs: np.ndarray, T_wcs_to_s_rect: np.ndarray,
                        calib) -> np.ndarray:
    """Left-view disparity (px, float32) of wcs points (N, 3): ``f·B/Z - doffs``; NaN where
    the point is not in front of the camera or the disparity is negative."""
    depth = _depth_along(points_wcs, T_wcs_to_s_rect)
    with np.errstate(invalid="ignore", divide="ignore"):
        disparity = calib.focal * calib.baseline / depth - calib.doffs
    disparity[~(depth > 0) | ~(disparity >= 0)] = np.nan
    return disparity.astype(np.float32)


@dataclass(frozen=True, eq=False)
class _ViewHits:
    """The first surfaces of a pinhole view's rays (N,), pixel by pixel.

    Attributes
    ----------
    value : float32 (N,)
        What the view's `measure` makes of each hit point (NaN, or the measure of NaN points,
        where nothing is hit).
    primitive, instance, code : int32 (N,)
        As in :class:`~transpec3d.sim.trace.Hits`.
    """

    value: np.ndarray
    primitive: np.ndarray
    instance: np.ndarray
    code: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        return self.value, self.primitive, self.instance, self.code


@dataclass(frozen=True, eq=False)
class _BackgroundView(_ViewHits):
    """A view's rays (origin (3,), unit directions (N, 3), wcs) and their hits in the
    background alone (primitives numbered within the background)."""

    origin: np.ndarray = None
    directions: np.ndarray = None


def _view_hits(packed: PackedScene, K, size, T_cam_to_wcs, measure, measure_key) -> _ViewHits:
    """The first surfaces of a pinhole view (matrix `K`, `size`, pose) in `packed`, with
    ``measure(points (K, 3)) -> float32 (K,)`` of the hit points (`measure_key`: the arrays
    it depends on)."""
    background = _background_view(packed, K, size, T_cam_to_wcs, measure, measure_key)
    first = int(np.count_nonzero(packed.instance > 0))  # the background's rows come last
    primitive = np.where(background.primitive >= 0, background.primitive + first, -1)
    hits = _ViewHits(background.value.copy(), primitive.astype(np.int32),
                     background.instance.copy(), background.code.copy())
    near = np.flatnonzero(rays_near_objects(object_spheres(packed), background.origin,
                                            background.directions))
    found = cast_rays(packed, np.broadcast_to(background.origin, (near.size, 3)),
                      background.directions[near])
    for array, replacement in zip(hits.arrays(), (measure(found.points), found.primitive,
                                                  found.instance, found.code), strict=True):
        array[near] = replacement
    return hits


def _background_view(packed: PackedScene, K, size, T_cam_to_wcs, measure,
                     measure_key) -> _BackgroundView:
    """A view's rays and their hits in the background of `packed`; the last views are kept,
    since every scene of a capture is seen by the same ones in front of the same background
    (its rays cost as much as casting them)."""
    background = background_only(packed)
    key = background_key(background, K, size, T_cam_to_wcs, *measure_key)
    view = _VIEW_CACHE.get(key)
    if view is None:
        origins, directions = camera_rays(K, None, size, T_cam_to_wcs)
        hits = cast_rays(background, origins, directions)
        view = _BackgroundView(measure(hits.points), hits.primitive, hits.instance, hits.code,
                               origin=origins[0].copy(), directions=directions)
        for array in (*view.arrays(), view.origin, view.directions):
            array.setflags(write=False)
        remember(_VIEW_CACHE, key, view, _VIEW_CACHE_SIZE)
    return view


def _camera3_depth(packed: PackedScene, rig) -> np.ndarray:
    camera = rig.camera3
    T_cam3_to_wcs = rig.T_s_to_wcs @ camera.T_cam3_to_s
    T_wcs_to_cam3 = np.asarray(camera.T_s_to_cam3) @ rig.T_wcs_to_s

    def depth(points):
        return _depth_along(points, T_wcs_to_cam3).astype(np.float32)

    hits = _view_hits(packed, camera.K, camera.size, T_cam3_to_wcs, depth, (T_wcs_to_cam3,))
    width, height = camera.size
    return hits.value.reshape(height, width)


def _depth_along(points: np.ndarray, T_wcs_to_cam: np.ndarray) -> np.ndarray:
    """z coordinate (N,) of wcs points in a camera frame (one row of the transform; a full
    (N, 3) @ (3, 3) product is several times slower in NumPy)."""
    row = T_wcs_to_cam[2]
    return points[:, 0] * row[0] + points[:, 1] * row[1] + points[:, 2] * row[2] + row[3]
