"""Layout of the per-pixel state the projection kernels accumulate (no numba here).

The kernels (:mod:`._tmrp_kernel`, :mod:`._splat_kernel`, :mod:`._average_kernel`) and
their callers share these constants; keeping them free of numba lets a caller allocate the
state and call the ahead-of-time compiled kernels without starting numba's JIT.

Candidates of pixel ``p = y * W + x`` are reduced the way the reference program
``ply2image`` does: no candidate → invalid; exactly one → its value unchanged (even with
weight 0); several → the weight-averaged value, or invalid when their weights sum to 0.
The accumulators live in ``acc``, one row per quantity below (so that a loop over the
pixels reads each quantity contiguously), plus ``count[p]`` (int32). Kernels add a
candidate as::

    if count[p] == 0:
        acc[FIRST_VALUE, p] = value   # a lone candidate is returned bit-exactly
    count[p] += 1
    acc[SUM_WEIGHT, p] += weight
    acc[SUM_WEIGHTED_VALUE, p] += weight * value

(written out in each kernel: a helper taking arrays costs reference counting per call).
TMRP instead sets the sums at a pixel's first candidate, so its ``acc`` needs no clearing.
With a reference filter TMRP adds a fourth row, the reference value, and ``span``
(int16, one row of columns per pixel): the reference's raster index and the range of all
candidates' raster indices.
"""

from __future__ import annotations

import threading

import numpy as np

FIRST_VALUE = 0
SUM_WEIGHT = 1
SUM_WEIGHTED_VALUE = 2
N_AVERAGE_ROWS = 3
REFERENCE_VALUE = 3  # row of acc after the averaging rows, when filtering
N_FILTER_ACC_ROWS = 4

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

# Log entries per band pixel that band_buffers provides (the kernel reports when a band
# needs more).
LOG_ENTRIES_PER_PIXEL = 1.0
# Where band_buffers' tuple holds log_value, whose length is the log's capacity.
_LOG_VALUE = 5


def band_buffers(band_height, width, raster_filter, channels=0, log_entries=None):
    """Allocate the TMRP pixel state of one band (``count`` 0, which each band leaves it,
    the rest undefined).

    Parameters
    ----------
    band_height, width : int
        Rows and columns of the band, pixels.
    raster_filter : int
        ``FILTER_NONE``, ``FILTER_MIN`` or ``FILTER_MAX``.
    channels : int
        Values per point projected besides the value (K; they need the log).
    log_entries : int, optional
        Capacity of the candidate log (default: ``LOG_ENTRIES_PER_PIXEL`` per pixel).

    Returns
    -------
    tuple of ndarray
        ``acc`` (3 or 4, P) float64, ``count`` (P,) int32, ``span`` (P or 0, 6) int16,
        ``log_head``, ``log_tail`` (P or 0,) int32, and the log: ``log_value``,
        ``log_weight`` (C,) float64, ``log_raster`` (C, 2) int16, ``log_next`` (C,) int32,
        ``log_channels`` (C, K) float64, with ``P = band_height * width`` and C entries
        (0 without a filter or channels).
    """
    pixels = band_height * width
    filtering = raster_filter != FILTER_NONE
    chained = pixels if filtering or channels else 0
    if log_entries is None:
        log_entries = int(LOG_ENTRIES_PER_PIXEL * pixels)
    log_entries = log_entries if chained else 0
    return (
        np.empty((N_FILTER_ACC_ROWS if filtering else N_AVERAGE_ROWS, pixels)),
        np.zeros(pixels, dtype=np.int32),
        np.empty((chained, N_SPAN_COLUMNS), dtype=np.int16),
        np.empty(chained, dtype=np.int32),
        np.empty(chained, dtype=np.int32),
        np.empty(log_entries),
        np.empty(log_entries),
        np.empty((log_entries, 2), dtype=np.int16),
        np.empty(log_entries, dtype=np.int32),
        np.empty((log_entries, channels)),
    )


class BandStatePool:
    """Band states kept from one projection for the next, of the latest band geometry.

    Fresh buffers of some MB cost the kernel page faults on first touch (several ms per
    projection on a virtual machine); reusing the last call's buffers avoids them. Holds at
    most the sets that one call used at once (one per worker thread). Thread-safe.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._key = None
        self._idle = []

    def take(self, band_height, width, raster_filter, channels=0, log_entries=0):
        """A band state as :func:`band_buffers` allocates it, with at least `log_entries`
        log entries (default capacity if fewer), reused if one is idle."""
        key = (band_height, width, raster_filter != FILTER_NONE, channels)  # the layout
        with self._lock:
            if key == self._key:
                for index, buffers in enumerate(self._idle):
                    if buffers[_LOG_VALUE].shape[0] >= log_entries:
                        return self._idle.pop(index)
        default = int(LOG_ENTRIES_PER_PIXEL * band_height * width)
        return band_buffers(band_height, width, raster_filter, channels,
                            max(log_entries, default))

    def give_back(self, buffers, band_height, width, raster_filter, channels=0):
        """Keep `buffers` (taken for this geometry) for a later call."""
        key = (band_height, width, raster_filter != FILTER_NONE, channels)
        with self._lock:
            if key != self._key:
                self._key, self._idle = key, []
            self._idle.append(buffers)
