"""Per-pixel weighted averaging of candidates: the simple splat finishes its image with
:func:`finish_average`, TMRP's kernel calls :func:`pixel_average` while it finishes a band.

The state layout and the reduction rule are in :mod:`._pixel_state`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from transpec3d.raster._pixel_state import FIRST_VALUE, SUM_WEIGHT, SUM_WEIGHTED_VALUE


@njit(cache=True)
def finish_average(acc, count, image):
    """Write the final value of every pixel into `image` (flat, ``(P,)``), NaN if none."""
    for pixel in range(count.shape[0]):
        image[pixel] = pixel_average(count[pixel], acc[FIRST_VALUE, pixel],
                                     acc[SUM_WEIGHT, pixel], acc[SUM_WEIGHTED_VALUE, pixel])


@njit(cache=True, inline="always")
def pixel_average(n, first_value, sum_weight, sum_weighted_value):
    """A pixel's value from its `n` candidates' sums, as :mod:`._pixel_state` describes.

    Scalar arguments only, so that kernels can call it per pixel without reference
    counting.
    """
    if n == 0:
        return np.nan
    if n == 1:
        return first_value
    if sum_weight == 0.0:
        return np.nan
    return sum_weighted_value / sum_weight
