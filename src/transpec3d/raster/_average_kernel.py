"""Per-pixel weighted averaging of candidates, shared by TMRP and the simple splat.

Both projections produce, for each output pixel, candidates ``(value, weight)`` and reduce
them the way the reference program ``ply2image`` does: no candidate → invalid; exactly one
candidate → its value unchanged (even with weight 0); several → the weight-averaged value,
or invalid when their weights sum to 0.

The accumulators of pixel ``p = y * W + x`` live in one row ``acc[p]`` (one cache line
per pixel) with the columns below, plus ``count[p]`` (int32). Kernels add a candidate as::

    if count[p] == 0:
        acc[p, FIRST_VALUE] = value   # a lone candidate is returned bit-exactly
    count[p] += 1
    acc[p, SUM_WEIGHT] += weight
    acc[p, SUM_WEIGHTED_VALUE] += weight * value

(written out in each kernel: a helper taking arrays costs reference counting per call).
TMRP instead sets the sums at a pixel's first candidate, so its ``acc`` needs no clearing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

FIRST_VALUE = 0
SUM_WEIGHT = 1
SUM_WEIGHTED_VALUE = 2
N_AVERAGE_COLUMNS = 3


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
