"""Per-pixel weighted averaging of the simple splat's candidates.

The state layout and the reduction rule are in :mod:`._pixel_state`; TMRP's kernel applies
the same rule while it finishes a band.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from transpec3d.raster._pixel_state import FIRST_VALUE, SUM_WEIGHT, SUM_WEIGHTED_VALUE


@njit(cache=True)
def finish_average(acc, count, image):
    """Write the final value of every pixel into `image` (flat, ``(P,)``), NaN if none."""
    for pixel in range(count.shape[0]):
        n = count[pixel]
        if n == 0:
            image[pixel] = np.nan
        elif n == 1:
            image[pixel] = acc[pixel, FIRST_VALUE]
        elif acc[pixel, SUM_WEIGHT] == 0.0:
            image[pixel] = np.nan
        else:
            image[pixel] = acc[pixel, SUM_WEIGHTED_VALUE] / acc[pixel, SUM_WEIGHT]
