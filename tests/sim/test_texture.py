"""The procedural solid texture: range, determinism, band limit at the pixel footprint."""

import numpy as np
import pytest
from numba import njit

from transpec3d.sim.texture import LATTICE_PERIOD, _seed_shift, gradient_noise, solid_texture


@njit(cache=True)
def _texture_grid(n, footprint, scale, seed, z):
    """Texture sampled once per pixel on an n × n grid of pitch `footprint` (mm)."""
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = solid_texture(j * footprint + 0.13, i * footprint + 0.29, z, seed, scale,
                                      footprint)
    return out


def _radial_power(image):
    """Fraction of the (mean-free) power in bands of spatial frequency (cycles per pixel)."""
    n = image.shape[0]
    power = np.abs(np.fft.fftshift(np.fft.fft2(image - image.mean()))) ** 2
    yy, xx = np.mgrid[-n // 2:n // 2, -n // 2:n // 2]
    radius = np.hypot(xx, yy) / n

    def band(low, high):
        return power[(radius >= low) & (radius < high)].sum() / power.sum()
    return band


def test_noise_vanishes_on_the_shifted_lattice_and_is_deterministic():
    seed = 4
    shift = [_seed_shift(seed, axis) for axis in range(3)]
    for corner in [(0, 0, 0), (3, -2, 7), (-5, 11, -1)]:
        point = [c - s for c, s in zip(corner, shift)]
        assert gradient_noise(*point, seed) == pytest.approx(0.0, abs=1e-9)
    assert gradient_noise(0.3, 1.7, -2.2, 9) == gradient_noise(0.3, 1.7, -2.2, 9)
    assert gradient_noise(0.3, 1.7, -2.2, 9) != gradient_noise(0.3, 1.7, -2.2, 10)
    assert gradient_noise(0.3 + LATTICE_PERIOD, 1.7, -2.2, 9) == pytest.approx(
        gradient_noise(0.3, 1.7, -2.2, 9), abs=1e-9)


def test_texture_range_mean_and_contrast():
    values = _texture_grid(200, 0.27, 2.0, 5, 1.0)
    assert values.min() >= 0.0 and values.max() <= 1.0
    assert values.mean() == pytest.approx(0.5, abs=0.03)
    assert 0.2 < values.std() < 0.35


def test_seeds_give_independent_patterns():
    a = _texture_grid(150, 0.27, 2.0, 1, 0.0).ravel()
    b = _texture_grid(150, 0.27, 2.0, 2, 0.0).ravel()
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.1


def test_texture_is_continuous_on_the_surface():
    x, y, z = 12.345, -6.7, 3.21
    step = 1e-5
    assert abs(solid_texture(x + step, y, z, 3, 2.0, 0.27)
               - solid_texture(x, y, z, 3, 2.0, 0.27)) < 1e-3


@pytest.mark.parametrize("footprint", [0.27, 0.54, 1.1])
def test_band_limited_at_the_footprint_yet_textured_for_a_matcher(footprint):
    """Sampled at one sample per pixel, almost no power lies near Nyquist (no aliasing) while
    a good share lies at 2-10 px periods (what a 5×5 matching window needs)."""
    band = _radial_power(_texture_grid(256, footprint, 2.0, 7, 0.5))
    assert band(0.35, 1.0) < 0.01
    assert band(0.1, 0.5) > 0.1


def test_too_far_to_resolve_gives_flat_grey():
    assert solid_texture(1.0, 2.0, 3.0, 1, 2.0, 100.0) == 0.5
