"""Procedural solid texture for the simulator's diffuse surfaces.

A diffuse surface gets its albedo pattern from band-limited gradient (Perlin-type) noise
evaluated at the 3D surface point in the object's own frame, so the pattern sticks to the
object when the table turns it and looks the same to both cameras of a stereo pair.

The texture is a sum of equally strong octaves of noise with lattice cells of
``2·scale_mm``, ``scale_mm``, ``scale_mm/2`` … mm (the coarse octave keeps some texture
when a camera is scaled down). An octave contributes fully while its cell spans
at least
:data:`FULL_OCTAVE_PX` pixels at the hit's pixel footprint and fades out linearly to zero at
:data:`MIN_OCTAVE_PX` pixels; finer octaves are left out. That keeps the finest detail just
above the pixel pitch — texture for a matcher's window — while one sample per pixel does not
alias (the mip-mapping idea, applied to an analytic texture).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MAX_OCTAVES = 5
COARSE_OCTAVES = 1               # octaves coarser than scale_mm
FULL_OCTAVE_PX = 4.0
MIN_OCTAVE_PX = 2.0
CONTRAST_GAIN = 2.2
LATTICE_PERIOD = 256             # the noise repeats after this many cells

# Perlin's construction: a fixed permutation of the lattice (doubled to skip a modulo) picks
# one of 16 gradients (the 12 cube edges, four of them twice) per lattice corner. A seed
# shifts the lattice, which gives an independent-looking window into the same pattern.
_PERMUTATION = np.tile(np.random.default_rng(20231016).permutation(LATTICE_PERIOD), 2)
_GRADIENTS = np.array([[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0],
                       [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
                       [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1],
                       [1, 1, 0], [0, -1, 1], [-1, 1, 0], [0, -1, -1]], dtype=np.float64)
_MASK32 = 0xFFFFFFFF


@njit(cache=True, fastmath=True)
def _seed_shift(seed, axis):
    """Lattice shift (cells) of a seed along one axis: an integer hash plus a fraction, so
    the lattice zeros of different seeds do not coincide."""
    h = (seed * 73856093 + axis * 19349663 + 83492791) & _MASK32
    h = (((h >> 16) ^ h) * 0x45D9F3B) & _MASK32
    h = (((h >> 16) ^ h) * 0x45D9F3B) & _MASK32
    h = (h >> 16) ^ h
    return (h % 65536) / 256.0


@njit(cache=True, fastmath=True)
def _fade(t):
    """Perlin's quintic fade 6t⁵ - 15t⁴ + 10t³ (C² continuous at the lattice)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@njit(cache=True, fastmath=True)
def gradient_noise(x, y, z, seed):
    """3D gradient noise with unit lattice cells.

    Parameters
    ----------
    x, y, z : float
        Position in lattice units.
    seed : int
        Non-negative seed; different seeds give independent patterns.

    Returns
    -------
    float
        Noise value, zero on the (seed-shifted) lattice points, roughly in [-1, 1]
        (std ≈ 0.27).
    """
    x += _seed_shift(seed, 0)
    y += _seed_shift(seed, 1)
    z += _seed_shift(seed, 2)
    x0 = math.floor(x)
    y0 = math.floor(y)
    z0 = math.floor(z)
    fx = x - x0
    fy = y - y0
    fz = z - z0
    ix = int(x0) & (LATTICE_PERIOD - 1)
    iy = int(y0) & (LATTICE_PERIOD - 1)
    iz = int(z0) & (LATTICE_PERIOD - 1)
    u = _fade(fx)
    v = _fade(fy)
    w = _fade(fz)
    total = 0.0
    for dx in range(2):
        wx = u if dx else 1.0 - u
        px = _PERMUTATION[ix + dx]
        for dy in range(2):
            wy = v if dy else 1.0 - v
            pxy = _PERMUTATION[px + iy + dy]
            for dz in range(2):
                wz = w if dz else 1.0 - w
                g = _PERMUTATION[pxy + iz + dz] & 15
                total += wx * wy * wz * (_GRADIENTS[g, 0] * (fx - dx) + _GRADIENTS[g, 1]
                                         * (fy - dy) + _GRADIENTS[g, 2] * (fz - dz))
    return total


@njit(cache=True, fastmath=True)
def solid_texture(x, y, z, seed, scale_mm, footprint_mm):
    """Band-limited solid texture value at a surface point.

    Parameters
    ----------
    x, y, z : float
        Surface point in the object's own frame (mm).
    seed : int
        Texture seed of the material (non-negative).
    scale_mm : float
        Characteristic feature size (mm): the lattice cell of the second-coarsest octave.
    footprint_mm : float
        Size of one pixel at the surface point (mm): distance along the ray times the
        camera's angular pixel size.

    Returns
    -------
    float
        Texture value in [0, 1], mean 0.5; exactly 0.5 when even the coarsest octave
        would alias (the surface is too far away to show any texture).
    """
    total = 0.0
    weight_sq = 0.0
    cell = scale_mm * 2.0 ** COARSE_OCTAVES
    for octave in range(MAX_OCTAVES):
        cell_px = cell / footprint_mm
        weight = min(1.0, (cell_px - MIN_OCTAVE_PX) / (FULL_OCTAVE_PX - MIN_OCTAVE_PX))
        if weight <= 0.0:
            break
        # each octave has its own seed, so octaves are independent
        total += weight * gradient_noise(x / cell, y / cell, z / cell,
                                         seed * MAX_OCTAVES + octave)
        weight_sq += weight * weight
        cell *= 0.5
    if weight_sq == 0.0:
        return 0.5
    value = 0.5 + 0.5 * CONTRAST_GAIN * total / math.sqrt(weight_sq)
    return min(1.0, max(0.0, value))
