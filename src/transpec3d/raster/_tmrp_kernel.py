"""Numba kernels of TMRP: raster placement and triangle rasterisation (DESIGN.md §4.7).

The image is processed in horizontal bands of rows; :func:`project_band` does one band
with its own pixel state (so memory stays near the size of the output) and releases the
GIL, so the caller runs bands on several Python threads. It visits the raster cells in the
reference program's order, so every pixel sees its candidates in that order. Storing every
candidate would take hundreds of MB for a 0.37 Mpx raster, so within a band the reference
filter is resolved on the fly:

1. The first pass accumulates all candidates of each pixel and tracks the reference
   candidate (the first, in the reference program's order, with the smallest / largest
   value) and the range of the candidates' raster indices.
2. :func:`_find_conflicts` marks the pixels where some candidate lies more than 1 raster
   step from the reference (foreground and background meet there; typically a few
   percent of the pixels) and clears their counts.
3. A second pass (``conflict_pass=True``) re-rasterises only the cells whose box reaches
   a marked 8×8 tile and accumulates, in marked pixels, the candidates within ±1 of the
   reference.

Candidates of one pixel are produced in the reference program's order: raster cells row by
row, and within a cell the triangles (TL,TR,BL), (TR,BL,BR), (BL,BR,TL), (BR,TL,TR).
Rasterisation is per cell: each pixel of the cell's box is visited once and tested against
the cell's triangles in that order, the eight distinct edge expressions of the four
triangles evaluated once per pixel. An ordinary cell (four corners, inside the image, no
sliver triangle, no value jump over the limit) tests all four triangles on its whole box;
for the others each triangle keeps the reference's own box and skip rules. The edge
expressions are exactly the reference's, so pixels on triangle edges are decided
identically; the barycentric weights use half the absolute cross products instead of the
reference's Heron formula, which cancels to NaN on some edges.

The pixel state of a band (``acc``, ``count``, ``span``; never cleared but ``count``, a
pixel's first candidate sets the rest) is laid out as :mod:`._pixel_state` describes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from transpec3d.raster._average_kernel import finish_average
from transpec3d.raster._pixel_state import (
    FILTER_MAX,
    FILTER_MIN,
    FILTER_NONE,
    FIRST_VALUE,
    HIGH_RX,
    HIGH_RY,
    LOW_RX,
    LOW_RY,
    REF_RX,
    REF_RY,
    REFERENCE_VALUE,
    SUM_WEIGHT,
    SUM_WEIGHTED_VALUE,
    TILE_SHIFT,
)

# Triangles with |twice the area| below this times (W + H + largest |coordinate|)² are
# slivers: rounding errors of the edge signs (~1e-15 relative) may reach their area.
_SLIVER_RATIO = 1e-12
# Pixels this far (px) outside the vertices' x or y range are still tested exactly.
_BOX_MARGIN = 1e-6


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


@njit(cache=True)
def cell_row_extents(grid, y):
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


@njit(cache=True)
def _is_sliver(x0, y0, x1, y1, x2, y2, magnitude):
    twice_area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    return abs(twice_area) <= _SLIVER_RATIO * magnitude * magnitude


@njit(cache=True)
def _candidate(d01, d12, d20, v0, v1, v2):
    """Candidate of triangle (0, 1, 2) at a pixel with edge signs d01, d12, d20.

    Returns ``(found, value, weight, vertex)``; no candidate outside the triangle or for
    a degenerate (collinear) one, which has no barycentric weights. The candidate takes
    the raster index of `vertex` (0, 1 or 2), its heaviest vertex; ties go to the later.
    """
    has_negative = (d01 < 0.0) | (d12 < 0.0) | (d20 < 0.0)
    has_positive = (d01 > 0.0) | (d12 > 0.0) | (d20 > 0.0)
    if has_negative & has_positive:
        return False, 0.0, 0.0, 0
    # Twice the areas of the sub-triangles opposite vertex 0, 1, 2.
    a0 = abs(d12)
    a1 = abs(d20)
    a2 = abs(d01)
    total = a0 + a1 + a2
    if total == 0.0:
        return False, 0.0, 0.0, 0
    inverse_total = 1.0 / total
    w0 = a0 * inverse_total
    w1 = a1 * inverse_total
    w2 = a2 * inverse_total
    value = v0 * w0 + v1 * w1 + v2 * w2
    vertex, weight = 0, w0
    if w1 >= weight:
        vertex, weight = 1, w1
    if w2 >= weight:
        vertex, weight = 2, w2
    return True, value, weight, vertex


@njit(cache=True, nogil=True)
def project_band(grid, x, y, v, cell_row_low, cell_row_high, jump_limits, raster_filter,
                 band_top, band_bottom, acc_buffer, count_buffer, span_buffer,
                 conflict_buffer, conflict_tiles, image, counts):
    """Project the raster cloud into image rows ``[band_top, band_bottom)`` in place.

    Clears the state buffers (from :func:`._pixel_state.band_buffers`), rasterises, resolves conflicts
    and writes the band's rows of `image` (H, W) float64 and `counts` (H, W) int32 (unless
    `counts` has no rows).
    Parameters are those of :func:`_rasterise_band`.
    """
    height, width = image.shape
    pixels = (band_bottom - band_top) * width
    filtering = raster_filter != FILTER_NONE
    acc = acc_buffer[:pixels]
    count = count_buffer[:pixels]
    span = span_buffer[:pixels]
    conflict = conflict_buffer[:pixels]
    count[:] = 0
    conflict[:] = 0
    conflict_tiles[:] = 0
    # acc and span need no clearing: a pixel's first candidate initialises them.
    _rasterise_band(grid, x, y, v, cell_row_low, cell_row_high, height, width, band_top,
                    band_bottom, jump_limits, raster_filter, False, conflict,
                    conflict_tiles, acc, count, span)
    if filtering and _find_conflicts(width, count, span, conflict, conflict_tiles):
        _rasterise_band(grid, x, y, v, cell_row_low, cell_row_high, height, width,
                        band_top, band_bottom, jump_limits, raster_filter, True, conflict,
                        conflict_tiles, acc, count, span)
    finish_average(acc, count, image[band_top:band_bottom].reshape(-1))
    if counts.shape[0]:
        counts[band_top:band_bottom] = count.reshape(band_bottom - band_top, width)


# fastmath without "contract" or "reassoc", so every expression rounds as written (the
# edge decisions must match the reference bit for bit): "nnan" holds because inputs are
# finite and weights are only divided by a non-zero total (±inf only appears in
# comparisons, which "nnan" leaves intact), and signed zeros make no difference to the
# edge tests or the averages. About 10 % faster.
@njit(cache=True, fastmath={"nnan", "nsz"})
def _rasterise_band(
    grid, x, y, v, cell_row_low, cell_row_high, height, width, band_top, band_bottom,
    jump_limits, raster_filter, conflict_pass, conflict, conflict_tiles, acc, count, span,
):
    """Rasterise the 2×2 cells of the raster `grid` (point indices, -1 empty) into a band.

    Parameters
    ----------
    grid : ndarray (RH, RW) int32
        Point index at each raster position (relative to the raster's minimum corner,
        so a point's raster index is its grid column and row).
    x, y, v : ndarray (N,) float64
        Image positions and values of the points.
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
    # counting per call (even inlined), which dominated the run time.
    #
    # The present corners of a cell fill slots 0.. in TL, TR, BL, BR order; triangle t of a
    # full cell is slots (t, t+1, t+2) mod 4, so its edges (a→b, pivot b, as the
    # reference evaluates them) are forward[t], forward[t+1] and back[t] below.
    corner_x = np.empty(4)
    corner_y = np.empty(4)
    corner_v = np.empty(4)
    corner_rx = np.empty(4, dtype=np.int64)
    corner_ry = np.empty(4, dtype=np.int64)
    forward = np.empty(4)  # edge slot k → k+1
    back = np.empty(4)  # edge slot k+2 → k
    # Per triangle to rasterise: pixel box (first x, last x, first y, last y; image rows),
    # checked only when the cell is not ordinary.
    triangle_box = np.empty((4, 4), dtype=np.int64)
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
                        corner_x[present] = x[index]
                        corner_y[present] = y[index]
                        corner_v[present] = v[index]
                        corner_rx[present] = cx + dx
                        corner_ry[present] = cy + dy
                        present += 1
            if present < 3:
                continue
            if present == 3:
                # Slot 3 only feeds edges of triangles 1-3, which are off: keep it finite.
                corner_x[3] = corner_x[0]
                corner_y[3] = corner_y[0]
            # The corners as scalars: the compiler then keeps them in registers and hoists
            # the edges' row-constant terms (stores into the state arrays might alias).
            x0, x1, x2, x3 = corner_x[0], corner_x[1], corner_x[2], corner_x[3]
            y0, y1, y2, y3 = corner_y[0], corner_y[1], corner_y[2], corner_y[3]
            cell_low_x, cell_high_x = min(x0, x1, x2, x3), max(x0, x1, x2, x3)
            cell_low_y, cell_high_y = min(y0, y1, y2, y3), max(y0, y1, y2, y3)
            triangles_on = 0  # bit t: rasterise triangle t
            ordinary = present == 4 and _is_ordinary_cell(
                x0, y0, x1, y1, x2, y2, x3, y3, cell_low_x, cell_high_x, cell_low_y,
                cell_high_y, width, height,
                max(corner_v[0], corner_v[1], corner_v[2], corner_v[3])
                - min(corner_v[0], corner_v[1], corner_v[2], corner_v[3]) <= jump_limits[cy, cx],
            )
            if ordinary:
                # All four triangles on the whole box of the cell: pixels outside a
                # triangle's own box are outside it (see below).
                triangles_on = 15
                first_x = math.ceil(cell_low_x - _BOX_MARGIN)
                last_x = math.floor(cell_high_x + _BOX_MARGIN)
                first_y = math.ceil(cell_low_y - _BOX_MARGIN)
                last_y = math.floor(cell_high_y + _BOX_MARGIN)
            else:
                # Four corners: both diagonals, four overlapping triangles. Three: one
                # triangle of the present corners in TL, TR, BL, BR order (the compaction
                # above). Each with the reference's box and skip rules.
                first_x, last_x, first_y, last_y = width, -1, height, -1
                for triangle in range(4 if present == 4 else 1):
                    k0, k1, k2 = triangle, (triangle + 1) & 3, (triangle + 2) & 3
                    tx0, ty0, tv0 = corner_x[k0], corner_y[k0], corner_v[k0]
                    tx1, ty1, tv1 = corner_x[k1], corner_y[k1], corner_v[k1]
                    tx2, ty2, tv2 = corner_x[k2], corner_y[k2], corner_v[k2]
                    if max(tv0, tv1, tv2) - min(tv0, tv1, tv2) > jump_limits[cy, cx]:
                        continue
                    low_x, high_x = min(tx0, tx1, tx2), max(tx0, tx1, tx2)
                    low_y, high_y = min(ty0, ty1, ty2), max(ty0, ty1, ty2)
                    box_first_x, box_last_x = _clamped_span(low_x, high_x, width)
                    if box_first_x == box_last_x:
                        continue
                    box_first_y, box_last_y = _clamped_span(low_y, high_y, height)
                    if box_first_y == box_last_y:
                        continue
                    # Pixels beyond the vertices' x or y range by more than rounding can
                    # reach are outside; only for slivers rounding may pass the opposite
                    # orientation's test there: those get the reference's full box.
                    magnitude = width + height + max(abs(low_x), abs(high_x), abs(low_y),
                                                     abs(high_y))
                    if not _is_sliver(tx0, ty0, tx1, ty1, tx2, ty2, magnitude):
                        box_first_x = max(box_first_x,
                                          math.ceil(max(low_x - _BOX_MARGIN, -1.0)))
                        box_last_x = min(box_last_x,
                                         math.floor(min(high_x + _BOX_MARGIN, width)))
                        box_first_y = max(box_first_y,
                                          math.ceil(max(low_y - _BOX_MARGIN, -1.0)))
                        box_last_y = min(box_last_y,
                                         math.floor(min(high_y + _BOX_MARGIN, height)))
                    triangles_on |= 1 << triangle
                    triangle_box[triangle, 0] = box_first_x
                    triangle_box[triangle, 1] = box_last_x
                    triangle_box[triangle, 2] = box_first_y
                    triangle_box[triangle, 3] = box_last_y
                    first_x = min(first_x, box_first_x)
                    last_x = max(last_x, box_last_x)
                    first_y = min(first_y, box_first_y)
                    last_y = max(last_y, box_last_y)
                if triangles_on == 0:
                    continue
            first_y = max(first_y, band_top)
            last_y = min(last_y, band_bottom - 1)
            if first_y > last_y:
                continue
            if conflict_pass:
                # Only cells whose box reaches a marked tile of the band matter.
                touches = False
                for tile_y in range((first_y - band_top) >> TILE_SHIFT,
                                    ((last_y - band_top) >> TILE_SHIFT) + 1):
                    for tile_x in range(first_x >> TILE_SHIFT, (last_x >> TILE_SHIFT) + 1):
                        touches |= conflict_tiles[tile_y, tile_x] != 0
                if not touches:
                    continue
            # Pixel by pixel, each tested against the triangles in the reference's order.
            for py_int in range(first_y, last_y + 1):
                py = float(py_int)
                row = (py_int - band_top) * width
                for px_int in range(first_x, last_x + 1):
                    pixel = row + px_int
                    if conflict_pass and conflict[pixel] == 0:
                        continue
                    px = float(px_int)
                    forward[0] = _edge_sign(px, py, x0, y0, x1, y1)
                    forward[1] = _edge_sign(px, py, x1, y1, x2, y2)
                    forward[2] = _edge_sign(px, py, x2, y2, x3, y3)
                    forward[3] = _edge_sign(px, py, x3, y3, x0, y0)
                    back[0] = _edge_sign(px, py, x2, y2, x0, y0)
                    back[1] = _edge_sign(px, py, x3, y3, x1, y1)
                    back[2] = _edge_sign(px, py, x0, y0, x2, y2)
                    back[3] = _edge_sign(px, py, x1, y1, x3, y3)
                    for triangle in range(4):
                        if not (triangles_on >> triangle) & 1:
                            continue
                        if not ordinary and (px_int < triangle_box[triangle, 0]
                                             or px_int > triangle_box[triangle, 1]
                                             or py_int < triangle_box[triangle, 2]
                                             or py_int > triangle_box[triangle, 3]):
                            continue
                        k1, k2 = (triangle + 1) & 3, (triangle + 2) & 3
                        found, value, weight, vertex = _candidate(
                            forward[triangle], forward[k1], back[triangle],
                            corner_v[triangle], corner_v[k1], corner_v[k2],
                        )
                        if not found:
                            continue
                        k = (triangle + vertex) & 3
                        rx = corner_rx[k]
                        ry = corner_ry[k]
                        if conflict_pass and (
                            abs(rx - span[pixel, REF_RX]) > 1
                            or abs(ry - span[pixel, REF_RY]) > 1
                        ):
                            continue
                        n = count[pixel]
                        count[pixel] = n + 1
                        if n == 0:
                            # The first candidate sets the sums: acc is never cleared.
                            acc[pixel, FIRST_VALUE] = value
                            acc[pixel, SUM_WEIGHT] = weight
                            acc[pixel, SUM_WEIGHTED_VALUE] = weight * value
                        else:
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
def _is_ordinary_cell(x0, y0, x1, y1, x2, y2, x3, y3, low_x, high_x, low_y, high_y, width,
                      height, values_within_jump_limit):
    """Can a four-corner cell (TL, TR, BL, BR) take all four triangles on its whole box?

    Yes when it lies inside the image (no clamping, so no triangle is skipped for a
    zero-wide box), has no sliver triangle and its corner values lie within the jump limit.
    Scalar arguments only: arrays would cost reference counting per cell.
    """
    if not (values_within_jump_limit and low_x >= 0.0 and high_x <= width - 1.0
            and low_y >= 0.0 and high_y <= height - 1.0):
        return False
    # The cell's magnitude bounds each triangle's, so this sliver test is the stricter.
    magnitude = width + height + max(high_x, high_y)
    return not (_is_sliver(x0, y0, x1, y1, x2, y2, magnitude)
                or _is_sliver(x1, y1, x2, y2, x3, y3, magnitude)
                or _is_sliver(x2, y2, x3, y3, x0, y0, magnitude)
                or _is_sliver(x3, y3, x0, y0, x1, y1, magnitude))


@njit(cache=True)
def _find_conflicts(width, count, span, conflict, conflict_tiles):
    """Mark pixels holding a candidate more than 1 raster step from their reference.

    Their count is cleared for the conflict pass (whose first candidate then resets the
    sums); each marked pixel's tile is marked too. Returns the number of marked pixels.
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
    return marked
