"""Numba kernels of the ray caster: the first hit of a ray with a set of packed primitives.

A packed primitive ``i`` has a ``kind`` (see :mod:`transpec3d.sim.scene`), a world-to-local
transform ``to_local[i]`` (4, 4, rigid) and ``params[i]`` (13,): the shape parameters in
``params[i, :4]``, a world-frame bounding sphere ``(cx, cy, cz, radius)`` of the primitive
in ``params[i, 4:8]`` (radius <= 0: unbounded), and on the first primitive of each object
the bounding sphere of the whole object in ``params[i, 8:12]`` with the index of the first
primitive after the object in ``params[i, 12]`` (radius 0 on the other rows), so that a ray
far from an object skips all its primitives at once. Ray parameters ``t`` are in units of
the direction's length (mm for unit directions). Normals point out of the material.

The tests take scalars and index arrays in place, never slices: a slice is an array whose
reference count each call updates, per primitive and ray.

The simulator's kernels (here, in :mod:`._render_kernel` and :mod:`..lighting`) are compiled
with numba's ``error_model="numpy"``: a float division by zero gives inf or NaN instead of
being checked for at every division and raised. Under the default model any such division
would have raised, so every result that model gives is the same bit for bit.
"""

from __future__ import annotations

import math

from numba import njit, prange

_SPHERE, _CONE, _DISC, _BOX, _PLANE = 0, 1, 2, 3, 4
_MISS = (math.inf, 0.0, 0.0, 0.0)


@njit(cache=True, error_model="numpy")
def _quadratic_roots(a, b, c):
    """Real roots (small, large) of ``a t² + 2 b t + c = 0``; NaN when there are none."""
    if abs(a) < 1e-14:
        if abs(b) < 1e-300:
            return math.nan, math.nan
        root = -c / (2.0 * b)
        return root, root
    disc = b * b - a * c
    if disc < 0.0:
        return math.nan, math.nan
    q = -(b + math.copysign(math.sqrt(disc), b))
    if q == 0.0:
        return 0.0, 0.0
    t1 = q / a
    t2 = c / q
    if t1 > t2:
        return t2, t1
    return t1, t2


@njit(cache=True, error_model="numpy")
def _sphere(r, sign, z_cut, _, ox, oy, oz, dx, dy, dz, t_min, t_max):
    t1, t2 = _quadratic_roots(dx * dx + dy * dy + dz * dz, ox * dx + oy * dy + oz * dz,
                              ox * ox + oy * oy + oz * oz - r * r)
    for t in (t1, t2):
        if t_min < t < t_max and oz + t * dz >= z_cut:
            s = sign / r
            return t, s * (ox + t * dx), s * (oy + t * dy), s * (oz + t * dz)
    return _MISS


@njit(cache=True, error_model="numpy")
def _cone(r0, r1, height, sign, ox, oy, oz, dx, dy, dz, t_min, t_max):
    slope = (r1 - r0) / height
    q = r0 + slope * oz
    qd = slope * dz
    t1, t2 = _quadratic_roots(dx * dx + dy * dy - qd * qd, ox * dx + oy * dy - q * qd,
                              ox * ox + oy * oy - q * q)
    for t in (t1, t2):
        if t_min < t < t_max:
            z = oz + t * dz
            if 0.0 <= z <= height:
                x = ox + t * dx
                y = oy + t * dy
                nz = -slope * (r0 + slope * z)
                norm = math.sqrt(x * x + y * y + nz * nz)
                if norm > 0.0:
                    s = sign / norm
                    return t, s * x, s * y, s * nz
    return _MISS


@njit(cache=True, error_model="numpy")
def _disc(r_inner, r_outer, nz, _, ox, oy, oz, dx, dy, dz, t_min, t_max):
    if dz == 0.0:
        return _MISS
    t = -oz / dz
    if t_min < t < t_max:
        x = ox + t * dx
        y = oy + t * dy
        rho2 = x * x + y * y
        if r_inner * r_inner <= rho2 <= r_outer * r_outer:
            return t, 0.0, 0.0, nz
    return _MISS


@njit(cache=True, error_model="numpy")
def _plane(half_x, half_y, nz, _, ox, oy, oz, dx, dy, dz, t_min, t_max):
    if dz == 0.0:
        return _MISS
    t = -oz / dz
    if t_min < t < t_max:
        if half_x > 0.0 and abs(ox + t * dx) > half_x:
            return _MISS
        if half_y > 0.0 and abs(oy + t * dy) > half_y:
            return _MISS
        return t, 0.0, 0.0, nz
    return _MISS


@njit(cache=True, error_model="numpy")
def _slab(o, d, half):
    """Entry and exit parameters of the slab |x| <= half; (inf, -inf) when missed."""
    if d == 0.0:
        if abs(o) > half:
            return math.inf, -math.inf
        return -math.inf, math.inf
    t1 = (-half - o) / d
    t2 = (half - o) / d
    if t1 > t2:
        return t2, t1
    return t1, t2


@njit(cache=True, error_model="numpy")
def _box(half_x, half_y, half_z, sign, ox, oy, oz, dx, dy, dz, t_min, t_max):
    near_x, far_x = _slab(ox, dx, half_x)
    near_y, far_y = _slab(oy, dy, half_y)
    near_z, far_z = _slab(oz, dz, half_z)
    t_near = max(near_x, near_y, near_z)
    t_far = min(far_x, far_y, far_z)
    if t_near > t_far:
        return _MISS
    if t_min < t_near < t_max:
        # entering face: its outward normal opposes the ray
        s = -sign
        if t_near == near_x:
            return t_near, s * math.copysign(1.0, dx), 0.0, 0.0
        if t_near == near_y:
            return t_near, 0.0, s * math.copysign(1.0, dy), 0.0
        return t_near, 0.0, 0.0, s * math.copysign(1.0, dz)
    if t_min < t_far < t_max:
        s = sign
        if t_far == far_x:
            return t_far, s * math.copysign(1.0, dx), 0.0, 0.0
        if t_far == far_y:
            return t_far, 0.0, s * math.copysign(1.0, dy), 0.0
        return t_far, 0.0, 0.0, s * math.copysign(1.0, dz)
    return _MISS


@njit(cache=True, error_model="numpy")
def _intersect(kind, p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """A primitive's hit in its local frame, from its shape parameters `p0` … `p3`."""
    if kind == _SPHERE:
        return _sphere(p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max)
    if kind == _CONE:
        return _cone(p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max)
    if kind == _DISC:
        return _disc(p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max)
    if kind == _BOX:
        return _box(p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max)
    if kind == _PLANE:
        return _plane(p0, p1, p2, p3, ox, oy, oz, dx, dy, dz, t_min, t_max)
    return _MISS


@njit(cache=True, error_model="numpy")
def first_hit(ox, oy, oz, dx, dy, dz, t_min, kind, to_local, params):
    """First intersection beyond `t_min` of the ray ``o + t d`` with the packed primitives.

    Parameters
    ----------
    ox, oy, oz, dx, dy, dz : float
        Ray origin and direction in the world frame (any non-zero length).
    t_min : float
        Hits at ``t <= t_min`` are ignored (a small positive value for secondary rays).
    kind : int32 (M,)
    to_local : float64 (M, 4, 4)
    params : float64 (M, 13)

    Returns
    -------
    t, nx, ny, nz, index
        Ray parameter (inf on a miss), unit world normal out of the material, and the
        primitive index (-1 on a miss).
    """
    best_t = math.inf
    best = -1
    bx = 0.0
    by = 0.0
    bz = 0.0
    dd = dx * dx + dy * dy + dz * dz
    i = 0
    while i < kind.shape[0]:
        group_radius = params[i, 11]
        if group_radius > 0.0 and not _may_hit_sphere(
                params[i, 8], params[i, 9], params[i, 10], group_radius,
                ox, oy, oz, dx, dy, dz, dd, t_min, best_t):
            i = int(params[i, 12])
            continue
        radius = params[i, 7]
        if radius > 0.0 and not _may_hit_sphere(params[i, 4], params[i, 5], params[i, 6],
                                                radius, ox, oy, oz, dx, dy, dz, dd, t_min,
                                                best_t):
            i += 1
            continue
        m = to_local  # indexed in place, not sliced (see the module notes)
        lox = m[i, 0, 0] * ox + m[i, 0, 1] * oy + m[i, 0, 2] * oz + m[i, 0, 3]
        loy = m[i, 1, 0] * ox + m[i, 1, 1] * oy + m[i, 1, 2] * oz + m[i, 1, 3]
        loz = m[i, 2, 0] * ox + m[i, 2, 1] * oy + m[i, 2, 2] * oz + m[i, 2, 3]
        ldx = m[i, 0, 0] * dx + m[i, 0, 1] * dy + m[i, 0, 2] * dz
        ldy = m[i, 1, 0] * dx + m[i, 1, 1] * dy + m[i, 1, 2] * dz
        ldz = m[i, 2, 0] * dx + m[i, 2, 1] * dy + m[i, 2, 2] * dz
        t, nx, ny, nz = _intersect(kind[i], params[i, 0], params[i, 1], params[i, 2],
                                   params[i, 3], lox, loy, loz, ldx, ldy, ldz, t_min, best_t)
        if t < best_t:
            best_t = t
            best = i
            # local to world for a normal: the transpose of the world-to-local rotation
            bx = m[i, 0, 0] * nx + m[i, 1, 0] * ny + m[i, 2, 0] * nz
            by = m[i, 0, 1] * nx + m[i, 1, 1] * ny + m[i, 2, 1] * nz
            bz = m[i, 0, 2] * nx + m[i, 1, 2] * ny + m[i, 2, 2] * nz
        i += 1
    return best_t, bx, by, bz, best


@njit(cache=True, error_model="numpy")
def _may_hit_sphere(cx, cy, cz, radius, ox, oy, oz, dx, dy, dz, dd, t_min, t_max):
    """Whether the ray ``o + t d`` meets the sphere for some t in (t_min, t_max)."""
    cx -= ox
    cy -= oy
    cz -= oz
    along = (cx * dx + cy * dy + cz * dz) / dd
    miss2 = cx * cx + cy * cy + cz * cz - along * along * dd
    if miss2 > radius * radius:
        return False
    half = math.sqrt((radius * radius - miss2) / dd)
    return along + half > t_min and along - half < t_max


@njit(cache=True, parallel=True, error_model="numpy")
def cast_rays_kernel(origins, directions, t_min, kind, to_local, params, primitive_ids,
                     material_of, instance_of, code_of, t_out, points_out, normals_out,
                     primitive_out, material_out, instance_out, code_out):
    """:func:`first_hit` for every ray (N,) in parallel, into preallocated outputs.

    The directions are normalised first, so ``t`` is a distance. `kind`, `to_local` and
    `params` may be a subset of the packed primitives: `primitive_ids` maps their rows back
    to packed indices, which index `material_of` and `instance_of`; `code_of` maps
    material rows to codes. Misses give t = inf, NaN points, zero normals, index -1,
    instance -1 and code 0.
    """
    for r in prange(origins.shape[0]):
        ox = origins[r, 0]
        oy = origins[r, 1]
        oz = origins[r, 2]
        length = math.sqrt(directions[r, 0] ** 2 + directions[r, 1] ** 2
                           + directions[r, 2] ** 2)
        dx = directions[r, 0] / length
        dy = directions[r, 1] / length
        dz = directions[r, 2] / length
        t, nx, ny, nz, row = first_hit(ox, oy, oz, dx, dy, dz, t_min, kind, to_local, params)
        t_out[r] = t
        normals_out[r, 0] = nx
        normals_out[r, 1] = ny
        normals_out[r, 2] = nz
        if row < 0:
            points_out[r, 0] = math.nan
            points_out[r, 1] = math.nan
            points_out[r, 2] = math.nan
            primitive_out[r] = -1
            material_out[r] = -1
            instance_out[r] = -1
            code_out[r] = 0
        else:
            points_out[r, 0] = ox + t * dx
            points_out[r, 1] = oy + t * dy
            points_out[r, 2] = oz + t * dz
            index = primitive_ids[row]
            primitive_out[r] = index
            material_out[r] = material_of[index]
            instance_out[r] = instance_of[index]
            code_out[r] = code_of[material_of[index]]


@njit(cache=True, error_model="numpy")
def spread_stride(count):
    """A stride coprime with `count` near its golden section, so that ``j -> j · stride mod
    count`` visits all of ``range(count)`` and every run of consecutive ``j`` lands spread
    over the whole range (a Weyl sequence).

    A ``prange`` splits its range into one contiguous run per thread; iterating blocks of
    pixels in this order gives every thread a share of each part of the image, where
    otherwise the thread with the objects' rows works on while the others wait.

    Examples
    --------
    >>> [(j * spread_stride(10)) % 10 for j in range(10)]
    [0, 7, 4, 1, 8, 5, 2, 9, 6, 3]
    """
    stride = max(1, int(count * 0.6180339887498949))
    while math.gcd(stride, count) != 1:
        stride += 1
    return stride


@njit(cache=True, error_model="numpy")
def transform_directions(coordinates, matrix, out):
    """``out[i] = normalise(matrix @ (x_i, y_i, 1))`` for image-plane coordinates (N, 2).

    Serial: the loop is memory-bound, and waking threads costs more than it saves.
    """
    for i in range(coordinates.shape[0]):
        x = coordinates[i, 0]
        y = coordinates[i, 1]
        vx = matrix[0, 0] * x + matrix[0, 1] * y + matrix[0, 2]
        vy = matrix[1, 0] * x + matrix[1, 1] * y + matrix[1, 2]
        vz = matrix[2, 0] * x + matrix[2, 1] * y + matrix[2, 2]
        length = math.sqrt(vx * vx + vy * vy + vz * vz)
        out[i, 0] = vx / length
        out[i, 1] = vy / length
        out[i, 2] = vz / length


@njit(cache=True, error_model="numpy")
def ray_near_spheres(ox, oy, oz, dx, dy, dz, spheres, margin):
    """Whether the ray ``o + t d`` (t > 0) meets any of the spheres (G, 4) — rows
    ``(cx, cy, cz, radius)`` — grown by the relative `margin` (and `margin` mm).

    With a margin above rounding this is a superset of the rays for which
    :func:`first_hit` tests a primitive inside one of the spheres.
    """
    dd = dx * dx + dy * dy + dz * dz
    for g in range(spheres.shape[0]):
        radius = spheres[g, 3] * (1.0 + margin) + margin
        if _may_hit_sphere(spheres[g, 0], spheres[g, 1], spheres[g, 2], radius, ox, oy, oz,
                           dx, dy, dz, dd, 0.0, math.inf):
            return True
    return False


@njit(cache=True, parallel=True, error_model="numpy")
def rays_near_spheres(origin, directions, spheres, margin, out):
    """:func:`ray_near_spheres` for the rays from `origin` along each of the `directions`
    (N, 3), into boolean `out` (N,)."""
    for r in prange(directions.shape[0]):
        out[r] = ray_near_spheres(origin[0], origin[1], origin[2], directions[r, 0],
                                  directions[r, 1], directions[r, 2], spheres, margin)
