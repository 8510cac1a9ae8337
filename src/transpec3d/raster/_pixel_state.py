"""Layout of the per-pixel state the projection kernels accumulate (no numba here).

The kernels (:mod:`._tmrp_kernel`, :mod:`._splat_kernel`, :mod:`._average_kernel`) and
their callers share these constants; keeping them free of numba lets a caller allocate the
state and call the ahead-of-time compiled kernels without starting numba's JIT.

Candidates of pixel ``p = y * W + x`` are reduced the way the reference program
``ply2image`` does: no candidate → invalid; exactly one → its value unchanged (even with
weight 0); several → the weight-averaged value, or invalid when their weights sum to 0.
The accumulators live in one row ``acc[p]`` with the columns below, plus ``count[p]``
(int32). Kernels add a candidate as::

    if count[p] == 0:
        acc[p, FIRST_VALUE] = value   # a lone candidate is returned bit-exactly
    count[p] += 1
    acc[p, SUM_WEIGHT] += weight
    acc[p, SUM_WEIGHTED_VALUE] += weight * value

(written out in each kernel: a helper taking arrays costs reference counting per call).
TMRP instead sets the sums at a pixel's first candidate, so its ``acc`` needs no clearing.
With a reference filter TMRP adds a fourth column, the reference value, and ``span``
(int16, one row per pixel): the reference's raster index and the range of all candidates'
raster indices.
"""

from __future__ import annotations

import numpy as np

FIRST_VALUE = 0
SUM_WEIGHT = 1
SUM_WEIGHTED_VALUE = 2
N_AVERAGE_COLUMNS = 3
REFERENCE_VALUE = 3  # column of acc after the averaging columns, when filtering
N_FILTER_ACC_COLUMNS = 4

FILTER_NONE = 0
FILTER_MIN = 1
FILTER_MAX = 2

# Columns of span.
REF_RX = 0
REF_RY = 1
LOW_RX = 2
HIGH_RX = 3
LOW_RY = 4
HIGH_RY = 5
N_SPAN_COLUMNS = 6

TILE_SHIFT = 3  # conflict tiles of 8×8 pixels


def band_buffers(band_height, width, raster_filter):
    """Allocate the TMRP pixel state of one band (contents undefined; cleared per band).

    Parameters
    ----------
    band_height, width : int
        Rows and columns of the band, pixels.
    raster_filter : int
        ``FILTER_NONE``, ``FILTER_MIN`` or ``FILTER_MAX``.

    Returns
    -------
    tuple of ndarray
        ``acc`` (P, 3 or 4) float64, ``count`` (P,) int32, ``span`` (P or 0, 6) int16,
        ``conflict`` (P or 0,) uint8 and ``conflict_tiles`` (tile rows, tile columns)
        uint8, with ``P = band_height * width``.
    """
    pixels = band_height * width
    filtering = raster_filter != FILTER_NONE
    tile = 1 << TILE_SHIFT
    return (
        np.empty((pixels, N_FILTER_ACC_COLUMNS if filtering else N_AVERAGE_COLUMNS)),
        np.empty(pixels, dtype=np.int32),
        np.empty((pixels if filtering else 0, N_SPAN_COLUMNS), dtype=np.int16),
        np.empty(pixels if filtering else 0, dtype=np.uint8),
        np.empty(((band_height + tile - 1) // tile, (width + tile - 1) // tile),
                 dtype=np.uint8),
    )
