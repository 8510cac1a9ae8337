"""Ray casting against a packed analytic scene, and the rays of the rig's cameras.

:func:`pack_scene` turns a :class:`~transpec3d.sim.scene.Scene` at a table angle into flat
arrays in wcs (objects moved by the table motion ``M(α)`` about the true axis, the
background left where it is), which the numba kernels of :mod:`._trace_kernel` read;
:func:`cast_rays` finds the first surface each ray meets; :func:`camera_rays` makes one ray
per pixel centre of a raw (distorted) or a rectified camera.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import cv2
import numpy as np

from transpec3d.geometry.transform import invert_transform
from transpec3d.rig.chain import table_motion
from transpec3d.sim._trace_kernel import (  # noqa: F401  (first_hit is part of the API)
    cast_rays_kernel, first_hit, rays_near_spheres, transform_directions)
from transpec3d.sim.scene import SHAPE_PARAMS, Material, Scene, SceneObject

#: Columns of the packed ``params``: shape, primitive bounds, object bounds and end.
PARAMS_COLUMNS = SHAPE_PARAMS + 4 + 5
#: Objects' bounding spheres grow by this (relative, and mm) in the test of which rays may
#: meet them: far beyond rounding, so the test never misses a ray the kernels would trace.
NEAR_MARGIN = 1e-6

__all__ = ["Hits", "PackedScene", "background_key", "background_only", "camera_rays",
           "cast_rays", "first_hit", "object_spheres", "pack_scene", "pack_objects",
           "pixel_directions", "rays_near_objects"]


@dataclass(frozen=True, eq=False)
class PackedScene:
    """A scene at one table angle as flat arrays in wcs, for the numba kernels.

    Attributes
    ----------
    kind : int32 (M,)
        Primitive kinds (``SPHERE`` … ``PLANE``).
    to_local : float64 (M, 4, 4)
        World (wcs) to primitive-local transforms.
    params : float64 (M, 13)
        Shape parameters (``[:, :4]``), world bounding spheres of the primitives
        (``[:, 4:8]``) and of whole objects (``[:, 8:13]``, see :mod:`._trace_kernel`).
    material : int32 (M,)
        Row of each primitive in the material table below.
    instance : int32 (M,)
        1-based index of the primitive's object in ``object_ids``; 0 for the background.
    to_object : float64 (M, 4, 4)
        World to the primitive's object frame, which turns with the object (texture
        coordinates stick to the surface).
    materials : tuple of Material
        The material table.
    material_code, refractive_index, albedo, texture_seed, texture_scale_mm, roughness,
    absorption_per_mm : ndarray (K,)
        The material table as arrays (codes int32, seeds int64, the rest float64).
    object_ids : tuple of str
        Catalog id of each instance 1, 2, ….
    table_angle_deg : float
        The table angle the objects were turned to.
    motion : float64 (4, 4)
        The table motion ``M(α)`` in wcs.
    """

    kind: np.ndarray
    to_local: np.ndarray
    params: np.ndarray
    material: np.ndarray
    instance: np.ndarray
    to_object: np.ndarray
    materials: tuple[Material, ...]
    material_code: np.ndarray
    refractive_index: np.ndarray
    albedo: np.ndarray
    texture_seed: np.ndarray
    texture_scale_mm: np.ndarray
    roughness: np.ndarray
    absorption_per_mm: np.ndarray
    object_ids: tuple[str, ...]
    table_angle_deg: float
    motion: np.ndarray


@dataclass(frozen=True, eq=False)
class Hits:
    """First hits of N rays.

    Attributes
    ----------
    t : float64 (N,)
        Ray parameter (mm along unit directions); inf where the ray hit nothing.
    points : float64 (N, 3)
        Hit points in wcs; NaN on a miss.
    normals : float64 (N, 3)
        Unit normals out of the material; 0 on a miss.
    primitive : int32 (N,)
        Packed primitive index; -1 on a miss.
    instance : int32 (N,)
        Object instance (1-based), 0 for the background, -1 on a miss.
    material : int32 (N,)
        Row in the packed material table; -1 on a miss.
    code : int32 (N,)
        Material code (1 diffuse … 6 thin_film); 0 on a miss.
    """

    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    primitive: np.ndarray
    instance: np.ndarray
    material: np.ndarray
    code: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Boolean (N,): the ray hit a surface."""
        return self.primitive >= 0


def pack_scene(scene: Scene, table_angle_deg: float, rig_truth) -> PackedScene:
    """Pack `scene` with its objects turned to `table_angle_deg` (degrees).

    Parameters
    ----------
    scene : Scene
    table_angle_deg : float
        0 for sensor1's scan, ``scene.table_angle_deg`` for sensor2's images.
    rig_truth : transpec3d.rig.model.Rig
        The true rig; its turning axis moves the objects. The background is lab-fixed.
    """
    motion = table_motion(rig_truth.axis.point, rig_truth.axis.direction, table_angle_deg)
    return pack_objects(scene.objects, scene.background, motion,
                        table_angle_deg=float(table_angle_deg))


def pack_objects(objects: list[SceneObject], background: SceneObject | None,
                 motion: np.ndarray, *, table_angle_deg: float = 0.0) -> PackedScene:
    """Pack objects moved by `motion` (4, 4, wcs) and an unmoved `background`.

    The building block of :func:`pack_scene`; specimens use it directly.
    """
    placed = [(obj, motion @ obj.pose, index) for index, obj in enumerate(objects, start=1)]
    if background is not None:
        placed.append((background, background.pose, 0))
    materials: list[Material] = []
    rows = []
    for obj, T_object_to_wcs, instance in placed:
        if obj.material not in materials:
            materials.append(obj.material)
        material_row = materials.index(obj.material)
        T_wcs_to_object = invert_transform(T_object_to_wcs)
        spheres = []
        for primitive in obj.primitives:
            T_local_to_wcs = T_object_to_wcs @ primitive.pose
            centre, radius = primitive.bounding_sphere()
            spheres.append((T_object_to_wcs[:3, :3] @ centre + T_object_to_wcs[:3, 3], radius))
            shape = list(primitive.params) + [0.0] * (SHAPE_PARAMS - len(primitive.params))
            rows.append([primitive.kind, invert_transform(T_local_to_wcs),
                         shape + [*spheres[-1][0], radius] + [0.0] * 5, material_row,
                         instance, T_wcs_to_object])
        if obj.primitives:
            first = len(rows) - len(obj.primitives)
            rows[first][2][8:] = [*_enclosing_sphere(spheres), float(len(rows))]
    count = len(rows)

    def column(i, dtype, shape):
        return np.array([row[i] for row in rows], dtype=dtype).reshape((count, *shape))

    def table(attribute, dtype):
        return np.array([getattr(m, attribute) for m in materials], dtype=dtype)

    return PackedScene(
        kind=column(0, np.int32, ()), to_local=column(1, float, (4, 4)),
        params=column(2, float, (PARAMS_COLUMNS,)), material=column(3, np.int32, ()),
        instance=column(4, np.int32, ()), to_object=column(5, float, (4, 4)),
        materials=tuple(materials), material_code=table("code", np.int32),
        refractive_index=table("refractive_index", float), albedo=table("albedo", float),
        texture_seed=table("texture_seed", np.int64),
        texture_scale_mm=table("texture_scale_mm", float),
        roughness=table("roughness", float),
        absorption_per_mm=table("absorption_per_mm", float),
        object_ids=tuple(obj.id for obj in objects), table_angle_deg=float(table_angle_deg),
        motion=np.asarray(motion, dtype=float))


def _enclosing_sphere(spheres) -> tuple[float, float, float, float]:
    """A sphere (cx, cy, cz, radius) around bounding spheres; radius 0 when one of them is
    unbounded."""
    if any(radius <= 0 for _, radius in spheres):
        return 0.0, 0.0, 0.0, 0.0
    centres = np.array([centre for centre, _ in spheres])
    radii = np.array([radius for _, radius in spheres])
    low = np.min(centres - radii[:, None], axis=0)
    middle = (low + np.max(centres + radii[:, None], axis=0)) / 2
    return (*middle.tolist(), float(np.max(np.linalg.norm(centres - middle, axis=1) + radii)))


def background_only(packed: PackedScene) -> PackedScene:
    """`packed` without its objects (the background's rows come last).

    The background is lab-fixed: every scene of a capture has the same one, so what a
    camera's rays meet in it can be traced once (:func:`background_key`) and reused for
    the rays that meet no object (:func:`rays_near_objects`).
    """
    first = int(np.count_nonzero(packed.instance > 0))
    params = packed.params[first:].copy()
    params[params[:, 11] > 0, 12] -= first  # object ends index the remaining rows
    return replace(packed, kind=packed.kind[first:], to_local=packed.to_local[first:],
                   params=params, material=packed.material[first:],
                   instance=packed.instance[first:], to_object=packed.to_object[first:],
                   object_ids=())


def background_key(background: PackedScene, *arrays) -> bytes:
    """A digest of a background (:func:`background_only`) and of `arrays` (a camera's
    parameters), the key of what is traced once per background and camera."""
    material = background.material
    tables = (background.material_code, background.refractive_index, background.albedo,
              background.texture_seed, background.texture_scale_mm, background.roughness,
              background.absorption_per_mm)
    return hashlib.blake2b(b"".join(
        np.ascontiguousarray(a, dtype=float).tobytes()
        for a in (background.kind, background.to_local, background.params,
                  background.to_object, *(table[material] for table in tables),
                  *arrays))).digest()


def remember(cache: dict, key, value, size: int):
    """Store `value` under `key` in `cache`, first dropping the oldest entries so that it
    holds at most `size`; returns `value`. The caches of what a capture's fixed cameras and
    background give every scene alike.

    Examples
    --------
    >>> cache = {}
    >>> [remember(cache, key, key * 10, 2) for key in (1, 2, 3)]
    [10, 20, 30]
    >>> sorted(cache)
    [2, 3]
    """
    while len(cache) >= size:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def object_spheres(packed: PackedScene) -> np.ndarray | None:
    """Bounding spheres (G, 4) of the objects, rows ``(cx, cy, cz, radius)`` (each object's
    first row holds its sphere); None when an object is unbounded.

    Examples
    --------
    >>> from transpec3d.sim.scene import SceneObject, Material, sphere
    >>> ball = SceneObject("b", "ball", Material("m", "diffuse"), (sphere(5.0),))
    >>> object_spheres(pack_objects([ball], None, np.eye(4))).tolist()
    [[0.0, 0.0, 0.0, 5.0]]
    """
    objects = packed.instance > 0
    first_rows = np.flatnonzero(objects & (np.diff(packed.instance, prepend=-1) != 0))
    spheres = packed.params[first_rows, 8:12]
    return None if np.any(spheres[:, 3] <= 0) else np.ascontiguousarray(spheres)


def rays_near_objects(spheres: np.ndarray | None, origin: np.ndarray,
                      directions: np.ndarray) -> np.ndarray:
    """Boolean (N,): the ray from `origin` (3,) along each direction (N, 3) may meet an
    object of bounding `spheres` (:func:`object_spheres`; None: every ray may).

    A ray outside this set meets what it would meet in the background alone: the kernels
    skip an object whose sphere a ray misses.
    """
    if spheres is None:
        return np.ones(directions.shape[0], dtype=bool)
    near = np.empty(directions.shape[0], dtype=bool)
    rays_near_spheres(np.ascontiguousarray(origin, dtype=float),
                      np.ascontiguousarray(directions, dtype=float), spheres, NEAR_MARGIN,
                      near)
    return near


def cast_rays(packed: PackedScene, origins: np.ndarray, directions: np.ndarray, *,
              t_min: float = 0.0, opaque_skip_codes=()) -> Hits:
    """First surface hit of each ray.

    Parameters
    ----------
    packed : PackedScene
    origins, directions : ndarray (N, 3)
        Rays in wcs; directions are normalised here, so ``t`` is in mm.
    t_min : float
        Ignore hits closer than this (mm).
    opaque_skip_codes : iterable of int
        Material codes whose surfaces the rays pass through unseen (sensor2's projected
        pattern is seen through thin film, code 6).

    Returns
    -------
    Hits
    """
    origins = np.ascontiguousarray(origins, dtype=float).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=float).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ")
    skip = np.isin(packed.material_code[packed.material], list(opaque_skip_codes))
    kept = np.flatnonzero(~skip).astype(np.int32)
    params = packed.params[kept]
    if skip.any():  # object ends now count kept rows only
        params[:, 12] = np.searchsorted(kept, params[:, 12])
    n = origins.shape[0]
    t, points, normals = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    primitive, material, instance, code = (np.empty(n, dtype=np.int32) for _ in range(4))
    cast_rays_kernel(origins, directions, float(t_min), packed.kind[kept],
                     np.ascontiguousarray(packed.to_local[kept]),
                     np.ascontiguousarray(params), kept, packed.material,
                     packed.instance, packed.material_code, t, points, normals, primitive,
                     material, instance, code)
    return Hits(t=t, points=points, normals=normals, primitive=primitive, instance=instance,
                material=material, code=code)


def camera_rays(K: np.ndarray, D, size, T_cam_to_wcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One ray per pixel centre of a camera, in wcs, row by row (index ``y * W + x``).

    Parameters
    ----------
    K : ndarray (3, 3)
        Camera matrix of the image; for a rectified view ``P[:, :3]`` (P1 or P2).
    D : array-like or None
        Distortion coefficients of a raw camera (OpenCV order), undistorted iteratively;
        None for a pinhole camera (a rectified view, sensor1's raster), whose rays are
        ``K⁻¹ · (x, y, 1)``.
    size : (W, H)
        Image size (px). Pixel (0, 0)'s centre is at (0.0, 0.0).
    T_cam_to_wcs : ndarray (4, 4)
        Pose of the camera in wcs; for a rectified view that of the rectified camera
        (``Rig.T_s_rect_to_wcs``).

    Returns
    -------
    origins, directions : ndarray (W·H, 3)
        The camera centre repeated, and unit directions.
    """
    width, height = (int(v) for v in size)
    xs, ys = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    directions = pixel_directions(K, D, np.column_stack([xs.ravel(), ys.ravel()]),
                                  np.asarray(T_cam_to_wcs, dtype=float)[:3, :3])
    origins = np.empty_like(directions)
    origins[:] = np.asarray(T_cam_to_wcs, dtype=float)[:3, 3]
    return origins, directions


def pixel_directions(K: np.ndarray, D, pixels: np.ndarray,
                     R_cam_to_wcs: np.ndarray | None = None) -> np.ndarray:
    """Unit ray directions (N, 3) of pixel positions (N, 2) (px) of a camera, rotated by
    `R_cam_to_wcs` (3, 3; none by default); `K`, `D` as in :func:`camera_rays`. Each
    pixel's ray depends on that pixel alone.

    Examples
    --------
    >>> pixel_directions(np.eye(3), None, np.array([[0.0, 0.0]])).tolist()
    [[0.0, 0.0, 1.0]]
    """
    K = np.asarray(K, dtype=float)
    pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
    R_cam_to_wcs = np.eye(3) if R_cam_to_wcs is None else np.asarray(R_cam_to_wcs, dtype=float)
    if D is None:
        # pixel -> camera ray (K⁻¹) -> wcs
        matrix = R_cam_to_wcs @ np.linalg.inv(K)
        plane = pixels
    else:
        coefficients = np.asarray(D, dtype=float).ravel()
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)
        plane = cv2.undistortPointsIter(pixels.reshape(-1, 1, 2), K, coefficients, None, None,
                                        criteria).reshape(-1, 2).astype(float)
        matrix = R_cam_to_wcs
    directions = np.empty((len(plane), 3))
    transform_directions(np.ascontiguousarray(plane), np.ascontiguousarray(matrix), directions)
    return directions
