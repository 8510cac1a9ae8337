"""Numba kernels of TMRP: raster placement and triangle rasterisation (DESIGN.md §4.7).

The image is processed in horizontal bands, in parallel; each band keeps its own pixel
state (so memory stays near the size of the output) and visits the raster cells in the
reference program's order, so every pixel sees its candidates in that order. Storing every
candidate would take hundreds of MB for a 0.37 Mpx raster, so within a band the reference
filter is resolved on the fly:

1. The first pass accumulates all candidates of each pixel and tracks the reference
   candidate (the first, in the reference program's order, with the smallest / largest
   value) and the range of the candidates' raster indices.
2. :func:`_find_conflicts` marks the pixels where some candidate lies more than 1 raster
   step from the reference (foreground and background meet there; typically a few
   percent of the pixels) and clears their sums.
3. A second pass (``conflict_pass=True``) re-rasterises only the triangles touching a
   marked 8×8 tile and accumulates, in marked pixels, the candidates within ±1 of the
   reference.

Candidates of one pixel are produced in the reference program's order: raster cells row by
row, and within a cell the triangles (TL,TR,BL), (TR,BL,BR), (BL,BR,TL), (BR,TL,TR).
The inside test evaluates exactly the reference's expressions, so pixels on triangle edges
are decided identically; the barycentric weights use half the absolute cross products
instead of the reference's Heron formula, which cancels to NaN on some edges.

Pixel state of a band: ``acc`` and ``count`` as in :mod:`._average_kernel` (``acc`` with a
fourth column, the reference value, when filtering) and ``span`` (int16, one row per
pixel): the reference's raster index and the range of all candidates' raster indices.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from transpec3d.raster._average_kernel import (
    FIRST_VALUE,
    N_AVERAGE_COLUMNS,
    SUM_WEIGHT,
    SUM_WEIGHTED_VALUE,
    finish_average,
)

FILTER_NONE = 0
FILTER_MIN = 1
FILTER_MAX = 2

REFERENCE_VALUE = 3  # column of acc after the averaging columns
N_FILTER_ACC_COLUMNS = 4

# Columns of span.
REF_RX = 0
REF_RY = 1
LOW_RX = 2
HIGH_RX = 3
LOW_RY = 4
HIGH_RY = 5
N_SPAN_COLUMNS = 6

TILE_SHIFT = 3  # conflict tiles of 8×8 pixels
# Triangles with |twice the area| below this times (W + H + largest |coordinate|)² are
# slivers: rounding errors of the edge signs (~1e-15 relative) may reach their area.
_SLIVER_RATIO = 1e-12
# Pixels this far (px) outside the vertices' x or y range are still tested exactly.
_BOX_MARGIN = 1e-6

# The triangles of a cell with corners (TL, TR, BL, BR) = (0, 1, 2, 3), in the reference's
# order; a cell with three corners uses the first row on its compacted corners.
_FULL_CELL_TRIANGLES = np.array([[0, 1, 2], [1, 2, 3], [2, 3, 0], [3, 0, 1]])


@njit(cache=True)
def place_on_raster(raster_x, raster_y, grid):
    """Write each point's index into `grid[raster_y, raster_x]` (grid pre-filled with -1).

    Returns
    -------
    duplicates : int
        How many points landed on an already used raster cell.
    first_duplicate : int
        Index of the first such point, -1 if none.
    """
    duplicates = 0
    first_duplicate = -1
    for i in range(raster_x.shape[0]):
        if grid[raster_y[i], raster_x[i]] >= 0:
            if duplicates == 0:
                first_duplicate = i
            duplicates += 1
        else:
            grid[raster_y[i], raster_x[i]] = i
    return duplicates, first_duplicate


@njit(cache=True, inline="always")
def _edge_sign(px, py, ax, ay, bx, by):
    # Literally the reference's orientation expression for (p, a, b), pivot b: the same
    # roundings give the same decision for pixels exactly on an edge.
    return (px - bx) * (ay - by) - (ax - bx) * (py - by)


@njit(cache=True, inline="always")
def _clamped_span(low, high, size):
    """Integer pixel range [floor(low), ceil(high)] clamped to [0, size-1]."""
    # Clamp before rounding: math.floor returns an int64, which far-away points overflow.
    first = math.floor(min(max(low, 0.0), size - 1.0))
    last = math.ceil(min(max(high, 0.0), size - 1.0))
    return first, last


@njit(cache=True, parallel=True)
def project_bands(grid, x, y, v, raster_x, raster_y, jump_limits, raster_filter,
                  band_height, width, threads, image, counts):
    """Project the raster cloud into `image` and `counts` (flat ``(H*W,)``, in place).

    Parameters are those of :func:`_rasterise_band`; `band_height` is the number of image
    rows per band. Worker ``t`` of `threads` takes bands ``t, t + threads, …`` and reuses
    one band's state for them, so memory stays at a few bands and pages are not faulted
    in again for every band.
    """
    height = image.shape[0] // width
    cell_row_low, cell_row_high = _cell_row_extents(grid, y)
    n_bands = (height + band_height - 1) // band_height
    band_pixels = band_height * width
    filtering = raster_filter != FILTER_NONE
    tile = 1 << TILE_SHIFT
    tile_shape = ((band_height + tile - 1) // tile, (width + tile - 1) // tile)
    acc_of = np.empty((threads, band_pixels,
                       N_FILTER_ACC_COLUMNS if filtering else N_AVERAGE_COLUMNS))
    count_of = np.empty((threads, band_pixels), dtype=np.int32)
    span_of = np.empty((threads, band_pixels if filtering else 0, N_SPAN_COLUMNS),
                       dtype=np.int16)
    conflict_of = np.empty((threads, band_pixels if filtering else 0), dtype=np.uint8)
    tiles_of = np.empty((threads,) + tile_shape, dtype=np.uint8)
    for thread in prange(threads):
        for band in range(thread, n_bands, threads):
            _project_band(grid, x, y, v, raster_x, raster_y, cell_row_low, cell_row_high,
                          height, width, band * band_height, band_height, jump_limits,
                          raster_filter, acc_of[thread], count_of[thread], span_of[thread],
                          conflict_of[thread], tiles_of[thread], image, counts)


@njit(cache=True)
def _project_band(grid, x, y, v, raster_x, raster_y, cell_row_low, cell_row_high, height,
                  width, band_top, band_height, jump_limits, raster_filter, acc_buffer,
                  count_buffer, span_buffer, conflict_buffer, conflict_tiles, image, counts):
    """One band: clear the state buffers, rasterise, resolve conflicts, write results."""
    band_bottom = min(height, band_top + band_height)
    pixels = (band_bottom - band_top) * width
    filtering = raster_filter != FILTER_NONE
    acc = acc_buffer[:pixels]
    count = count_buffer[:pixels]
    span = span_buffer[:pixels]
    conflict = conflict_buffer[:pixels]
    acc[:] = 0.0
    count[:] = 0
    conflict[:] = 0
    conflict_tiles[:] = 0
    # span needs no clearing: a pixel's first candidate initialises it.
    _rasterise_band(grid, x, y, v, raster_x, raster_y, cell_row_low, cell_row_high,
                    height, width, band_top, band_bottom, jump_limits, raster_filter,
                    False, conflict, conflict_tiles, acc, count, span)
    if filtering and _find_conflicts(width, acc, count, span, conflict, conflict_tiles):
        _rasterise_band(grid, x, y, v, raster_x, raster_y, cell_row_low, cell_row_high,
                        height, width, band_top, band_bottom, jump_limits,
                        raster_filter, True, conflict, conflict_tiles, acc, count, span)
    first = band_top * width
    finish_average(acc, count, image[first:first + pixels])
    counts[first:first + pixels] = count


@njit(cache=True)
def _cell_row_extents(grid, y):
    """Smallest and largest image y of the points of each row of cells (inf/-inf: none)."""
    rows = grid.shape[0] - 1
    low = np.full(rows, np.inf)
    high = np.full(rows, -np.inf)
    for cy in range(rows):
        for row in range(cy, cy + 2):
            for cx in range(grid.shape[1]):
                index = grid[row, cx]
                if index >= 0:
                    low[cy] = min(low[cy], y[index])
                    high[cy] = max(high[cy], y[index])
    return low, high


@njit(cache=True)
def _rasterise_band(
    grid, x, y, v, raster_x, raster_y, cell_row_low, cell_row_high, height, width,
    band_top, band_bottom, jump_limits, raster_filter, conflict_pass, conflict,
    conflict_tiles, acc, count, span,
):
    """Rasterise the 2×2 cells of the raster `grid` (point indices, -1 empty) into a band.

    Parameters
    ----------
    grid : ndarray (RH, RW) int32
    x, y, v : ndarray (N,) float64
        Image positions and values of the points.
    raster_x, raster_y : ndarray (N,) int16
        Raster indices relative to the grid origin.
    cell_row_low, cell_row_high : ndarray (RH-1,) float64
        Image y extent of each row of cells, to skip rows far from the band.
    height, width : int
        Image size.
    band_top, band_bottom : int
        The band's image rows ``[band_top, band_bottom)``; pixel ``p`` of the band state
        is image pixel ``(p % width, band_top + p // width)``.
    jump_limits : ndarray (RH-1, RW-1) float64
        Per cell: triangles whose vertex values differ by more are skipped (inf: off).
    raster_filter : int
        ``FILTER_NONE``, ``FILTER_MIN`` or ``FILTER_MAX``.
    conflict_pass : bool
        False: first pass over all pixels. True: second pass over pixels marked in
        `conflict` (flat, uint8) whose tiles are marked in `conflict_tiles` (2-D, uint8).
    acc, count, span : ndarray
        Pixel state of the band (see the module docstring), updated in place.
    """
    # Everything is in this one function on purpose: helpers taking arrays cost reference
    # counting per call, which dominated the run time (millions of candidates).
    corner = np.empty(4, dtype=np.int64)
    for cy in range(grid.shape[0] - 1):
        # Its triangles cover rows floor(low) .. ceil(high); inf / -inf: an empty row.
        if cell_row_high[cy] <= band_top - 1 or cell_row_low[cy] >= band_bottom:
            continue
        if conflict_pass:
            # Skip the row of cells when no tile row it reaches holds a conflict.
            first_tile_row = max(int(math.floor(cell_row_low[cy])) - band_top, 0) >> TILE_SHIFT
            last_tile_row = (min(int(math.ceil(cell_row_high[cy])), band_bottom - 1)
                             - band_top) >> TILE_SHIFT
            if not conflict_tiles[first_tile_row:last_tile_row + 1].any():
                continue
        for cx in range(grid.shape[1] - 1):
            present = 0
            for dy in range(2):
                for dx in range(2):
                    index = grid[cy + dy, cx + dx]
                    if index >= 0:
                        corner[present] = index
                        present += 1
            if present < 3:
                continue
            if conflict_pass and not _cell_touches_marked_tile(
                corner, present, x, y, width, band_top, band_bottom, conflict_tiles
            ):
                continue
            # Four corners: both diagonals, four overlapping triangles. Three: one triangle
            # of the present corners in TL, TR, BL, BR order (the compaction above).
            for triangle in range(4 if present == 4 else 1):
                i0 = corner[_FULL_CELL_TRIANGLES[triangle, 0]]
                i1 = corner[_FULL_CELL_TRIANGLES[triangle, 1]]
                i2 = corner[_FULL_CELL_TRIANGLES[triangle, 2]]
                x0, y0, v0 = x[i0], y[i0], v[i0]
                x1, y1, v1 = x[i1], y[i1], v[i1]
                x2, y2, v2 = x[i2], y[i2], v[i2]
                rx0, ry0 = raster_x[i0], raster_y[i0]
                rx1, ry1 = raster_x[i1], raster_y[i1]
                rx2, ry2 = raster_x[i2], raster_y[i2]
                if max(v0, v1, v2) - min(v0, v1, v2) > jump_limits[cy, cx]:
                    continue
                low_x, high_x = min(x0, x1, x2), max(x0, x1, x2)
                low_y, high_y = min(y0, y1, y2), max(y0, y1, y2)
                first_x, last_x = _clamped_span(low_x, high_x, width)
                if first_x == last_x:
                    continue
                first_y, last_y = _clamped_span(low_y, high_y, height)
                if first_y == last_y:
                    continue
                # Each edge sign is monotone along a row (rounding is monotone), so a row's
                # inside pixels are one run and the scan can stop after it; and pixels
                # beyond the vertices' x or y range by more than rounding can reach are
                # outside. Both fail only for slivers, where rounding may also pass the
                # opposite orientation's test: those get the reference's full box.
                magnitude = width + height + max(abs(low_x), abs(high_x), abs(low_y),
                                                 abs(high_y))
                twice_area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                single_run = abs(twice_area) > _SLIVER_RATIO * magnitude * magnitude
                if single_run:
                    first_x = max(first_x, math.ceil(max(low_x - _BOX_MARGIN, -1.0)))
                    last_x = min(last_x, math.floor(min(high_x + _BOX_MARGIN, width)))
                    first_y = max(first_y, math.ceil(max(low_y - _BOX_MARGIN, -1.0)))
                    last_y = min(last_y, math.floor(min(high_y + _BOX_MARGIN, height)))
                # The reference's skip rule above uses the whole image; now the band.
                first_y = max(first_y, band_top) - band_top
                last_y = min(last_y, band_bottom - 1) - band_top
                if first_y > last_y or first_x > last_x:
                    continue
                for py_int in range(first_y, last_y + 1):
                    py = float(py_int + band_top)
                    entered = False
                    for px_int in range(first_x, last_x + 1):
                        px = float(px_int)
                        d01 = _edge_sign(px, py, x0, y0, x1, y1)
                        d12 = _edge_sign(px, py, x1, y1, x2, y2)
                        d20 = _edge_sign(px, py, x2, y2, x0, y0)
                        has_negative = (d01 < 0.0) | (d12 < 0.0) | (d20 < 0.0)
                        has_positive = (d01 > 0.0) | (d12 > 0.0) | (d20 > 0.0)
                        if has_negative & has_positive:
                            if entered and single_run:
                                break
                            continue
                        entered = True
                        pixel = py_int * width + px_int
                        if conflict_pass and conflict[pixel] == 0:
                            continue
                        # Twice the areas of the sub-triangles opposite vertex 0, 1, 2.
                        a0 = abs(d12)
                        a1 = abs(d20)
                        a2 = abs(d01)
                        total = a0 + a1 + a2
                        if total == 0.0:
                            # Degenerate (collinear) triangle: no barycentric weights.
                            continue
                        inverse_total = 1.0 / total
                        w0 = a0 * inverse_total
                        w1 = a1 * inverse_total
                        w2 = a2 * inverse_total
                        value = v0 * w0 + v1 * w1 + v2 * w2
                        # The candidate takes the raster index of its heaviest vertex;
                        # ties go to the later vertex.
                        rx, ry, weight = rx0, ry0, w0
                        if w1 >= weight:
                            rx, ry, weight = rx1, ry1, w1
                        if w2 >= weight:
                            rx, ry, weight = rx2, ry2, w2
                        if conflict_pass and (
                            abs(rx - span[pixel, REF_RX]) > 1
                            or abs(ry - span[pixel, REF_RY]) > 1
                        ):
                            continue
                        n = count[pixel]
                        if n == 0:
                            acc[pixel, FIRST_VALUE] = value
                        count[pixel] = n + 1
                        acc[pixel, SUM_WEIGHT] += weight
                        acc[pixel, SUM_WEIGHTED_VALUE] += weight * value
                        if conflict_pass or raster_filter == FILTER_NONE:
                            continue
                        if n == 0:
                            acc[pixel, REFERENCE_VALUE] = value
                            span[pixel, REF_RX] = rx
                            span[pixel, REF_RY] = ry
                            span[pixel, LOW_RX] = rx
                            span[pixel, HIGH_RX] = rx
                            span[pixel, LOW_RY] = ry
                            span[pixel, HIGH_RY] = ry
                            continue
                        reference = acc[pixel, REFERENCE_VALUE]
                        if (raster_filter == FILTER_MIN and value < reference) or (
                            raster_filter == FILTER_MAX and value > reference
                        ):
                            acc[pixel, REFERENCE_VALUE] = value
                            span[pixel, REF_RX] = rx
                            span[pixel, REF_RY] = ry
                        span[pixel, LOW_RX] = min(span[pixel, LOW_RX], rx)
                        span[pixel, HIGH_RX] = max(span[pixel, HIGH_RX], rx)
                        span[pixel, LOW_RY] = min(span[pixel, LOW_RY], ry)
                        span[pixel, HIGH_RY] = max(span[pixel, HIGH_RY], ry)


@njit(cache=True)
def _cell_touches_marked_tile(corner, present, x, y, width, band_top, band_bottom,
                              conflict_tiles):
    """Does the pixel box of the cell's present corners reach a marked tile of the band?

    Called once per cell in the conflict pass only, so its reference counting is cheap
    next to the four triangle setups it saves.
    """
    low_x = high_x = x[corner[0]]
    low_y = high_y = y[corner[0]]
    for k in range(1, present):
        low_x = min(low_x, x[corner[k]])
        high_x = max(high_x, x[corner[k]])
        low_y = min(low_y, y[corner[k]])
        high_y = max(high_y, y[corner[k]])
    first_x, last_x = _clamped_span(low_x, high_x, width)
    # Clamped to the band: a cell outside it may answer True, which only costs time.
    first_y, last_y = _clamped_span(low_y - band_top, high_y - band_top,
                                    band_bottom - band_top)
    for tile_y in range(first_y >> TILE_SHIFT, (last_y >> TILE_SHIFT) + 1):
        for tile_x in range(first_x >> TILE_SHIFT, (last_x >> TILE_SHIFT) + 1):
            if conflict_tiles[tile_y, tile_x]:
                return True
    return False


@njit(cache=True)
def _find_conflicts(width, acc, count, span, conflict, conflict_tiles):
    """Mark pixels holding a candidate more than 1 raster step from their reference.

    Their count and sums are cleared for the conflict pass; each marked pixel's tile is
    marked too. Returns the number of marked pixels.
    """
    marked = 0
    for pixel in range(count.shape[0]):
        if count[pixel] == 0:
            continue
        ref_rx = span[pixel, REF_RX]
        ref_ry = span[pixel, REF_RY]
        if (
            span[pixel, HIGH_RX] - ref_rx > 1
            or ref_rx - span[pixel, LOW_RX] > 1
            or span[pixel, HIGH_RY] - ref_ry > 1
            or ref_ry - span[pixel, LOW_RY] > 1
        ):
            marked += 1
            conflict[pixel] = 1
            conflict_tiles[(pixel // width) >> TILE_SHIFT, (pixel % width) >> TILE_SHIFT] = 1
            count[pixel] = 0
            acc[pixel, SUM_WEIGHT] = 0.0
            acc[pixel, SUM_WEIGHTED_VALUE] = 0.0
    return marked
