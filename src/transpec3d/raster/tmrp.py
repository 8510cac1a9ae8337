"""TMRP — Triangle-Mesh-Rasterization-Projection of a raster point cloud (docs/design.md §4.7).

A sensor that measures on a regular raster (camera pixels, projector phases) yields points
with a raster index ``(rx, ry)``. After the points are moved into a target image at
positions ``(x, y)``, TMRP triangulates every 2×2 raster cell (both diagonals when all four
corners exist) and rasterises the triangles into the image, interpolating the point values
barycentrically. A reference filter (``min`` or ``max`` value) keeps, per pixel, only the
candidates from raster neighbours of the extreme one, so that foreground and background
seen in the same pixel are not mixed.

This reproduces the reference program ``ply2image`` (Junger, Buch, Notni, Sensors 2023,
23(16), 7030) except for the sub-triangle areas: they are half the absolute cross product
here, where the reference uses Heron's formula and leaves NaN in some pixels that lie
exactly on a triangle edge.
"""

from __future__ import annotations

import functools
import os
import queue
import sys
import threading

import numpy as np

from transpec3d.errors import TranspecError
from transpec3d.raster._aot import tmrp_kernels
from transpec3d.raster._checks import check_points, check_shape
from transpec3d.raster._pixel_state import (
    FILTER_MAX,
    FILTER_MIN,
    FILTER_NONE,
    BandStatePool,
)
from transpec3d.raster.discontinuity import kept_triangles

RASTER_FILTERS = ("min", "max", "none")

# Refuse rasters whose bounding box is absurdly sparse (a wrong property picked as the
# raster index, say): the dense grid would not fit in memory.
_MAX_EMPTY_CELLS_PER_POINT = 64
_MIN_GRID_LIMIT = 1 << 22
# The image is rasterised in bands of rows, a few per thread (see _project_bands).
_BANDS_PER_THREAD = 16
_MIN_BAND_HEIGHT = 32
# Raster placement is split between threads from this many points per thread on.
_MIN_POINTS_PER_THREAD = 50_000
# The band states of the last projection, reused by the next.
_BAND_STATES = BandStatePool()
_POOL_LOCK = threading.Lock()
# Raster indices are kept as int16 in the pixel state of a band (12 bytes per pixel).
_MAX_RASTER_SIDE = np.iinfo(np.int16).max


def tmrp(
    positions,
    values,
    raster_index,
    shape,
    raster_filter="min",
    *,
    discontinuity="off",
    max_value_jump=None,
    relative_value_jump=None,
    kept_cells=None,
    return_counts=False,
    extra_values=None,
    point_variances=None,
):
    """Project a raster point cloud densely into an image with TMRP.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Image positions ``(x, y)`` of the points in pixels; the centre of pixel (0, 0) is
        at (0.0, 0.0). Must be finite.
    values : array_like, shape (N,)
        Value of each point (depth in mm, disparity in px, …). Must be finite.
    raster_index : array_like of int, shape (N,2)
        Raster index ``(rx, ry)`` of each point; unique, and integer-valued if given as
        floats.
    shape : tuple of int
        Output image shape ``(H, W)``.
    raster_filter : {'min', 'max', 'none'}
        Reference filter: per pixel keep only the candidates whose raster index is within
        ±1 of the candidate with the smallest (``min``: nearest depth) or largest (``max``:
        nearest disparity) value; ``none`` keeps all.
    discontinuity : {'off', 'auto'}
        ``off`` (the reference's behaviour) rasterises every triangle, also those
        bridging two objects with a "rubber sheet" from foreground to background.
        ``auto`` drops a triangle when one of its edges departs from the linear
        continuation of the values along its raster line on both sides, by far more than
        the neighbours' slope and the cloud's noise (see
        :func:`~transpec3d.raster.discontinuity.continuation_cuts`): steps between objects
        are cut, slanted and curved surfaces keep their triangles. Needs no threshold.
    max_value_jump : float, optional
        Not in the reference, off by default; not with ``auto``. Drop every triangle whose
        largest difference between its vertex values exceeds this (value units).
    relative_value_jump : float, optional
        Like `max_value_jump`, as a multiple of the local value step around the triangle's
        cell (see :func:`~transpec3d.raster.discontinuity.local_value_steps`): a jump well
        above the steps of the neighbouring cells is a discontinuity, a steep surface is
        not. If both are given, the smaller limit applies.
    kept_cells : ndarray, shape (RH-1, RW-1), uint8, optional
        The triangles to keep, decided by the caller (annotate decides them in 3D): bit t
        of the cell whose top-left corner is raster index ``min(raster_index) + (cx, cy)``
        keeps its triangle t (see :func:`~transpec3d.raster.discontinuity.kept_triangles`
        for the order), RH × RW being the raster's bounding box. Only with
        ``discontinuity='off'`` and no value jump limit.
    return_counts : bool
        Also return how many candidates each pixel kept (after the filter).
    extra_values : array_like, shape (K, N), optional
        More values per point (finite): also return their projections, each averaged over
        exactly the candidates that `values` kept per pixel.
    point_variances : array_like, shape (N,), optional
        Variance of each point's value (value units squared, finite, >= 0), independent
        between points: also return the variance of each pixel's value (see Notes).

    Returns
    -------
    image : ndarray, shape (H, W), float64
        Projected values, NaN where no candidate remains.
    counts : ndarray, shape (H, W), int32
        Only with ``return_counts=True``: candidates kept per pixel.
    extra : ndarray, shape (K, H, W), float64
        Only with `extra_values`: their projections, NaN where `image` is.
    variance : ndarray, shape (H, W), float64
        Only with `point_variances`: ``Σ cᵢ² σᵢ²`` over the points whose values make the
        pixel's, ``cᵢ`` the weight of point i in it (inside one triangle its barycentric
        weight), NaN where `image` is.

    Raises
    ------
    TranspecError
        Non-finite positions or values, duplicate or non-integer raster indices, a raster
        smaller than 2×2 or larger than 32767 per side, a bad shape or filter name, an
        unknown discontinuity rule or ``auto`` together with a value jump limit, or
        `kept_cells` of the wrong shape or together with a rule.

    Notes
    -----
    The image is rasterised in bands of rows on ``NUMBA_NUM_THREADS`` Python threads (by
    default one per core; the kernel releases the GIL). The threads and the bands' state
    (about 5 MB per thread for a 1680-pixel-wide image) are kept for the next call, which
    then faults in no fresh memory. ``make`` compiles the kernel ahead
    of time (:mod:`._aot`); without that, its first call ever compiles it with numba's JIT
    (about 20 s) and caches the machine code beside the module.

    The extra values and the variance's four parts (see :func:`_class_deviations`, whose
    squares the kernel sums) are channels of the same projection: each candidate
    interpolates them with its weights, and each pixel averages those of the candidates its
    value keeps. The variance is exact
    for the pixels whose candidates come from one raster cell (most of them) and an upper
    bound for those with candidates of several cells.

    Examples
    --------
    A single triangle (three points of a 2×2 raster): at pixel (1, 1) the barycentric
    weights are (1/2, 1/4, 1/4), so the variance is (1/4 + 1/16 + 1/16)·1:

    >>> import numpy as np
    >>> positions = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    >>> image, variance = tmrp(positions, [1.0, 2.0, 3.0], [[0, 0], [1, 0], [0, 1]], (5, 5),
    ...                        "max", point_variances=[1.0, 1.0, 1.0])
    >>> float(image[1, 1]), float(variance[1, 1])
    (1.75, 0.375)
    """
    height, width = check_shape(shape)
    positions, values = check_points(positions, values)
    if raster_filter not in RASTER_FILTERS:
        raise TranspecError(
            f"unknown raster filter {raster_filter!r}; use one of {', '.join(RASTER_FILTERS)}"
        )
    grid, cell_row_low, cell_row_high = place_points_on_raster(raster_index, positions)
    if kept_cells is None:
        kept = kept_triangles(values, positions, grid, discontinuity, max_value_jump,
                              relative_value_jump)
    else:
        kept = _checked_kept_cells(kept_cells, grid.shape, discontinuity, max_value_jump,
                                   relative_value_jump)

    filter_code = {"none": FILTER_NONE, "min": FILTER_MIN, "max": FILTER_MAX}[raster_filter]
    channels = _companion_channels(positions, grid, extra_values, point_variances)
    # the extra values' projections, then the variance: the sum of the squares of the rest
    extra_count = len(channels) - (4 if point_variances is not None else 0)
    image = np.empty((height, width))
    counts = np.empty((height if return_counts else 0, width), dtype=np.int32)
    channel_images = np.empty((extra_count + (point_variances is not None), height, width))
    _project_bands(grid, positions, values, cell_row_low, cell_row_high, kept, filter_code,
                   image, counts, channels, extra_count, channel_images)
    outputs = (image,) + ((counts,) if return_counts else ())
    if extra_values is not None:
        outputs += (channel_images[:extra_count],)
    if point_variances is not None:
        outputs += (channel_images[extra_count],)
    return image if len(outputs) == 1 else outputs


def _companion_channels(positions, grid, extra_values, point_variances):
    """The values (K, N) projected beside the points' values: the rows of `extra_values`,
    then, with `point_variances`, their four :func:`_class_deviations` (checked: finite,
    variances >= 0)."""
    rows = []
    if extra_values is not None:
        extra = np.asarray(extra_values, dtype=np.float64)
        if extra.ndim != 2:
            raise TranspecError(f"extra values must have shape (K, {len(positions)}), got "
                                f"{extra.shape}")
        rows += [check_points(positions, row)[1] for row in extra]
    if point_variances is not None:
        _, point_variances = check_points(positions, point_variances)
        if (point_variances < 0).any():
            raise TranspecError("point variances must be >= 0")
        rows += list(_class_deviations(grid, point_variances))
    return np.stack(rows) if rows else np.empty((0, len(positions)))


def _class_deviations(grid, point_variances):
    """``σᵢ`` of the points of each of the four corner classes (4, N), 0 for the others.

    A pixel's value is linear in the point values, ``Σ cᵢ vᵢ``, but TMRP averages them
    linearly, so the squares are taken per class of points: the four corners of a raster
    cell have distinct classes ``(rx mod 2) + 2 (ry mod 2)``, so projecting ``σᵢ`` of one
    class (0 for the others) gives ``cᵢ σᵢ`` of that corner of the pixel's cell, and the
    squares of the four projections add up to the variance ``Σ cᵢ² σᵢ²``. Candidates of
    several cells may hold two points of one class: their terms then add before squaring
    (an upper bound, as the terms are >= 0).
    """
    rows, columns = np.nonzero(grid >= 0)
    point_class = np.empty(len(point_variances), dtype=np.int8)
    point_class[grid[rows, columns]] = (columns & 1) + 2 * (rows & 1)
    deviations = np.sqrt(point_variances)
    return np.stack([np.where(point_class == corner_class, deviations, 0.0)
                     for corner_class in range(4)])


def _checked_kept_cells(kept_cells, grid_shape, discontinuity, max_value_jump,
                        relative_value_jump):
    """`kept_cells` as the kernel's keep bits; refused with a rule of its own or the wrong
    shape."""
    if discontinuity != "off" or max_value_jump is not None or relative_value_jump is not None:
        raise TranspecError("kept_cells gives the triangles to keep; it cannot be combined "
                            "with a discontinuity rule or a value jump limit")
    expected = (grid_shape[0] - 1, grid_shape[1] - 1)
    kept = np.ascontiguousarray(kept_cells, dtype=np.uint8)
    if kept.shape != expected:
        raise TranspecError(f"kept_cells must have one entry per raster cell, shape "
                            f"{expected}, got {kept.shape}")
    return kept


def place_points_on_raster(raster_index, positions):
    """Validate raster indices and build the dense raster grid.

    Parameters
    ----------
    raster_index : array_like, shape (N, 2)
        Raster index ``(rx, ry)`` per point, integers (or integer-valued floats).
    positions : ndarray, shape (N, 2), float64, C-contiguous
        Image position ``(x, y)`` of each point (px), for the y extent of each row of cells.

    Returns
    -------
    grid : ndarray, shape (RH, RW), int32
        Point index at each raster position (relative to the raster's minimum corner),
        -1 where there is none.
    cell_row_low, cell_row_high : ndarray, shape (RH-1,), float64
        Smallest and largest image y of the points of each row of cells (inf / -inf:
        none).
    """
    n_points = positions.shape[0]
    index = np.asarray(raster_index)
    if index.ndim != 2 or index.shape != (n_points, 2):
        raise TranspecError(f"raster index must have shape ({n_points}, 2), got {index.shape}")
    if not (np.issubdtype(index.dtype, np.integer) or np.issubdtype(index.dtype, np.bool_)):
        if not np.issubdtype(index.dtype, np.floating):
            raise TranspecError(f"raster index must be integers, got dtype {index.dtype}")
        bad = ~np.isfinite(index) | (index != np.floor(index))
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            raise TranspecError(
                f"raster index contains {int(bad.any(axis=1).sum())} non-integer value(s) "
                f"(first: point {row}, {tuple(index[row].tolist())})"
            )
    if n_points == 0:
        raise TranspecError("raster interpolation needs at least 2 raster columns and 2 rows; "
                            "the cloud is empty")
    given = index
    if index.dtype == np.int32:  # what sensors and our files use: no copy
        index = np.ascontiguousarray(index)
    else:
        index = _shifted_to_int32(index)
    kernels = tmrp_kernels()
    threads = max(1, min(_thread_count(), n_points // _MIN_POINTS_PER_THREAD))
    chunk = -(-n_points // threads)
    bounds = _in_threads(threads, lambda worker: kernels.raster_bounds(
        index[worker * chunk:(worker + 1) * chunk]))
    low_x, high_x, low_y, high_y = (min(b[0] for b in bounds), max(b[1] for b in bounds),
                                    min(b[2] for b in bounds), max(b[3] for b in bounds))
    raster_width = high_x - low_x + 1
    raster_height = high_y - low_y + 1
    _check_raster_sides(raster_width, raster_height)
    if raster_width * raster_height > max(_MAX_EMPTY_CELLS_PER_POINT * n_points,
                                           _MIN_GRID_LIMIT):
        raise TranspecError(
            f"raster indices span {raster_width}x{raster_height} cells for only {n_points} "
            "points; is the raster property the right one?"
        )
    grid, row_low, row_high, duplicates, first = _placed(kernels, index, low_x, low_y,
                                                          positions, raster_height,
                                                          raster_width, threads)
    if duplicates:
        rx, ry = given[first]
        raise TranspecError(
            f"{duplicates} point(s) reuse a raster index already taken "
            f"(first: point {first} at raster index {rx}x{ry})"
        )
    return grid, np.minimum(row_low[:-1], row_low[1:]), np.maximum(row_high[:-1], row_high[1:])


def _placed(kernels, index, low_x, low_y, positions, raster_height, raster_width, threads):
    """The raster grid of the points and each grid row's image y range, placed by `threads`
    threads (each a range of points), and the duplicates as one thread would count them.

    Returns ``(grid, row_low, row_high, duplicates, first_duplicate)``.
    """
    n_points = index.shape[0]
    chunk = -(-n_points // threads)
    grid = np.full((raster_height, raster_width), -1, dtype=np.int32)
    row_low = np.full((threads, raster_height), np.inf)
    row_high = np.full((threads, raster_height), -np.inf)
    placed = _in_threads(threads, lambda worker: kernels.place_on_raster(
        index, low_x, low_y, worker * chunk, min(n_points, (worker + 1) * chunk), positions,
        grid, row_low[worker], row_high[worker]))
    duplicates = sum(part[0] for part in placed)
    if threads > 1 and (duplicates or np.count_nonzero(grid >= 0) != n_points):
        # A duplicate across the threads' ranges may have been missed, or counted at the
        # later point: one thread counts them in point order.
        return _placed(kernels, index, low_x, low_y, positions, raster_height, raster_width,
                       1)
    first = min((part[1] for part in placed if part[0]), default=-1)
    return grid, row_low.min(axis=0), row_high.max(axis=0), duplicates, first


def _check_raster_sides(raster_width, raster_height):
    """Refuse a raster narrower than 2 or wider than ``_MAX_RASTER_SIDE`` on a side."""
    if raster_width < 2 or raster_height < 2:
        raise TranspecError(
            "raster interpolation needs at least 2 raster columns and 2 rows, got "
            f"{raster_width}x{raster_height}"
        )
    if max(raster_width, raster_height) > _MAX_RASTER_SIDE:
        raise TranspecError(
            f"raster indices span {raster_width}x{raster_height}; at most {_MAX_RASTER_SIDE} "
            "per side is supported"
        )


def _shifted_to_int32(index):
    """Integer-valued raster indices (N, 2) of another type, minus their minimum, as int32."""
    wide = np.ascontiguousarray(index, dtype=np.int64)
    low = wide.min(axis=0)
    width, height = (wide.max(axis=0) - low + 1).tolist()
    _check_raster_sides(width, height)
    return (wide - low).astype(np.int32)


def _project_bands(grid, positions, values, cell_row_low, cell_row_high, kept, filter_code,
                   image, counts, channels, squared_from, channel_images):
    """Run the band kernel over all bands of `image`, `counts` and `channel_images` (the
    projections (·, H, W) of the values `channels` (K, N), those from `squared_from` on as
    the sum of their squares), on several threads.

    Each worker takes the next band not yet taken until none is left (a worker that the
    machine's other processes slow down takes fewer), with one band's state for all of
    them (kept for the next call), so memory stays at a few bands and pages are not
    faulted in again per band. The kernel releases the GIL, so plain Python threads run it
    in parallel; the calling thread is worker 0.
    """
    height, width = image.shape
    threads = max(1, min(_thread_count(), height // _MIN_BAND_HEIGHT))
    band_height = max(_MIN_BAND_HEIGHT, -(-height // (_BANDS_PER_THREAD * threads)))
    kernels = tmrp_kernels()
    band_tops = iter(range(0, height, band_height))  # next() is atomic under the GIL

    flat_channel_images = channel_images.reshape(len(channel_images), height * width)

    def run_worker(_):
        buffers = _BAND_STATES.take(band_height, width, filter_code, len(channels))
        for top in band_tops:
            while True:
                _, needed = kernels.project_bands(
                    grid, positions, values, cell_row_low, cell_row_high, kept,
                    filter_code, top, band_height, height, *buffers, image, counts,
                    channels, squared_from, flat_channel_images)
                if not needed:
                    break
                # The band's candidate log ran full (folds piling many cells onto few
                # pixels): it is redone with a larger one.
                buffers = _BAND_STATES.take(band_height, width, filter_code, len(channels),
                                            2 * needed)
        _BAND_STATES.give_back(buffers, band_height, width, filter_code, len(channels))

    _in_threads(threads, run_worker)


def _in_threads(threads, work):
    """``[work(0), …, work(threads - 1)]``, run at once; the calling thread runs ``work(0)``.

    The kernels release the GIL, so plain Python threads (kept between calls) run them in
    parallel. An exception of any worker is raised once all have finished.
    """
    if threads == 1:
        return [work(0)]
    with _POOL_LOCK:  # one projection at a time uses the pool's mailboxes
        mailboxes = _worker_threads(threads - 1, os.getpid())
        for worker, (inbox, _) in enumerate(mailboxes, start=1):
            inbox.put((work, worker))
        try:
            first = work(0)
        finally:  # even on an error here, the others finish before their arrays are dropped
            outcomes = [outbox.get() for _, outbox in mailboxes]
    for succeeded, outcome in outcomes:
        if not succeeded:
            raise outcome
    return [first] + [outcome for _, outcome in outcomes]


@functools.cache
def _worker_threads(count, process_id):
    """`count` daemon threads of this process (a forked child, whose copy has no threads, gets
    its own), each with an inbox of ``(work, worker)`` and an outbox of outcomes.

    Plain threads and queues rather than :mod:`concurrent.futures`, whose import (with
    :mod:`logging`) costs a ``transpec3d project`` process a few ms.
    """
    mailboxes = []
    for index in range(count):
        inbox, outbox = queue.SimpleQueue(), queue.SimpleQueue()
        threading.Thread(target=_serve, args=(inbox, outbox), daemon=True,
                         name=f"transpec3d-tmrp-{index + 1}").start()
        mailboxes.append((inbox, outbox))
    return mailboxes


def _serve(inbox, outbox):
    """Run each ``(work, worker)`` of `inbox`; put ``(True, result)`` or ``(False, error)``
    into `outbox`."""
    while True:
        work, worker = inbox.get()
        try:
            outbox.put((True, work(worker)))
        except BaseException as error:  # noqa: BLE001 - re-raised by the calling thread
            outbox.put((False, error))


def _thread_count():
    """Threads for the kernel: ``NUMBA_NUM_THREADS`` (default: the usable cores, as numba),
    or fewer where ``numba.set_num_threads`` lowered numba's own on the calling thread (a
    Dask task's kernels run on its one thread: :mod:`transpec3d.pipeline._dask`)."""
    numba = sys.modules.get("numba")
    if numba is not None and numba.get_num_threads() < numba.config.NUMBA_NUM_THREADS:
        return numba.get_num_threads()
    # Read here rather than from numba.config: importing numba costs 0.3 s.
    setting = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if setting:
        try:
            return max(1, int(setting))
        except ValueError:
            raise TranspecError(
                f"NUMBA_NUM_THREADS must be a positive integer, got {setting!r}"
            ) from None
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1
