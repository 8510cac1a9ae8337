"""Simple projection: a bilinear splat without raster indices (``ply2image --disable-raster``)."""

from __future__ import annotations

import numpy as np

from transpec3d.raster import _average_kernel, _splat_kernel
from transpec3d.raster._pixel_state import N_AVERAGE_ROWS
from transpec3d.raster._checks import check_points, check_shape


def simple_projection(positions, values, shape) -> np.ndarray:
    """Project points into an image by splatting each onto its four neighbouring pixels.

    A point at ``(x, y)`` contributes to pixels ``(floor(x), floor(y))`` … ``(+1, +1)``
    with bilinear weights; each pixel takes the weighted mean of its candidates (a single
    candidate its value unchanged, even with weight 0; several with weights summing to 0
    give no value). Gaps between points further apart than a pixel stay empty — use
    :func:`transpec3d.raster.tmrp.tmrp` when raster indices are known.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Image positions ``(x, y)`` in pixels, centre of pixel (0, 0) at (0.0, 0.0); finite.
    values : array_like, shape (N,)
        Point values; finite.
    shape : tuple of int
        Output shape ``(H, W)``.

    Returns
    -------
    ndarray, shape (H, W), float64
        NaN where no point contributes.
    """
    height, width = check_shape(shape)
    positions, values = check_points(positions, values)
    acc = np.zeros((N_AVERAGE_ROWS, height * width))
    count = np.zeros(height * width, dtype=np.int32)
    _splat_kernel.splat_points(
        positions[:, 0].copy(), positions[:, 1].copy(), values, height, width, acc, count
    )
    image = np.empty((height, width))
    _average_kernel.finish_average(acc, count, image.reshape(-1))
    return image
