"""Lighting and surface optics of the simulated NIR stereo sensor.

Sensor2 lights the scene with two NIR emitters that are moved to 6–7 positions per scene
(paper §3); each lighting of a scene is one emitter at one position. The scalar optics used
by the ray tracer live here too: mirror reflection, Snell refraction with total internal
reflection, the exact (unpolarised) Fresnel reflectance of a dielectric interface, and
Lambert and Blinn-Phong terms. All directions are unit 3-vectors passed as scalars
(numba-friendly); a surface normal passed to them faces the side the ray comes from.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from transpec3d.geometry.transform import apply_transform

EMITTER_ARC_STEP_DEG = 40.0
EMITTER_JITTER_DEG = 8.0
EMITTER_RADIUS_RANGE = (0.35, 0.6)   # ring radius as a fraction of the scene distance


def emitter_positions(n_lightings: int, rig_truth, rng: np.random.Generator) -> np.ndarray:
    """Positions of the NIR emitter for each lighting of a scene, in wcs (mm).

    The two emitters stand on a ring about the stereo pair's optical axis, one on the left
    camera's side, one on the right camera's side, close to the cameras' plane. Lighting k
    uses emitter ``k % 2`` at its ``k // 2``-th position; each emitter's positions step
    along its arc by about :data:`EMITTER_ARC_STEP_DEG` with random jitter, at a random
    ring radius, so that highlights and shading differ between lightings.

    Parameters
    ----------
    n_lightings : int
        Number of lightings L (the paper uses 6–7).
    rig_truth : transpec3d.rig.model.Rig
        The true rig; its ``T_wcs_to_s`` and sensor2 extrinsics place the emitters.
    rng : numpy.random.Generator
        Source of the jitter.

    Returns
    -------
    ndarray (L, 3)
        Emitter position per lighting in wcs (mm).
    """
    calib = rig_truth.sensor2
    right_centre_s = -calib.R.T @ calib.T
    midpoint_s = 0.5 * right_centre_s
    scene_distance = float(np.linalg.norm(rig_truth.T_wcs_to_s[:3, 3]))
    counts = [(n_lightings + 1 - e) // 2 for e in range(2)]
    positions_s = np.empty((n_lightings, 3))
    for k in range(n_lightings):
        emitter, step = k % 2, k // 2
        centre_deg = 180.0 if emitter == 0 else 0.0   # emitter 0 on the left camera's side
        azimuth = np.deg2rad(centre_deg
                             + (step - 0.5 * (counts[emitter] - 1)) * EMITTER_ARC_STEP_DEG
                             + rng.uniform(-EMITTER_JITTER_DEG, EMITTER_JITTER_DEG))
        radius = scene_distance * rng.uniform(*EMITTER_RADIUS_RANGE)
        forward = scene_distance * rng.uniform(0.0, 0.1)
        positions_s[k] = midpoint_s + (radius * math.cos(azimuth), radius * math.sin(azimuth),
                                       forward)
    return apply_transform(rig_truth.T_s_to_wcs, positions_s)


@njit(cache=True, error_model="numpy")
def reflect(dx, dy, dz, nx, ny, nz):
    """Mirror direction of `d` about the normal `n` (either orientation)."""
    k = 2.0 * (dx * nx + dy * ny + dz * nz)
    return dx - k * nx, dy - k * ny, dz - k * nz


@njit(cache=True, error_model="numpy")
def refract(dx, dy, dz, nx, ny, nz, n1, n2):
    """Snell refraction of direction `d` at a surface with normal `n` facing the ray.

    Parameters
    ----------
    dx, dy, dz : float
        Unit direction of the incident ray (``d · n < 0``).
    nx, ny, nz : float
        Unit surface normal on the incident side.
    n1, n2 : float
        Refractive indices of the incident and the transmitting medium.

    Returns
    -------
    ok : bool
        False under total internal reflection (then the direction is meaningless).
    tx, ty, tz : float
        Unit direction of the transmitted ray.
    """
    eta = n1 / n2
    cos_i = -(dx * nx + dy * ny + dz * nz)
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    if sin2_t >= 1.0:
        return False, 0.0, 0.0, 0.0
    cos_t = math.sqrt(1.0 - sin2_t)
    k = eta * cos_i - cos_t
    return True, eta * dx + k * nx, eta * dy + k * ny, eta * dz + k * nz


@njit(cache=True, error_model="numpy")
def fresnel_dielectric(cos_i, n1, n2):
    """Exact Fresnel reflectance of unpolarised light at a dielectric interface.

    Parameters
    ----------
    cos_i : float
        Cosine of the angle of incidence (in [0, 1]).
    n1, n2 : float
        Refractive indices of the incident and the transmitting medium.

    Returns
    -------
    float
        Reflected fraction of the power, ``(R_s + R_p) / 2``; 1 under total internal
        reflection.
    """
    cos_i = min(1.0, max(0.0, cos_i))
    sin2_t = (n1 / n2) ** 2 * (1.0 - cos_i * cos_i)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = math.sqrt(1.0 - sin2_t)
    r_s = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    r_p = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    return 0.5 * (r_s * r_s + r_p * r_p)


@njit(cache=True, error_model="numpy")
def lambert(nx, ny, nz, lx, ly, lz):
    """Lambert factor ``max(0, n · l)`` for a unit normal and unit direction to the light."""
    return max(0.0, nx * lx + ny * ly + nz * lz)


@njit(cache=True, error_model="numpy")
def blinn_phong(nx, ny, nz, vx, vy, vz, lx, ly, lz, shininess):
    """Blinn-Phong highlight ``(n · h)^s`` with the half vector of view `v` and light `l`.

    `v` points from the surface to the viewer, `l` from the surface to the light, both unit.
    The lobe is normalised by ``(s + 8) / 8`` so sharper highlights are brighter, as a
    smaller reflected image of the same emitter would be. Zero when the light is behind the
    surface.
    """
    if nx * lx + ny * ly + nz * lz <= 0.0:
        return 0.0
    hx = vx + lx
    hy = vy + ly
    hz = vz + lz
    norm = math.sqrt(hx * hx + hy * hy + hz * hz)
    if norm == 0.0:
        return 0.0
    cos_h = (nx * hx + ny * hy + nz * hz) / norm
    if cos_h <= 0.0:
        return 0.0
    return (shininess + 8.0) / 8.0 * cos_h ** shininess
