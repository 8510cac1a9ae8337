"""Sensor2's active-stereo point cloud (projected pattern), as the real sensor delivers it.

A pattern projector makes every scattering surface matchable, so an active stereo sensor
measures diffuse surfaces and the background densely. What it cannot do is see
non-scattering surfaces: the pattern is seen on whatever diffuse surface the light path
ends on, and the sensor triangulates as if the path were straight. The model here follows
each left-camera ray's main branch (:func:`._render_kernel.trace_main_paths`):

- a ray ending directly on a diffuse surface gives its point (with noise along the ray),
  when the right camera sees the same point (no occlusion);
- on a translucent surface the pattern is blurred: points are noisier and half of them drop;
- thin films are seen through as if absent (they do not bend the light or hide the pattern);
- a ray that was refracted on its way (through glass or PMMA) reports the background
  it reached at the unfolded path length along the straight ray — a biased depth — and
  most such points are lost to the distorted pattern;
- a ray reflected by a mirror or metal gives an occasional phantom point behind the mirror
  (the virtual image of the pattern), never a point on the mirror itself;
- rays leaving the scene give nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from transpec3d.dataset.materials import CODE_OF_KIND
from transpec3d.geometry.transform import apply_transform
from transpec3d.sim._render_kernel import END_DIFFUSE, END_TRANSLUCENT, trace_main_paths
from transpec3d.sim.render import raw_camera_directions, sensor2_camera_poses
from transpec3d.sim.trace import (PackedScene, background_key, background_only, cast_rays,
                                  object_spheres, rays_near_objects)

NOISE_SIGMA_MM = 0.042          # sensor2 plane std. dev. of the paper (docs/design.md §5)
TRANSLUCENT_KEEP, TRANSLUCENT_NOISE_FACTOR = 0.5, 10.0
REFRACTED_KEEP, REFRACTED_NOISE_FACTOR = 0.3, 4.0
PHANTOM_KEEP = 0.05
OCCLUSION_TOLERANCE_MM = 0.5
_BACKGROUND_CACHE: dict[bytes, _BackgroundPaths] = {}


def active_stereo_cloud(packed: PackedScene, rig_truth, *, rng: np.random.Generator,
                        step: int = 2, noise_sigma_mm: float = NOISE_SIGMA_MM) -> np.ndarray:
    """Sensor2's projected-pattern point cloud of a scene, in frame s (mm).

    Parameters
    ----------
    packed : PackedScene
        The scene at sensor2's table angle (wcs).
    rig_truth : transpec3d.rig.model.Rig
        The true rig.
    rng : numpy.random.Generator
        Source of the noise and the dropouts.
    step : int
        One point per `step` × `step` pixels of the raw left image.
    noise_sigma_mm : float
        Noise along the viewing ray on diffuse surfaces (mm, standard deviation).

    Returns
    -------
    ndarray (N, 3)
        Points in sensor2's left camera frame s (mm).
    """
    background = _background_paths(packed, rig_truth, step)
    origin, directions, right_centre = background.origin, background.directions, \
        background.right_centre
    spheres = object_spheres(packed)
    near = rays_near_objects(spheres, origin, directions)
    paths = background.with_rays(np.flatnonzero(near),
                                 _main_paths(packed, origin, directions[near]))
    end_points, length, end_kind, n_refracted, n_mirrored = paths.arrays()
    n = directions.shape[0]
    keep_draw = rng.random(n)
    noise_draw = rng.standard_normal(n)

    direct = (n_refracted == 0) & (n_mirrored == 0)
    # where neither path can meet an object, what the right camera sees is the background's
    seen_by_right = background.seen_by_right.copy()
    candidates = np.flatnonzero(direct & ((end_kind == END_DIFFUSE)
                                          | (end_kind == END_TRANSLUCENT)))
    candidates = candidates[near[candidates]
                            | rays_near_objects(spheres, right_centre,
                                                end_points[candidates] - right_centre)]
    seen_by_right[candidates] = _visible_from(packed, right_centre, end_points[candidates])

    keep_probability = np.zeros(n)
    noise_factor = np.ones(n)
    on_diffuse = end_kind == END_DIFFUSE
    keep_probability[direct & on_diffuse & seen_by_right] = 1.0
    translucent = direct & (end_kind == END_TRANSLUCENT) & seen_by_right
    keep_probability[translucent] = TRANSLUCENT_KEEP
    noise_factor[translucent] = TRANSLUCENT_NOISE_FACTOR
    refracted = on_diffuse & (n_refracted > 0) & (n_mirrored == 0)
    keep_probability[refracted] = REFRACTED_KEEP
    noise_factor[refracted] = REFRACTED_NOISE_FACTOR
    keep_probability[on_diffuse & (n_mirrored > 0)] = PHANTOM_KEEP

    kept = keep_draw < keep_probability
    ranges = length[kept] + noise_sigma_mm * noise_factor[kept] * noise_draw[kept]
    points_wcs = origin + ranges[:, None] * directions[kept]
    return apply_transform(rig_truth.T_wcs_to_s, points_wcs)


@dataclass(frozen=True, eq=False)
class _Paths:
    """Main paths of N rays (:func:`._render_kernel.trace_main_paths`' outputs)."""

    end_points: np.ndarray
    length: np.ndarray
    end_kind: np.ndarray
    n_refracted: np.ndarray
    n_mirrored: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        return self.end_points, self.length, self.end_kind, self.n_refracted, self.n_mirrored

    def with_rays(self, index: np.ndarray, other: _Paths) -> _Paths:
        """These paths with those of rays `index` replaced by `other`'s."""
        arrays = [a.copy() for a in self.arrays()]
        for array, replacement in zip(arrays, other.arrays(), strict=True):
            array[index] = replacement
        return _Paths(*arrays)


@dataclass(frozen=True, eq=False)
class _BackgroundPaths(_Paths):
    """The paths of the left camera's rays (origin (3,), directions (N, 3), wcs) in the
    background alone, and whether the right camera (centre (3,)) sees where they end."""

    origin: np.ndarray = None
    directions: np.ndarray = None
    right_centre: np.ndarray = None
    seen_by_right: np.ndarray = None


def _main_paths(packed: PackedScene, origin: np.ndarray, directions: np.ndarray) -> _Paths:
    n = directions.shape[0]
    paths = _Paths(np.empty((n, 3)), np.empty(n), *(np.empty(n, dtype=np.int32)
                                                     for _ in range(3)))
    trace_main_paths(origin, np.ascontiguousarray(directions), packed.kind, packed.to_local,
                     packed.params, packed.material, packed.material_code,
                     packed.refractive_index, *paths.arrays())
    return paths


def _background_paths(packed: PackedScene, rig_truth, step: int) -> _BackgroundPaths:
    """Sensor2's rays (every `step`-th raw pixel) and their paths in the background alone;
    cached, since every scan of a capture has the same background and rays.

    A ray that meets no object's bounding sphere ends where it would without the objects
    (the kernels skip an object whose sphere a ray misses), so these paths are exact there.
    """
    calib = rig_truth.sensor2
    T_s_to_wcs = rig_truth.T_s_to_wcs
    right_centre = sensor2_camera_poses(rig_truth)[1][:3, 3]
    background = background_only(packed)
    key = background_key(background, calib.K1, calib.D1, calib.raw_size, step, T_s_to_wcs,
                         right_centre)
    paths = _BACKGROUND_CACHE.get(key)
    if paths is None:
        camera_directions = raw_camera_directions(calib.K1, calib.D1, calib.raw_size, step=step)
        directions = np.ascontiguousarray(camera_directions @ T_s_to_wcs[:3, :3].T)
        origin = np.ascontiguousarray(T_s_to_wcs[:3, 3])
        own = _main_paths(background, origin, directions)
        seen = np.zeros(directions.shape[0], dtype=bool)
        ends = np.flatnonzero((own.end_kind == END_DIFFUSE) | (own.end_kind == END_TRANSLUCENT))
        seen[ends] = _visible_from(background, right_centre, own.end_points[ends])
        for array in (*own.arrays(), directions, seen):
            array.setflags(write=False)
        paths = _BackgroundPaths(*own.arrays(), origin=origin, directions=directions,
                                 right_centre=right_centre, seen_by_right=seen)
        _BACKGROUND_CACHE.clear()
        _BACKGROUND_CACHE[key] = paths
    return paths


def _visible_from(packed: PackedScene, centre: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether each point (K, 3) is the first surface on the straight line from `centre`
    (thin films do not count: the pattern is seen through them)."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    offsets = points - centre
    distance = np.linalg.norm(offsets, axis=1)
    hits = cast_rays(packed, np.broadcast_to(centre, points.shape), offsets,
                     opaque_skip_codes=(CODE_OF_KIND["thin_film"],))
    return np.abs(hits.t - distance) < OCCLUSION_TOLERANCE_MM
