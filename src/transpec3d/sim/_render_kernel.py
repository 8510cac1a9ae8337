"""Numba kernels of sensor2's ray tracer: camera paths through the packed scene, shaded for
every lighting at once.

A camera ray follows one main path of at most :data:`MAX_BOUNCES` surface interactions:

- diffuse surfaces end it; they are shaded per emitter (Lambert, with shadow rays that pass
  through transparent, thin-film and translucent blockers with their transmittance) plus an
  ambient term, with the albedo modulated by the solid texture;
- mirrors (``specular``) and metals reflect it, with a Blinn-Phong highlight of each
  emitter; metal adds a dark diffuse term;
- transparent surfaces split it by the exact Fresnel reflectance: the path goes on along the
  stronger branch (usually the refracted one; the reflected one under total internal
  reflection or at grazing incidence) and the weaker branch is added one bounce deep;
- thin films (air on both sides) transmit straight on, with a faint Fresnel reflection as
  the weaker branch;
- translucent (milky) surfaces scatter part of the transmitted light back diffusely with
  little texture and pass the rest on attenuated.

Because the geometry of the paths does not depend on the lighting, each path is traced once
and every diffuse or glossy vertex is shaded for all L emitters, into ``radiance (L, N)``.
The lab-fixed background is the same in every scene of a capture: where a ray meets it
first (no object's bounding sphere near the ray), its surface point, normal and textured
albedo come from :func:`background_surfaces`, traced once per camera, and only the shading
(the emitters and the shadows the objects cast) is computed per scene — the same arithmetic
as the full path, so the same radiance.
Radiance is in units where a white Lambertian surface facing an emitter at its reference
distance has 1 (the caller sets the emitter powers).

numba's on-disk cache of these kernels is keyed to this file only: after changing
:mod:`..texture` or :mod:`..lighting`, touch this file so the kernels are recompiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from transpec3d.sim._trace_kernel import first_hit, ray_near_spheres, spread_stride
from transpec3d.sim.lighting import (blinn_phong, fresnel_dielectric, lambert, reflect,
                                     refract)
from transpec3d.sim.texture import solid_texture

DIFFUSE, TRANSPARENT, TRANSLUCENT, SPECULAR, METAL, THIN_FILM = 1, 2, 3, 4, 5, 6
MAX_BOUNCES = 6
MAX_SHADOW_HITS = 6
EPS_MM = 1e-4                   # offset of secondary rays (float64 hit points are exact)
MIN_THROUGHPUT = 0.01
ENVIRONMENT_RADIANCE = 0.03     # a dark lab beyond the scene
TEXTURE_CONTRAST = 0.7          # albedo varies by ±70 % with the texture
METAL_DIFFUSE = 0.06            # diffuse albedo of metal (most light goes specular)
TRANSLUCENT_SCATTER = 0.45      # of the light entering a milky surface, scattered back
TRANSLUCENT_PASS = 0.35         # … and passed on
LOW_TEXTURE_CONTRAST = 0.1      # milky scattering and metal show little texture
HIGHLIGHT_CUTOFF = 1e-4         # skip the shadow ray of a negligible highlight
PIXEL_BLOCK = 1024              # pixels a thread renders in a row (see spread_stride)

# What a camera ray meets first in the background alone (background_surfaces): nothing, a
# diffuse surface, or something whose path goes on (traced in full in every scene).
BACKGROUND_MISS, BACKGROUND_DIFFUSE, BACKGROUND_TRACED = 0, 1, 2

# Path end kinds reported by trace_main_paths (for the active-stereo model).
END_MISS, END_DIFFUSE, END_TRANSLUCENT, END_ABORTED = 0, 1, 2, 3


@njit(cache=True, error_model="numpy")
def shininess_from_roughness(roughness):
    """Blinn-Phong exponent of a lobe of the given roughness (Beckmann-style 2/r² - 2)."""
    r = max(roughness, 0.02)
    return max(1.0, 2.0 / (r * r) - 2.0)


@njit(cache=True, error_model="numpy")
def _interface(dx, dy, dz, nx, ny, nz, ior):
    """Both branches at a dielectric interface with normal `n` out of the material.

    Returns the normal facing the ray, the reflected direction and its Fresnel weight, the
    refracted direction and its weight, and whether the ray enters the material.
    """
    entering = dx * nx + dy * ny + dz * nz < 0.0
    if entering:
        fx, fy, fz, n1, n2 = nx, ny, nz, 1.0, ior
    else:
        fx, fy, fz, n1, n2 = -nx, -ny, -nz, ior, 1.0
    cos_i = -(dx * fx + dy * fy + dz * fz)
    rx, ry, rz = reflect(dx, dy, dz, fx, fy, fz)
    ok, tx, ty, tz = refract(dx, dy, dz, fx, fy, fz, n1, n2)
    r_weight = fresnel_dielectric(cos_i, n1, n2) if ok else 1.0
    return fx, fy, fz, rx, ry, rz, r_weight, tx, ty, tz, 1.0 - r_weight, entering


@njit(cache=True, error_model="numpy")
def _film_interface(dx, dy, dz, nx, ny, nz, ior):
    """Both branches at a thin film (air on both sides, no net bending), in the form of
    :func:`_interface`; the side the ray comes from counts as the entering side."""
    cos_i = dx * nx + dy * ny + dz * nz
    if cos_i > 0.0:
        nx, ny, nz = -nx, -ny, -nz
    else:
        cos_i = -cos_i
    rx, ry, rz = reflect(dx, dy, dz, nx, ny, nz)
    r_weight = fresnel_dielectric(cos_i, 1.0, ior)
    return nx, ny, nz, rx, ry, rz, r_weight, dx, dy, dz, 1.0 - r_weight, True


# Inlined by numba where called (LLVM keeps them out of line): a call passes each of its
# arrays as a descriptor of 5 + 2·ndim words, which costs a background pixel more than its
# shading (render_radiance 0.69 -> 0.52 CPU-s per full-resolution camera, same radiance).
@njit(cache=True, error_model="numpy", inline="always")
def _transmittance_towards(px, py, pz, lx, ly, lz, distance, kind, to_local, params,
                           prim_material, code, ior):
    """Fraction of an emitter's light reaching point p along unit direction l (towards the
    emitter at `distance`); transparent blockers pass their Fresnel transmittance (their
    refraction, i.e. caustics, is ignored), opaque ones block."""
    visibility = 1.0
    ox, oy, oz = px, py, pz
    remaining = distance
    for _ in range(MAX_SHADOW_HITS):
        t, nx, ny, nz, prim = first_hit(ox, oy, oz, lx, ly, lz, EPS_MM, kind, to_local, params)
        if prim < 0 or t >= remaining:
            return visibility
        material = prim_material[prim]
        c = code[material]
        if c == TRANSPARENT or c == THIN_FILM:
            # The shadow ray is not bent, so take every crossing at its outside angle
            # (entering and leaving transmit alike by reciprocity).
            visibility *= 1.0 - fresnel_dielectric(abs(lx * nx + ly * ny + lz * nz), 1.0,
                                                   ior[material])
        elif c == TRANSLUCENT:
            visibility *= TRANSLUCENT_PASS
        else:
            return 0.0
        if visibility < MIN_THROUGHPUT:
            return 0.0
        ox += t * lx
        oy += t * ly
        oz += t * lz
        remaining -= t
    return visibility


@njit(cache=True, error_model="numpy")
def _towards_emitter(emitters, light, px, py, pz):
    """Unit direction from point p to emitter `light`, and its distance (mm)."""
    lx = emitters[light, 0] - px
    ly = emitters[light, 1] - py
    lz = emitters[light, 2] - pz
    distance = math.sqrt(lx * lx + ly * ly + lz * lz)
    return lx / distance, ly / distance, lz / distance, distance


@njit(cache=True, error_model="numpy", inline="always")  # see _transmittance_towards
def _shade_diffuse(out, pixel, weight, px, py, pz, nx, ny, nz, emitters, power, ambient,
                   kind, to_local, params, prim_material, code, ior):
    """Add a Lambertian vertex of reflectance `weight` (normal facing the viewer) for every
    lighting: ambient plus the emitter's irradiance where it is visible."""
    for light in range(emitters.shape[0]):
        lx, ly, lz, distance = _towards_emitter(emitters, light, px, py, pz)
        value = ambient
        cos = lambert(nx, ny, nz, lx, ly, lz)
        if cos > 0.0:
            value += power[light] / (distance * distance) * cos * _transmittance_towards(
                px, py, pz, lx, ly, lz, distance, kind, to_local, params, prim_material,
                code, ior)
        out[light, pixel] += weight * value


@njit(cache=True, error_model="numpy")
def _shade_highlight(out, pixel, weight, shininess, px, py, pz, nx, ny, nz, vx, vy, vz,
                     emitters, power, kind, to_local, params, prim_material, code, ior):
    """Add the Blinn-Phong highlight of each emitter on a glossy vertex (normal facing the
    viewer `v`), scaled by the surface's reflectance `weight`."""
    for light in range(emitters.shape[0]):
        lx, ly, lz, distance = _towards_emitter(emitters, light, px, py, pz)
        value = weight * power[light] / (distance * distance) * blinn_phong(
            nx, ny, nz, vx, vy, vz, lx, ly, lz, shininess)
        if value > HIGHLIGHT_CUTOFF:
            out[light, pixel] += value * _transmittance_towards(
                px, py, pz, lx, ly, lz, distance, kind, to_local, params, prim_material,
                code, ior)


@njit(cache=True, error_model="numpy")
def _textured_albedo(prim, material, px, py, pz, footprint, contrast, to_object, albedo, seed,
                     scale):
    """Albedo of a diffuse surface at world point p, modulated by the solid texture in the
    object's frame (band-limited at the pixel `footprint`, mm)."""
    m = to_object  # indexed in place, not sliced (see _trace_kernel's notes)
    x = m[prim, 0, 0] * px + m[prim, 0, 1] * py + m[prim, 0, 2] * pz + m[prim, 0, 3]
    y = m[prim, 1, 0] * px + m[prim, 1, 1] * py + m[prim, 1, 2] * pz + m[prim, 1, 3]
    z = m[prim, 2, 0] * px + m[prim, 2, 1] * py + m[prim, 2, 2] * pz + m[prim, 2, 3]
    texture = solid_texture(x, y, z, seed[material], scale[material], footprint)
    return albedo[material] * (1.0 - contrast + 2.0 * contrast * texture)


@njit(cache=True, error_model="numpy")
def _side_branch(out, pixel, weight, ox, oy, oz, dx, dy, dz, length, pixel_angle, emitters,
                 power, ambient, kind, to_local, params, prim_material, to_object, code, ior,
                 albedo, seed, scale):
    """The weaker branch at an interface, one bounce deep: a diffuse surface it meets is
    shaded, anything else contributes the environment."""
    t, nx, ny, nz, prim = first_hit(ox, oy, oz, dx, dy, dz, EPS_MM, kind, to_local, params)
    if prim >= 0 and code[prim_material[prim]] == DIFFUSE:
        px = ox + t * dx
        py = oy + t * dy
        pz = oz + t * dz
        if dx * nx + dy * ny + dz * nz > 0.0:
            nx, ny, nz = -nx, -ny, -nz
        material = prim_material[prim]
        reflectance = _textured_albedo(prim, material, px, py, pz, (length + t) * pixel_angle,
                                       TEXTURE_CONTRAST, to_object, albedo, seed, scale)
        _shade_diffuse(out, pixel, weight * reflectance, px, py, pz, nx, ny, nz, emitters,
                       power, ambient, kind, to_local, params, prim_material, code, ior)
    else:
        for light in range(emitters.shape[0]):
            out[light, pixel] += weight * ENVIRONMENT_RADIANCE


@njit(cache=True, error_model="numpy")
def _trace_pixel(out, pixel, ox, oy, oz, dx, dy, dz, pixel_angle, emitters, power, ambient,
                 kind, to_local, params, prim_material, to_object, code, ior, albedo, seed,
                 scale, roughness, absorption):
    """Follow one camera ray's main path (see the module notes), adding its radiance for
    every lighting to ``out[:, pixel]``."""
    throughput = 1.0
    length = 0.0
    for _ in range(MAX_BOUNCES):
        t, nx, ny, nz, prim = first_hit(ox, oy, oz, dx, dy, dz, EPS_MM, kind, to_local,
                                        params)
        if prim < 0:
            break
        material = prim_material[prim]
        c = code[material]
        ox += t * dx
        oy += t * dy
        oz += t * dz
        length += t
        footprint = length * pixel_angle
        if c == DIFFUSE or c == METAL:
            fx, fy, fz = (nx, ny, nz) if dx * nx + dy * ny + dz * nz < 0.0 else (-nx, -ny, -nz)
            contrast = TEXTURE_CONTRAST if c == DIFFUSE else LOW_TEXTURE_CONTRAST
            reflectance = _textured_albedo(prim, material, ox, oy, oz, footprint, contrast,
                                           to_object, albedo, seed, scale)
            if c == METAL:
                reflectance *= METAL_DIFFUSE
            _shade_diffuse(out, pixel, throughput * reflectance, ox, oy, oz, fx, fy, fz,
                           emitters, power, ambient, kind, to_local, params, prim_material,
                           code, ior)
            if c == DIFFUSE:
                return
        if c == SPECULAR or c == METAL:
            fx, fy, fz = (nx, ny, nz) if dx * nx + dy * ny + dz * nz < 0.0 else (-nx, -ny, -nz)
            _shade_highlight(out, pixel, throughput * albedo[material],
                             shininess_from_roughness(roughness[material]), ox, oy, oz,
                             fx, fy, fz, -dx, -dy, -dz, emitters, power, kind, to_local,
                             params, prim_material, code, ior)
            dx, dy, dz = reflect(dx, dy, dz, fx, fy, fz)
            throughput *= albedo[material]
        else:
            if c == THIN_FILM:
                (fx, fy, fz, rx, ry, rz, r_weight, tx, ty, tz, t_weight,
                 entering) = _film_interface(dx, dy, dz, nx, ny, nz, ior[material])
            else:
                (fx, fy, fz, rx, ry, rz, r_weight, tx, ty, tz, t_weight,
                 entering) = _interface(dx, dy, dz, nx, ny, nz, ior[material])
                if not entering:
                    throughput *= math.exp(-absorption[material] * t)
            if entering:
                _shade_highlight(out, pixel, throughput * r_weight,
                                 shininess_from_roughness(roughness[material]), ox, oy, oz,
                                 fx, fy, fz, -dx, -dy, -dz, emitters, power, kind, to_local,
                                 params, prim_material, code, ior)
            if c == TRANSLUCENT and entering:
                scattered = throughput * t_weight * TRANSLUCENT_SCATTER
                reflectance = _textured_albedo(prim, material, ox, oy, oz, footprint,
                                               LOW_TEXTURE_CONTRAST, to_object, albedo, seed,
                                               scale)
                _shade_diffuse(out, pixel, scattered * reflectance, ox, oy, oz, fx, fy, fz,
                               emitters, power, ambient, kind, to_local, params,
                               prim_material, code, ior)
                t_weight *= TRANSLUCENT_PASS
            if t_weight >= r_weight:
                side_x, side_y, side_z, side_weight = rx, ry, rz, r_weight
                dx, dy, dz, main_weight = tx, ty, tz, t_weight
            else:
                side_x, side_y, side_z, side_weight = tx, ty, tz, t_weight
                dx, dy, dz, main_weight = rx, ry, rz, r_weight
            if side_weight * throughput > MIN_THROUGHPUT:
                _side_branch(out, pixel, throughput * side_weight, ox, oy, oz, side_x,
                             side_y, side_z, length, pixel_angle, emitters, power, ambient,
                             kind, to_local, params, prim_material, to_object, code, ior,
                             albedo, seed, scale)
            throughput *= main_weight
        if throughput < MIN_THROUGHPUT:
            return
    for light in range(emitters.shape[0]):
        out[light, pixel] += throughput * ENVIRONMENT_RADIANCE


@njit(cache=True, error_model="numpy")
def _camera_ray(rotation, camera_directions, pixel):
    """Direction in wcs of a pixel's ray (the camera frame's direction rotated)."""
    cx = camera_directions[pixel, 0]
    cy = camera_directions[pixel, 1]
    cz = camera_directions[pixel, 2]
    return (rotation[0, 0] * cx + rotation[0, 1] * cy + rotation[0, 2] * cz,
            rotation[1, 0] * cx + rotation[1, 1] * cy + rotation[1, 2] * cz,
            rotation[2, 0] * cx + rotation[2, 1] * cy + rotation[2, 2] * cz)


@njit(cache=True, parallel=True, error_model="numpy")
def background_surfaces(origin, rotation, camera_directions, pixel_angle, kind, to_local,
                        params, prim_material, to_object, code, albedo, seed, scale, state,
                        distance, normal, reflectance):
    """What each camera ray meets first in the background alone, for :func:`render_radiance`.

    Parameters
    ----------
    origin, rotation, camera_directions, pixel_angle
        The camera, as in :func:`render_radiance`.
    kind, to_local, params, prim_material, to_object
        The packed background alone (no objects).
    code, albedo, seed, scale
        Packed material table.
    state : int8 (N,)
        Out: ``BACKGROUND_MISS``, ``BACKGROUND_DIFFUSE`` or ``BACKGROUND_TRACED`` (a
        surface that does not end the path).
    distance : float64 (N,)
        Out: distance to the diffuse surface (mm); not set elsewhere.
    normal : float64 (N, 3)
        Out: its unit normal facing the camera; not set elsewhere.
    reflectance : float64 (N,)
        Out: its textured albedo at the hit; not set elsewhere.
    """
    for pixel in prange(camera_directions.shape[0]):
        dx, dy, dz = _camera_ray(rotation, camera_directions, pixel)
        t, nx, ny, nz, prim = first_hit(origin[0], origin[1], origin[2], dx, dy, dz, EPS_MM,
                                        kind, to_local, params)
        if prim < 0:
            state[pixel] = BACKGROUND_MISS
            continue
        material = prim_material[prim]
        if code[material] != DIFFUSE:
            state[pixel] = BACKGROUND_TRACED
            continue
        state[pixel] = BACKGROUND_DIFFUSE
        distance[pixel] = t
        fx, fy, fz = (nx, ny, nz) if dx * nx + dy * ny + dz * nz < 0.0 else (-nx, -ny, -nz)
        normal[pixel, 0] = fx
        normal[pixel, 1] = fy
        normal[pixel, 2] = fz
        # as _trace_pixel computes them: the first vertex of the path
        reflectance[pixel] = _textured_albedo(
            prim, material, origin[0] + t * dx, origin[1] + t * dy, origin[2] + t * dz,
            t * pixel_angle, TEXTURE_CONTRAST, to_object, albedo, seed, scale)


@njit(cache=True, parallel=True, error_model="numpy")
def render_radiance(origin, rotation, camera_directions, pixel_angle, emitters, power,
                    ambient, kind, to_local, params, prim_material, to_object, code, ior,
                    albedo, seed, scale, roughness, absorption, object_spheres, near_margin,
                    background_state, background_distance, background_normal,
                    background_reflectance, out):
    """Trace one camera ray per pixel and shade it for every lighting.

    Parameters
    ----------
    origin : float64 (3,)
        Camera centre in wcs (mm).
    rotation : float64 (3, 3)
        Camera-to-wcs rotation.
    camera_directions : float64 (N, 3)
        Unit ray directions per pixel in the camera frame.
    pixel_angle : float
        Angular size of a pixel (rad), for the texture's footprint.
    emitters : float64 (L, 3)
        Emitter positions in wcs (mm).
    power : float64 (L,)
        Emitter powers: irradiance at distance r is ``power / r²``.
    ambient : float
        Ambient irradiance on every diffuse surface.
    kind, to_local, params, prim_material, to_object
        Packed primitives (see :class:`transpec3d.sim.trace.PackedScene`).
    code, ior, albedo, seed, scale, roughness, absorption
        Packed material table.
    object_spheres : float64 (G, 4)
        The objects' bounding spheres (:func:`transpec3d.sim.trace.object_spheres`); a ray
        near none of them (grown by `near_margin`) meets the background first.
    near_margin : float
        See :func:`transpec3d.sim._trace_kernel.ray_near_spheres`.
    background_state, background_distance, background_normal, background_reflectance
        :func:`background_surfaces` of this camera and the scene's background; pixels of
        state ``BACKGROUND_TRACED`` are traced in full whatever the objects.
    out : float32 (L, N)
        Radiance per lighting and pixel, zeroed by the caller; filled in place.
    """
    n = camera_directions.shape[0]
    blocks = (n + PIXEL_BLOCK - 1) // PIXEL_BLOCK
    stride = spread_stride(blocks)
    for j in prange(blocks):
        first = (j * stride) % blocks * PIXEL_BLOCK
        for pixel in range(first, min(first + PIXEL_BLOCK, n)):
            dx, dy, dz = _camera_ray(rotation, camera_directions, pixel)
            state = background_state[pixel]
            if state == BACKGROUND_TRACED or ray_near_spheres(
                    origin[0], origin[1], origin[2], dx, dy, dz, object_spheres, near_margin):
                _trace_pixel(out, pixel, origin[0], origin[1], origin[2], dx, dy, dz,
                             pixel_angle, emitters, power, ambient, kind, to_local, params,
                             prim_material, to_object, code, ior, albedo, seed, scale,
                             roughness, absorption)
            elif state == BACKGROUND_DIFFUSE:
                t = background_distance[pixel]
                _shade_diffuse(out, pixel, background_reflectance[pixel], origin[0] + t * dx,
                               origin[1] + t * dy, origin[2] + t * dz,
                               background_normal[pixel, 0], background_normal[pixel, 1],
                               background_normal[pixel, 2], emitters, power, ambient, kind,
                               to_local, params, prim_material, code, ior)
            else:
                for light in range(emitters.shape[0]):
                    out[light, pixel] += ENVIRONMENT_RADIANCE


@njit(cache=True, parallel=True, error_model="numpy")
def trace_main_paths(origin, directions, kind, to_local, params, prim_material, code, ior,
                     end_points, unfolded_length, end_kind, n_refracted, n_mirrored):
    """Follow each ray's main (stronger) branch to the first diffuse or translucent surface.

    The light-path model of the active-stereo sensor: a projected pattern is only seen on
    scattering surfaces, possibly via refraction or mirror reflection.

    Parameters
    ----------
    origin : float64 (3,)
        Common ray origin in wcs (mm).
    directions : float64 (N, 3)
        Unit ray directions in wcs.
    kind, to_local, params, prim_material, code, ior
        Packed primitives and material table.
    end_points : float64 (N, 3)
        Out: where the path ends on a scattering surface (wcs, mm).
    unfolded_length : float64 (N,)
        Out: total path length (mm).
    end_kind : int32 (N,)
        Out: ``END_MISS``, ``END_DIFFUSE``, ``END_TRANSLUCENT`` or ``END_ABORTED``.
    n_refracted, n_mirrored : int32 (N,)
        Out: refractions at transparent surfaces and reflections (mirror, metal, total
        internal reflection or grazing Fresnel) along the path; thin films are passed.
    """
    for r in prange(directions.shape[0]):
        ox, oy, oz = origin[0], origin[1], origin[2]
        dx, dy, dz = directions[r, 0], directions[r, 1], directions[r, 2]
        length = 0.0
        refracted = 0
        mirrored = 0
        end = END_ABORTED
        for _ in range(MAX_BOUNCES):
            t, nx, ny, nz, prim = first_hit(ox, oy, oz, dx, dy, dz, EPS_MM, kind, to_local,
                                            params)
            if prim < 0:
                end = END_MISS
                break
            ox += t * dx
            oy += t * dy
            oz += t * dz
            length += t
            c = code[prim_material[prim]]
            if c == DIFFUSE:
                end = END_DIFFUSE
                break
            if c == TRANSLUCENT:
                end = END_TRANSLUCENT
                break
            if c == THIN_FILM:
                continue   # a film neither bends the ray nor hides the pattern behind it
            if c == SPECULAR or c == METAL:
                dx, dy, dz = reflect(dx, dy, dz, nx, ny, nz)
                mirrored += 1
                continue
            (fx, fy, fz, rx, ry, rz, r_weight, tx, ty, tz, t_weight,
             entering) = _interface(dx, dy, dz, nx, ny, nz, ior[prim_material[prim]])
            if t_weight >= r_weight:
                dx, dy, dz = tx, ty, tz
                refracted += 1
            else:
                dx, dy, dz = rx, ry, rz
                mirrored += 1
        end_points[r, 0] = ox
        end_points[r, 1] = oy
        end_points[r, 2] = oz
        unfolded_length[r] = length
        end_kind[r] = end
        n_refracted[r] = refracted
        n_mirrored[r] = mirrored



@njit(cache=True, parallel=True, error_model="numpy")
def expose_pixels(radiance, normal_draws, exposure_dn, shot_variance_per_dn, read_variance,
                  out):
    """Noisy 8-bit grey values of radiance values (N,), for :func:`..render.expose`.

    Grey value ``exposure_dn · radiance`` plus ``sigma · normal_draws`` with
    ``sigma² = clip(signal, 0, 255) · shot_variance_per_dn + read_variance``, rounded half
    to even and clipped to [0, 255] into uint8 `out` (N,): numpy's arithmetic in numpy's
    order (no fused multiply-add), one pass over the pixels on every thread.
    """
    for i in prange(radiance.shape[0]):
        signal = exposure_dn * radiance[i]
        sigma = math.sqrt(min(max(signal, 0.0), 255.0) * shot_variance_per_dn + read_variance)
        grey = np.rint(signal + sigma * normal_draws[i])
        out[i] = np.uint8(min(max(grey, 0.0), 255.0))
