"""Numba kernels of TMRP: raster placement, the auto discontinuity rule's edge test and
triangle rasterisation (docs/design.md §4.7).

The image is processed in horizontal bands of rows; :func:`project_bands` does every
n-th band with one pixel state (so memory stays near the size of the output) and releases
the GIL, so the caller runs it on several Python threads. It visits the raster cells in the
reference program's order, so every pixel sees its candidates in that order. Storing every
candidate would take hundreds of MB for a 0.37 Mpx raster, so within a band the reference
filter is resolved thus:

1. The pass over the cells accumulates all candidates of each pixel and tracks the
   reference candidate (the first, in the reference program's order, with the smallest /
   largest value) and the range of the candidates' raster indices. With a filter it also
   logs, in a chain per pixel, every candidate of the pixels not kept lazily (below): a
   small fraction of the pixels.
2. :func:`_finish_band` writes the final value of each pixel. Where some candidate lies
   more than 1 raster step from the reference (foreground and background meet there;
   typically a few percent of the pixels) it averages, from the pixel's log chain, only
   the candidates within ±1 of the reference.

Candidates of one pixel are produced in the reference program's order: raster cells row by
row, and within a cell the triangles (TL,TR,BL), (TR,BL,BR), (BL,BR,TL), (BR,TL,TR).
Rasterisation is per cell: each pixel of the cell's box is visited once and tested against
the cell's triangles in that order, the eight distinct edge expressions of the four
triangles evaluated once per pixel. An ordinary cell (four corners, inside the image,
convex, no sliver triangle, none of its triangles dropped) tests all four triangles on the
pixels of each row that lie in its quadrilateral (with a margin); for the others each
triangle keeps the reference's own box and skip rules. A pixel of an
ordinary cell off both diagonals lies in exactly one triangle of each diagonal's pair,
which the diagonals' edge signs tell: its two candidates are computed directly (the other
pixels take the general way, triangle by triangle). The edge expressions are exactly the
reference's, so pixels on triangle edges are decided identically; the barycentric weights
use half the absolute cross products instead of the reference's Heron formula, which
cancels to NaN on some edges. Two intrinsics compute in vector lanes what every pixel
of an ordinary cell needs: :func:`_cell_edges` the eight edge signs, :func:`_diagonal_pair`
both diagonals' candidates; each lane rounds exactly as the scalar expressions.

The pixel state of a band (``acc``, ``count``, ``span``; never cleared but ``count``, a
pixel's first candidate sets the rest) is laid out as :mod:`._pixel_state` describes, with
one shortcut: a pixel whose first candidates are the pair of an ordinary cell (about nine
in ten pixels, and most get no other) keeps them lazily. The pass over the cells writes
only the pair's two sums into ``acc`` and sets ``count`` to ``~cell`` (negative; ``cell = cy *
(RW - 1) + cx``). Should another candidate come, the pair is computed again from the cell
and written into ``acc`` and ``span`` first, exactly as it would have been;
:func:`_finish_band` divides the sums of the pixels still lazy (two candidates of one cell
cannot conflict).

More values per point (channels: the uncertainty's terms) ride along in the same pass:
each candidate of a pixel that is not lazy interpolates them with its triangle's weights
into its log entry, and :func:`_finish_channels` averages them over the candidates the
value kept, computing a lazy pair again from its cell; both with the very expressions of
the value, so that a channel holding the values reproduces the image bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from transpec3d.raster._average_kernel import pixel_average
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
)

# Triangles with |twice the area| below this times (W + H + largest |coordinate|)² are
# slivers: rounding errors of the edge signs (~1e-15 relative) may reach their area.
_SLIVER_RATIO = 1e-12
# Pixels this far (px) outside the vertices' x or y range are still tested exactly.
_BOX_MARGIN = 1e-6
# Sides of a cell flatter than this (px of y) do not narrow its pixel rows: where they
# cross a row is ill-conditioned.
_FLAT_SIDE = 1e-3
# The raster lines of the auto discontinuity rule: rows, columns, diagonals, antidiagonals.
_LINE_STEP_Y = (0, 1, 1, 1)
_LINE_STEP_X = (1, 0, 1, -1)
# Vectors of the intrinsics (:func:`_cell_edges`, :func:`_diagonal_pair`).
_F64 = ir.DoubleType()
_PAIR = ir.VectorType(_F64, 2)
_QUAD = ir.VectorType(_F64, 4)
_INDEX_PAIR = ir.VectorType(ir.IntType(64), 2)


def _vector(builder, vector_type, lanes):
    """The LLVM vector of type `vector_type` with the scalar values `lanes`."""
    vector = ir.Constant(vector_type, ir.Undefined)
    for index, value in enumerate(lanes):
        vector = builder.insert_element(vector, value, ir.Constant(ir.IntType(32), index))
    return vector


def _lanes(builder, vector):
    """The scalar values of an LLVM vector, as a list."""
    return [builder.extract_element(vector, ir.Constant(ir.IntType(32), index))
            for index in range(vector.type.count)]


@njit(cache=True, nogil=True)
def raster_bounds(raster_index):
    """Smallest and largest raster x and y of `raster_index` (N, 2) int32, N > 0."""
    low_x = high_x = np.int64(raster_index[0, 0])
    low_y = high_y = np.int64(raster_index[0, 1])
    for i in range(1, raster_index.shape[0]):
        low_x = min(low_x, raster_index[i, 0])
        high_x = max(high_x, raster_index[i, 0])
        low_y = min(low_y, raster_index[i, 1])
        high_y = max(high_y, raster_index[i, 1])
    return low_x, high_x, low_y, high_y


@njit(cache=True, fastmath={"nnan"}, nogil=True)
def place_on_raster(raster_index, low_x, low_y, first_point, end_point, positions, grid,
                    row_low, row_high):
    """Write the index of each point of ``[first_point, end_point)`` into `grid`.

    `grid` is pre-filled with -1 and indexed relative to ``(low_x, low_y)``. Also narrows
    `row_low` and `row_high` (per grid row, pre-filled with inf / -inf) to the image y
    range of those points in each raster row. Threads can place disjoint point ranges at
    once, each with its own `row_low` and `row_high`; a raster index used in two ranges may
    then be missed as a duplicate (both threads see the cell free), which the caller
    detects by counting the cells taken.

    Returns
    -------
    duplicates : int
        How many points landed on a raster cell already used (in this range).
    first_duplicate : int
        Index of the first such point, -1 if none.
    """
    duplicates = 0
    first_duplicate = -1
    # The y range of the current raster row is kept in registers until the row changes:
    # clouds usually list their points row by row.
    current_row = raster_index[first_point, 1] - low_y if first_point < end_point else 0
    low, high = np.inf, -np.inf
    for i in range(first_point, end_point):
        row = raster_index[i, 1] - low_y
        column = raster_index[i, 0] - low_x
        if row != current_row:
            if low <= high:
                row_low[current_row] = min(row_low[current_row], low)
                row_high[current_row] = max(row_high[current_row], high)
            current_row, low, high = row, np.inf, -np.inf
        if grid[row, column] >= 0:
            if duplicates == 0:
                first_duplicate = i
            duplicates += 1
        else:
            grid[row, column] = i
            low = min(low, positions[i, 1])
            high = max(high, positions[i, 1])
    if low <= high:
        row_low[current_row] = min(row_low[current_row], low)
        row_high[current_row] = max(row_high[current_row], high)
    return duplicates, first_duplicate


@njit(cache=True, nogil=True)
def cut_edges(grid, positions, v, tolerance, first_row, end_row, cut):
    """Which raster edges the ``auto`` discontinuity rule cuts, for raster rows
    ``[first_row, end_row)`` (see :func:`transpec3d.raster.discontinuity.continuation_cuts`).

    ``cut[line, y, x]`` (bool, (4, RH, RW)) is the edge from raster point ``(x, y)`` one
    step along raster line ``line``: to ``(x + 1, y)``, ``(x, y + 1)``, ``(x + 1, y + 1)``
    or ``(x - 1, y + 1)``; False where either point is missing. It is cut when its value
    difference ``d`` exceeds `tolerance` times the edge's length in the image (the local
    sampling step: the noise floor) and neither side of its line continues it: the side's
    next edge ``n`` must predict it, ``|d - n| <= tolerance * max(|n|, floor)``, and be
    predicted so by the edge beyond it (if there is one).
    """
    rows, columns = grid.shape
    line = np.empty(6)  # values at steps -2 .. 3 along the line; NaN: no point
    for y in range(first_row, end_row):
        for x in range(columns):
            start = grid[y, x]
            for direction in range(4):
                cut[direction, y, x] = False
                step_y, step_x = _LINE_STEP_Y[direction], _LINE_STEP_X[direction]
                if start < 0 or not (y + step_y < rows and 0 <= x + step_x < columns):
                    continue
                end = grid[y + step_y, x + step_x]
                if end < 0:
                    continue
                difference = v[end] - v[start]
                dx = positions[end, 0] - positions[start, 0]
                dy = positions[end, 1] - positions[start, 1]
                # Most edges: within the floor, no square root needed.
                if difference * difference <= tolerance * tolerance * (dx * dx + dy * dy):
                    continue
                floor = math.sqrt(dx * dx + dy * dy)
                for k in range(6):
                    line_y, line_x = y + (k - 2) * step_y, x + (k - 2) * step_x
                    line[k] = np.nan
                    if 0 <= line_y < rows and 0 <= line_x < columns:
                        index = grid[line_y, line_x]
                        if index >= 0:
                            line[k] = v[index]
                continued = False
                for near, far in ((line[2] - line[1], line[1] - line[0]),
                                  (line[4] - line[3], line[5] - line[4])):
                    if (not math.isnan(near)
                            and abs(difference - near) <= tolerance * max(abs(near), floor)
                            and (math.isnan(far)
                                 or abs(near - far) <= tolerance * max(abs(far), floor))):
                        continued = True
                cut[direction, y, x] = not continued


@njit(cache=True, inline="always")
def _clamped_span(low, high, size):
    """Integer pixel range [floor(low), ceil(high)] clamped to [0, size-1]."""
    # Clamp before rounding: math.floor returns an int64, which far-away points overflow.
    first = math.floor(min(max(low, 0.0), size - 1.0))
    last = math.ceil(min(max(high, 0.0), size - 1.0))
    return first, last


@njit(cache=True)
def _is_sliver(x0, y0, x1, y1, x2, y2, magnitude):
    return abs(_twice_area(x0, y0, x1, y1, x2, y2)) <= _SLIVER_RATIO * magnitude * magnitude


@njit(cache=True)
def _candidate(d01, d12, d20, v0, v1, v2):
    """Candidate of triangle (0, 1, 2) at a pixel inside it or on it (:func:`_inside`).

    `d01`, `d12`, `d20` are the pixel's edge signs. Returns ``(found, value, weight,
    vertex)``; no candidate for a degenerate (collinear) triangle, which has no barycentric
    weights. The candidate takes the raster index of `vertex` (0, 1 or 2), its heaviest
    vertex; ties go to the later.
    """
    # Twice the areas of the sub-triangles opposite vertex 0, 1, 2.
    a0 = abs(d12)
    a1 = abs(d20)
    a2 = abs(d01)
    if a0 + a1 + a2 == 0.0:
        return False, 0.0, 0.0, 0
    value, weight, vertex = _barycentric(a0, a1, a2, v0, v1, v2)
    return True, value, weight, vertex


@njit(cache=True, inline="always")
def _barycentric(a0, a1, a2, v0, v1, v2):
    """A triangle's interpolated value from twice the areas opposite its vertices.

    `a0`, `a1`, `a2` (not all 0) weight the vertex values `v0`, `v1`, `v2`. Returns
    ``(value, weight, vertex)``: `vertex` (0, 1 or 2) is the heaviest vertex (ties go to
    the later), whose raster index the candidate takes, and `weight` its weight.
    """
    inverse_total = 1.0 / (a0 + a1 + a2)
    value = v0 * (a0 * inverse_total) + v1 * (a1 * inverse_total) + v2 * (a2 * inverse_total)
    a01 = max(a0, a1)
    weight = max(a01, a2) * inverse_total
    vertex = 2 * (a2 >= a01) + (a2 < a01) * (a1 >= a0)
    return value, weight, vertex


@njit(cache=True, nogil=True)
def project_bands(grid, positions, v, cell_row_low, cell_row_high, kept_triangles, raster_filter,
                  first_top, band_height, band_step, acc, count, span_buffer, log_head_buffer,
                  log_tail_buffer, log_value, log_weight, log_raster, log_next, log_channels,
                  image, counts, channels, squared_from, channel_images):
    """Project the raster cloud into the bands of rows starting at image rows `first_top`,
    ``first_top + band_step``, … (each `band_height` rows), in place.

    Each band is rasterised with the state buffers (from :func:`._pixel_state.band_buffers`,
    `count` all 0, as each band leaves it), its conflicts resolved and its rows of `image`
    (H, W) float64 and `counts` (H, W) int32 (unless `counts` has no rows) written, and
    those of `channel_images` (·, H·W) float64: the projections of the values `channels`
    (K, N) of the points, each averaged over exactly the candidates `image` kept (K may be
    0), those from `squared_from` on as the sum of their squares (see
    :func:`_finish_channels`). Other parameters are those of :func:`_rasterise_band`.

    Returns
    -------
    resume_top, needed : int
        ``(-1, 0)`` when done. Else a band needed `needed` log entries, more than the log
        holds: the caller calls again from row `resume_top` with a larger log and fresh
        buffers.
    """
    height, width = image.shape
    for band_top in range(first_top, height, band_step):
        band_bottom = min(height, band_top + band_height)
        pixels = (band_bottom - band_top) * width
        # acc, span and the log chains need no clearing: a pixel's first candidate
        # initialises them.
        band = (grid, positions, v, cell_row_low, cell_row_high, height, width, band_top,
                band_bottom, kept_triangles, raster_filter, acc, count[:pixels],
                span_buffer[:pixels], log_head_buffer[:pixels], log_tail_buffer[:pixels],
                log_value, log_weight, log_raster, log_next)
        # Without channels, the variant of _rasterise_band compiled without their code.
        if channels.shape[0]:
            log_size = _rasterise_band(*band, channels, log_channels)
        else:
            log_size = _rasterise_band(*band, None, None)
        if log_size > log_value.shape[0]:
            return band_top, log_size
        if channels.shape[0]:
            _finish_channels(grid, positions, channels, squared_from, raster_filter, band_top,
                             width, count[:pixels], span_buffer[:pixels],
                             log_head_buffer[:pixels], log_weight, log_raster, log_next,
                             log_channels, channel_images)
        _finish_band(raster_filter, acc, count[:pixels], span_buffer[:pixels],
                     log_head_buffer[:pixels], log_value, log_weight, log_raster, log_next,
                     image[band_top:band_bottom].reshape(-1),
                     counts[band_top:band_bottom].reshape(-1) if counts.shape[0]
                     else counts.reshape(-1))
    return -1, 0


# fastmath without "contract" or "reassoc", so every expression rounds as written (the
# edge decisions must match the reference bit for bit): "nnan" holds because inputs are
# finite and weights are only divided by a non-zero total (±inf only appears in
# comparisons, which "nnan" leaves intact), and signed zeros make no difference to the
# edge tests or the averages. About 10 % faster. The numpy error model drops the checks for
# division by zero: every total divided by is non-zero.
@njit(cache=True, fastmath={"nnan", "nsz"}, error_model="numpy")
def _rasterise_band(
    grid, positions, v, cell_row_low, cell_row_high, height, width, band_top, band_bottom,
    kept_triangles, raster_filter, acc, count, span, log_head, log_tail, log_value, log_weight,
    log_raster, log_next, channels, log_channels,
):
    """Rasterise the 2×2 cells of the raster `grid` (point indices, -1 empty) into a band.

    Parameters
    ----------
    grid : ndarray (RH, RW) int32
        Point index at each raster position (relative to the raster's minimum corner,
        so a point's raster index is its grid column and row).
    positions : ndarray (N, 2) float64
        Image positions ``(x, y)`` of the points.
    v : ndarray (N,) float64
        Values of the points.
    cell_row_low, cell_row_high : ndarray (RH-1,) float64
        Image y extent of each row of cells, to skip rows far from the band.
    height, width : int
        Image size.
    band_top, band_bottom : int
        The band's image rows ``[band_top, band_bottom)``; pixel ``p`` of the band state
        is image pixel ``(p % width, band_top + p // width)``.
    kept_triangles : ndarray (RH-1, RW-1) or (0, 0) uint8
        Per cell: bit t set keeps triangle t of the four (TL,TR,BL), (TR,BL,BR),
        (BL,BR,TL), (BR,TL,TR); a three-corner cell's triangle is the one without its
        missing corner. No rows: every triangle is kept.
    raster_filter : int
        ``FILTER_NONE``, ``FILTER_MIN`` or ``FILTER_MAX``.
    acc, count, span : ndarray
        Pixel state of the band (see the module docstring), updated in place.
    log_head, log_tail : ndarray (P,) int32
        With a reference filter or channels: a pixel's first and last log entry (set from
        its first logged candidate on).
    log_value, log_weight : ndarray (C,) float64
    log_raster : ndarray (C, 2) int16
    log_next : ndarray (C,) int32
        With a reference filter or channels, the log: every candidate of a pixel that is
        not kept lazily, in order (value, weight, raster index, the pixel's next entry).
    channels : ndarray (K, N) float64 or None
        More values of the points (K > 0), interpolated with each candidate's weights
        into `log_channels` (C, K); None: none. numba compiles this function once for each:
        a test of ``channels is not None`` is decided at compile time, so that the plain
        projection runs without the channels' code.

    Returns
    -------
    int
        Entries logged; those beyond the log's capacity C were only counted.
    """
    # Everything is in this one function on purpose: helpers taking arrays cost reference
    # counting per call (even inlined), which dominated the run time.
    #
    # The present corners of a cell fill slots 0.. in TL, TR, BL, BR order; triangle t of a
    # full cell is slots (t, t+1, t+2) mod 4, so its edges (a→b, pivot b, as the reference
    # evaluates them) are f[t], f[t+1] and g[t] below (f[k]: slot k → k+1, g[k]: slot
    # k+2 → k).
    corner_x = np.empty(4)
    corner_y = np.empty(4)
    corner_v = np.empty(4)
    corner_rx = np.empty(4, dtype=np.int64)
    corner_ry = np.empty(4, dtype=np.int64)
    # Per triangle to rasterise: pixel box (first x, last x, first y, last y; image rows),
    # checked only when the cell is not ordinary.
    triangle_box = np.empty((4, 4), dtype=np.int64)
    # Candidates of one pixel waiting to be added to its state: at most a lazy pair and
    # four triangles.
    pending_value = np.empty(6)
    pending_weight = np.empty(6)
    pending_rx = np.empty(6, dtype=np.int64)
    pending_ry = np.empty(6, dtype=np.int64)
    if channels is not None:
        pending_channels = np.empty((6, channels.shape[0]))
    triangle_point = np.empty(3, dtype=np.int64)
    corner_point = np.empty(4, dtype=np.int64)
    log_size = 0
    minimum = raster_filter == FILTER_MIN
    filtering = raster_filter != FILTER_NONE
    logging = filtering or channels is not None
    drop_triangles = kept_triangles.shape[0] > 0
    cells_per_row = grid.shape[1] - 1
    for cy in range(grid.shape[0] - 1):
        # Its triangles cover rows floor(low) .. ceil(high); inf / -inf: an empty row.
        if cell_row_high[cy] <= band_top - 1 or cell_row_low[cy] >= band_bottom:
            continue
        for cx in range(grid.shape[1] - 1):
            cell = cy * cells_per_row + cx
            index_tl, index_tr = grid[cy, cx], grid[cy, cx + 1]
            index_bl, index_br = grid[cy + 1, cx], grid[cy + 1, cx + 1]
            # The corners as scalars: the compiler then keeps them in registers and hoists
            # the edges' row-constant terms (stores into the state arrays might alias).
            missing = 0  # the slot (TL, TR, BL, BR) of a three-corner cell's gap
            if min(index_tl, index_tr, index_bl, index_br) >= 0:
                # All four corners (the usual case): slots TL, TR, BL, BR.
                present = 4
                x0, y0, v0 = positions[index_tl, 0], positions[index_tl, 1], v[index_tl]
                x1, y1, v1 = positions[index_tr, 0], positions[index_tr, 1], v[index_tr]
                x2, y2, v2 = positions[index_bl, 0], positions[index_bl, 1], v[index_bl]
                x3, y3, v3 = positions[index_br, 0], positions[index_br, 1], v[index_br]
            else:
                present = 0
                for dy in range(2):
                    for dx in range(2):
                        index = grid[cy + dy, cx + dx]
                        if index < 0:
                            missing = 2 * dy + dx
                        else:
                            corner_x[present] = positions[index, 0]
                            corner_y[present] = positions[index, 1]
                            corner_v[present] = v[index]
                            corner_rx[present] = cx + dx
                            corner_ry[present] = cy + dy
                            present += 1
                if present < 3:
                    continue
                # Slot 3 only feeds edges of triangles 1-3, which are off: keep it finite.
                corner_x[3] = corner_x[0]
                corner_y[3] = corner_y[0]
                corner_v[3] = corner_v[0]
                x0, x1, x2, x3 = corner_x[0], corner_x[1], corner_x[2], corner_x[3]
                y0, y1, y2, y3 = corner_y[0], corner_y[1], corner_y[2], corner_y[3]
                v0, v1, v2, v3 = corner_v[0], corner_v[1], corner_v[2], corner_v[3]
            cell_low_x, cell_high_x = min(x0, x1, x2, x3), max(x0, x1, x2, x3)
            cell_low_y, cell_high_y = min(y0, y1, y2, y3), max(y0, y1, y2, y3)
            # Every triangle's pixels lie in the cell's box, widened to whole pixels.
            if cell_high_y < band_top - 1 or cell_low_y > band_bottom:
                continue
            triangles_on = 0  # bit t: rasterise triangle t
            ordinary = present == 4 and _is_ordinary_cell(
                x0, y0, x1, y1, x2, y2, x3, y3, cell_low_x, cell_high_x, cell_low_y,
                cell_high_y, width, height,
                not drop_triangles or kept_triangles[cy, cx] == 15,
            )
            if ordinary:
                # All four triangles on the whole box of the cell: pixels outside a
                # triangle's own box are outside it (see below).
                triangles_on = 15
                first_x = math.ceil(cell_low_x - _BOX_MARGIN)
                last_x = math.floor(cell_high_x + _BOX_MARGIN)
                first_y = math.ceil(cell_low_y - _BOX_MARGIN)
                last_y = math.floor(cell_high_y + _BOX_MARGIN)
                orientation = _orientation(x0, y0, x1, y1, x2, y2)
            else:
                # Four corners: both diagonals, four overlapping triangles. Three: one
                # triangle of the present corners in TL, TR, BL, BR order (the compaction
                # above). Each with the reference's box and skip rules.
                if present == 4:
                    corner_x[0], corner_x[1], corner_x[2], corner_x[3] = x0, x1, x2, x3
                    corner_y[0], corner_y[1], corner_y[2], corner_y[3] = y0, y1, y2, y3
                    corner_v[0], corner_v[1], corner_v[2], corner_v[3] = v0, v1, v2, v3
                first_x, last_x, first_y, last_y = width, -1, height, -1
                for triangle in range(4 if present == 4 else 1):
                    k0, k1, k2 = triangle, (triangle + 1) & 3, (triangle + 2) & 3
                    tx0, ty0, tv0 = corner_x[k0], corner_y[k0], corner_v[k0]
                    tx1, ty1, tv1 = corner_x[k1], corner_y[k1], corner_v[k1]
                    tx2, ty2, tv2 = corner_x[k2], corner_y[k2], corner_v[k2]
                    if drop_triangles and not (kept_triangles[cy, cx] >> (
                            triangle if present == 4 else (missing + 1) & 3)) & 1:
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
            # Pixel by pixel, each tested against the triangles in the reference's order.
            for py_int in range(first_y, last_y + 1):
                py = float(py_int)
                row = (py_int - band_top) * width
                row_first_x, row_last_x = first_x, last_x
                if ordinary:
                    # A convex cell: its triangles lie in the quadrilateral, so only the
                    # pixels of a row inside it (with a margin) can be candidates.
                    low, high = _row_span(py, x0, y0, x1, y1, x2, y2, x3, y3, orientation)
                    low = max(float(first_x), low)
                    high = min(float(last_x), high)
                    if low > high + 2.0 * _BOX_MARGIN:
                        continue
                    row_first_x = max(first_x, math.ceil(low - _BOX_MARGIN))
                    row_last_x = min(last_x, math.floor(high + _BOX_MARGIN))
                for px_int in range(row_first_x, row_last_x + 1):
                    pixel = row + px_int
                    # Unsigned: indexing then needs no test for negative indices.
                    upixel = np.uint64(pixel)
                    px = float(px_int)
                    n = count[upixel]
                    if ordinary and n == 0:
                        # The usual pixel: the pair is kept lazily. Nothing computed here
                        # is used below, so that the compiler need not keep it in
                        # registers (or spill it) for the rare other pixels.
                        f0, f1, f2, f3, g0, g1, g2, g3 = _cell_edges(px, py, x0, y0, x1, y1,
                                                                     x2, y2, x3, y3)
                        (found, value_a, weight_a, _, value_b, weight_b,
                         _) = _ordinary_pair(f0, f1, f2, f3, g0, g1, g2, g3, orientation,
                                             v0, v1, v2, v3)
                        if found:
                            # Only the sums: the division waits for _finish_band, off the
                            # chain of dependent operations of this loop.
                            count[upixel] = ~cell
                            acc[SUM_WEIGHT, upixel] = weight_a + weight_b
                            acc[SUM_WEIGHTED_VALUE, upixel] = (weight_a * value_a
                                                               + weight_b * value_b)
                            continue
                    # The other pixels: their candidates are collected (the pair kept
                    # lazily first, as it came first), then added one by one.
                    pending = 0
                    if n < 0:
                        lazy_cy, lazy_cx = divmod(~n, cells_per_row)
                        lazy_tl = grid[lazy_cy, lazy_cx]
                        lazy_tr = grid[lazy_cy, lazy_cx + 1]
                        lazy_bl = grid[lazy_cy + 1, lazy_cx]
                        lazy_br = grid[lazy_cy + 1, lazy_cx + 1]
                        lx0, ly0 = positions[lazy_tl, 0], positions[lazy_tl, 1]
                        lx1, ly1 = positions[lazy_tr, 0], positions[lazy_tr, 1]
                        lx2, ly2 = positions[lazy_bl, 0], positions[lazy_bl, 1]
                        lx3, ly3 = positions[lazy_br, 0], positions[lazy_br, 1]
                        lf0, lf1, lf2, lf3, lg0, lg1, lg2, lg3 = _cell_edges(
                            px, py, lx0, ly0, lx1, ly1, lx2, ly2, lx3, ly3)
                        lazy_orientation = _orientation(lx0, ly0, lx1, ly1, lx2, ly2)
                        (_, value_a, weight_a, slot_a, value_b, weight_b,
                         slot_b) = _ordinary_pair(
                            lf0, lf1, lf2, lf3, lg0, lg1, lg2, lg3, lazy_orientation,
                            v[lazy_tl], v[lazy_tr], v[lazy_bl], v[lazy_br])
                        if channels is not None:
                            corner_point[0], corner_point[1] = lazy_tl, lazy_tr
                            corner_point[2], corner_point[3] = lazy_bl, lazy_br
                            _pair_channels(channels, pending_channels, 0, corner_point, lf0,
                                           lf1, lf2, lf3, lg0, lg1, lg2, lg3, lazy_orientation)
                        pending_value[0], pending_weight[0] = value_a, weight_a
                        pending_rx[0] = lazy_cx + (slot_a & 1)
                        pending_ry[0] = lazy_cy + (slot_a >> 1)
                        pending_value[1], pending_weight[1] = value_b, weight_b
                        pending_rx[1] = lazy_cx + (slot_b & 1)
                        pending_ry[1] = lazy_cy + (slot_b >> 1)
                        pending = 2
                        n = 0
                    f0, f1, f2, f3, g0, g1, g2, g3 = _cell_edges(px, py, x0, y0, x1, y1, x2,
                                                                 y2, x3, y3)
                    found = False
                    if ordinary:
                        (found, value_a, weight_a, slot_a, value_b, weight_b,
                         slot_b) = _ordinary_pair(f0, f1, f2, f3, g0, g1, g2, g3,
                                                  orientation, v0, v1, v2, v3)
                        if found:
                            pending_value[pending], pending_weight[pending] = value_a, weight_a
                            pending_rx[pending] = cx + (slot_a & 1)
                            pending_ry[pending] = cy + (slot_a >> 1)
                            pending_value[pending + 1] = value_b
                            pending_weight[pending + 1] = weight_b
                            pending_rx[pending + 1] = cx + (slot_b & 1)
                            pending_ry[pending + 1] = cy + (slot_b >> 1)
                            if channels is not None:
                                corner_point[0], corner_point[1] = index_tl, index_tr
                                corner_point[2], corner_point[3] = index_bl, index_br
                                _pair_channels(channels, pending_channels, pending,
                                               corner_point, f0, f1, f2, f3, g0, g1, g2, g3,
                                               orientation)
                            pending += 2
                    if not found:
                        inside = triangles_on & (
                            _inside(f0, f1, g0) | (_inside(f1, f2, g1) << 1)
                            | (_inside(f2, f3, g2) << 2) | (_inside(f3, f0, g3) << 3)
                        )
                        while inside:
                            triangle = _lowest_bit(inside)
                            inside &= inside - 1
                            if not ordinary and (px_int < triangle_box[triangle, 0]
                                                 or px_int > triangle_box[triangle, 1]
                                                 or py_int < triangle_box[triangle, 2]
                                                 or py_int > triangle_box[triangle, 3]):
                                continue
                            if triangle == 0:
                                d01, d12, d20, va, vb, vc = f0, f1, g0, v0, v1, v2
                            elif triangle == 1:
                                d01, d12, d20, va, vb, vc = f1, f2, g1, v1, v2, v3
                            elif triangle == 2:
                                d01, d12, d20, va, vb, vc = f2, f3, g2, v2, v3, v0
                            else:
                                d01, d12, d20, va, vb, vc = f3, f0, g3, v3, v0, v1
                            has_candidate, value, weight, vertex = _candidate(
                                d01, d12, d20, va, vb, vc)
                            if not has_candidate:
                                continue
                            k = (triangle + vertex) & 3
                            pending_value[pending], pending_weight[pending] = value, weight
                            if channels is not None:
                                # The triangle's points: slots triangle, triangle + 1, + 2.
                                for vertex_slot in range(3):
                                    slot = (triangle + vertex_slot) & 3
                                    triangle_point[vertex_slot] = (
                                        grid[cy + (slot >> 1), cx + (slot & 1)] if present == 4
                                        else grid[corner_ry[slot], corner_rx[slot]])
                                for channel in range(channels.shape[0]):
                                    pending_channels[pending, channel] = _candidate(
                                        d01, d12, d20, channels[channel, triangle_point[0]],
                                        channels[channel, triangle_point[1]],
                                        channels[channel, triangle_point[2]])[1]
                            if present == 4:
                                pending_rx[pending] = cx + (k & 1)
                                pending_ry[pending] = cy + (k >> 1)
                            else:
                                pending_rx[pending] = corner_rx[k]
                                pending_ry[pending] = corner_ry[k]
                            pending += 1
                    for candidate in range(pending):
                        value = pending_value[candidate]
                        weight = pending_weight[candidate]
                        rx, ry = pending_rx[candidate], pending_ry[candidate]
                        if n == 0:
                            # The first candidate sets the sums: acc is never cleared.
                            acc[FIRST_VALUE, pixel] = value
                            acc[SUM_WEIGHT, pixel] = weight
                            acc[SUM_WEIGHTED_VALUE, pixel] = weight * value
                        else:
                            acc[SUM_WEIGHT, pixel] += weight
                            acc[SUM_WEIGHTED_VALUE, pixel] += weight * value
                        if filtering:
                            if n == 0:
                                acc[REFERENCE_VALUE, pixel] = value
                                span[pixel, REF_RX] = rx
                                span[pixel, REF_RY] = ry
                                span[pixel, LOW_RX] = rx
                                span[pixel, HIGH_RX] = rx
                                span[pixel, LOW_RY] = ry
                                span[pixel, HIGH_RY] = ry
                            else:
                                reference = acc[REFERENCE_VALUE, pixel]
                                if value < reference if minimum else value > reference:
                                    acc[REFERENCE_VALUE, pixel] = value
                                    span[pixel, REF_RX] = rx
                                    span[pixel, REF_RY] = ry
                                span[pixel, LOW_RX] = min(span[pixel, LOW_RX], rx)
                                span[pixel, HIGH_RX] = max(span[pixel, HIGH_RX], rx)
                                span[pixel, LOW_RY] = min(span[pixel, LOW_RY], ry)
                                span[pixel, HIGH_RY] = max(span[pixel, HIGH_RY], ry)
                        if logging:
                            # Logged in the pixel's chain, for _finish_band to filter and
                            # _finish_channels to average (entries beyond the log's
                            # capacity are only counted).
                            if log_size < log_value.shape[0]:
                                log_value[log_size] = value
                                log_weight[log_size] = weight
                                log_raster[log_size, 0] = rx
                                log_raster[log_size, 1] = ry
                                if channels is not None:
                                    for channel in range(channels.shape[0]):
                                        log_channels[log_size, channel] = pending_channels[
                                            candidate, channel]
                                if n == 0:
                                    log_head[pixel] = log_size
                                else:
                                    log_next[log_tail[pixel]] = log_size
                                log_tail[pixel] = log_size
                            log_size += 1
                        n += 1
                    if pending:
                        count[pixel] = n
    return log_size


@njit(cache=True, inline="always")
def _inside(d01, d12, d20):
    """1 if the edge signs put the pixel inside or on the triangle (no mixed signs)."""
    return int((min(d01, d12, d20) >= 0.0) | (max(d01, d12, d20) <= 0.0))


@njit(cache=True, inline="always")
def _pair_channels(channels, out, row, corner_points, f0, f1, f2, f3, g0, g1, g2, g3,
                   orientation):
    """Each channel's values of the two candidates of :func:`_ordinary_pair` at a pixel it
    found, into rows `row` and ``row + 1`` of `out` (K columns); `corner_points` (4,) are
    the cell's points in slot order. Returns the candidates' weights ``(weight_a,
    weight_b)``.

    The triangles and their barycentric weights are :func:`_diagonal_pair`'s, computed once
    for all channels in scalars (each lane of the intrinsic rounds as they do), so every
    value is rounded as the intrinsic would round it.
    """
    triangle_a, a0, a1, a2 = ((0, abs(f1), abs(g0), abs(f0)) if f1 * orientation > 0.0
                              else (1, abs(f2), abs(g1), abs(f1)))
    triangle_b, b0, b1, b2 = ((3, abs(f0), abs(g3), abs(f3)) if f3 * orientation > 0.0
                              else (2, abs(f3), abs(g2), abs(f2)))
    inverse_a = 1.0 / (a0 + a1 + a2)
    inverse_b = 1.0 / (b0 + b1 + b2)
    a0, a1, a2 = a0 * inverse_a, a1 * inverse_a, a2 * inverse_a
    b0, b1, b2 = b0 * inverse_b, b1 * inverse_b, b2 * inverse_b
    # Triangle t's vertex k is slot (t + k) mod 4.
    point_a0, point_a1 = corner_points[triangle_a], corner_points[(triangle_a + 1) & 3]
    point_a2 = corner_points[(triangle_a + 2) & 3]
    point_b0, point_b1 = corner_points[triangle_b], corner_points[(triangle_b + 1) & 3]
    point_b2 = corner_points[(triangle_b + 2) & 3]
    for channel in range(channels.shape[0]):
        values = channels[channel]
        out[row, channel] = values[point_a0] * a0 + values[point_a1] * a1 + values[point_a2] * a2
        out[row + 1, channel] = (values[point_b0] * b0 + values[point_b1] * b1
                                 + values[point_b2] * b2)
    return max(a0, a1, a2), max(b0, b1, b2)


@intrinsic
def _cell_edges(typingctx, px, py, x0, y0, x1, y1, x2, y2, x3, y3):
    """The eight edge signs of pixel (px, py) for a cell's corner slots 0-3.

    ``f[k]`` is the edge slot k → k+1, ``g[k]`` slot k+2 → k (indices mod 4), each with
    the pivot the reference uses; triangle t of a full cell has the edges f[t], f[t+1]
    and g[t]. Each is literally the reference's orientation expression for (p, a, b),
    pivot b, ``(px - bx) * (ay - by) - (ax - bx) * (py - by)``: the same roundings give
    the same decision for pixels exactly on an edge. The four f and the four g are the
    lanes of two vectors, each rounded as the scalar expression. Returns ``(f0, f1, f2,
    f3, g0, g1, g2, g3)``.
    """
    signature = types.UniTuple(types.float64, 8)(*([types.float64] * 10))

    def codegen(context, builder, signature, args):
        px, py, x0, y0, x1, y1, x2, y2, x3, y3 = args
        xs, ys = (x0, x1, x2, x3), (y0, y1, y2, y3)

        def quad(lanes):
            return _vector(builder, _QUAD, lanes)

        def edge_signs(a_slots, b_slots):
            bx = quad([xs[k] for k in b_slots])
            by = quad([ys[k] for k in b_slots])
            return builder.fsub(
                builder.fmul(builder.fsub(quad([px] * 4), bx),
                             builder.fsub(quad([ys[k] for k in a_slots]), by)),
                builder.fmul(builder.fsub(quad([xs[k] for k in a_slots]), bx),
                             builder.fsub(quad([py] * 4), by)))

        f = edge_signs((0, 1, 2, 3), (1, 2, 3, 0))
        g = edge_signs((2, 3, 0, 1), (0, 1, 2, 3))
        return context.make_tuple(builder, signature.return_type,
                                  _lanes(builder, f) + _lanes(builder, g))

    return signature, codegen


@njit(cache=True, inline="always")
def _orientation(x0, y0, x1, y1, x2, y2):
    """1.0 if triangle (0, 1, 2) turns counter-clockwise (positive twice area), else -1.0."""
    return 1.0 if _twice_area(x0, y0, x1, y1, x2, y2) > 0.0 else -1.0


@njit(cache=True, inline="always")
def _ordinary_pair(f0, f1, f2, f3, g0, g1, g2, g3, orientation, v0, v1, v2, v3):
    """The two candidates of an ordinary cell at a pixel off both of its diagonals.

    Triangles 0 (TL,TR,BL) and 1 (TR,BL,BR) lie on either side of the diagonal TR-BL
    (edge f1), 3 (BR,TL,TR) and 2 (BL,BR,TL) on either side of BR-TL (f3). Triangles 0
    and 3 turn like the cell (`orientation`), 1 and 2 the other way; a cell without
    slivers keeps rounding from reversing all three signs of a triangle, so a pixel off
    both diagonals can only be in triangle 0 or 1 as f1 says, and in 3 or 2 as f3 says:
    the exact tests of the other triangles fail. Both candidates are computed as
    :func:`_candidate` does (:func:`_barycentric`), in each triangle's vertex order
    (:func:`_diagonal_pair`).

    Parameters are the pixel's edge signs (:func:`_cell_edges`), the cell's orientation
    and its corner values in slot order. Returns ``(found, value_a, weight_a, slot_a,
    value_b, weight_b, slot_b)``: candidate a of the diagonal TR-BL, b of BR-TL, each with
    the slot (0-3: TL, TR, BL, BR) of its raster index; ``found`` is False for a pixel on
    a diagonal or outside a triangle, which takes the general way.
    """
    (found, value_a, weight_a, vertex_a, value_b, weight_b, vertex_b,
     first_a, first_b) = _diagonal_pair(f0, f1, f2, f3, g0, g1, g2, g3, orientation, v0, v1,
                                        v2, v3)
    # Triangle t's vertex k is slot (t + k) mod 4.
    return (found, value_a, weight_a, (1 - first_a + vertex_a) & 3, value_b, weight_b,
            (2 + first_b + vertex_b) & 3)


@intrinsic
def _diagonal_pair(typingctx, f0, f1, f2, f3, g0, g1, g2, g3, orientation, v0, v1, v2, v3):
    """:func:`_ordinary_pair`'s tests and candidates, both diagonals at once.

    Diagonal a's triangle is 0 where ``side_a = f1 * orientation > 0`` and 1 elsewhere,
    b's 3 where ``side_b = f3 * orientation > 0`` and 2 elsewhere; each candidate is
    :func:`_barycentric` of the sizes of the pixel's edge signs opposite the triangle's
    vertices and their values. The two diagonals are the two lanes of vectors: one
    division instead of two, and the choice of triangle is a select in each lane (the
    compiler turns scalar selects into branches, which the diagonals' sides, as good as
    random from pixel to pixel, mispredict). Each lane rounds exactly as the scalar
    expressions. Returns ``(found, value_a, weight_a, vertex_a, value_b, weight_b,
    vertex_b, first_a, first_b)``, ``first_a`` 1 for triangle 0 (else 0), ``first_b`` 1
    for triangle 3.
    """
    signature = types.Tuple((types.boolean,) + (types.float64, types.float64, types.int64) * 2
                            + (types.int64, types.int64))(*([types.float64] * 13))

    def codegen(context, builder, signature, args):
        f0, f1, f2, f3, g0, g1, g2, g3, orientation, v0, v1, v2, v3 = args

        def pair(lane_a, lane_b):
            return _vector(builder, _PAIR, (lane_a, lane_b))

        absolute = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_PAIR, [_PAIR]), "llvm.fabs.v2f64")

        def size_pair(lane_a, lane_b):
            return builder.call(absolute, [pair(lane_a, lane_b)])

        def signs(lane_a, lane_b, relation):
            # (lane * orientation) relation 0, per lane
            oriented = builder.fmul(pair(lane_a, lane_b), pair(orientation, orientation))
            return builder.fcmp_ordered(relation, oriented, ir.Constant(_PAIR, [0.0, 0.0]))

        first = signs(f1, f3, ">")
        # Inside triangle 0 / 3: f0 and g0 / g3 turn like the cell; inside 1 / 2: f2 and
        # g1 / g2 the other way.
        inside = builder.or_(
            builder.and_(first, builder.and_(signs(f0, f0, ">="), signs(g0, g3, ">="))),
            builder.and_(signs(f1, f3, "<"), builder.and_(signs(f2, f2, "<="),
                                                          signs(g1, g2, "<="))))
        found = builder.and_(*_lanes(builder, inside))
        # Triangle 0: (f1, g0, f0) opposite slots 0, 1, 2; 1: (f2, g1, f1), slots 1, 2, 3;
        # 3: (f0, g3, f3), slots 3, 0, 1; 2: (f3, g2, f2), slots 2, 3, 0.
        a0 = builder.select(first, size_pair(f1, f0), size_pair(f2, f3))
        a1 = builder.select(first, size_pair(g0, g3), size_pair(g1, g2))
        a2 = builder.select(first, size_pair(f0, f3), size_pair(f1, f2))
        w0 = builder.select(first, pair(v0, v3), pair(v1, v2))
        w1 = builder.select(first, pair(v1, v0), pair(v2, v3))
        w2 = builder.select(first, pair(v2, v1), pair(v3, v0))
        inverse_total = builder.fdiv(ir.Constant(_PAIR, [1.0, 1.0]),
                                     builder.fadd(builder.fadd(a0, a1), a2))
        value = builder.fadd(
            builder.fadd(builder.fmul(w0, builder.fmul(a0, inverse_total)),
                         builder.fmul(w1, builder.fmul(a1, inverse_total))),
            builder.fmul(w2, builder.fmul(a2, inverse_total)))
        a01 = builder.select(builder.fcmp_ordered(">", a0, a1), a0, a1)
        weight = builder.fmul(builder.select(builder.fcmp_ordered(">", a01, a2), a01, a2),
                              inverse_total)
        vertex = builder.select(
            builder.fcmp_ordered(">=", a2, a01), ir.Constant(_INDEX_PAIR, [2, 2]),
            builder.select(builder.fcmp_ordered(">=", a1, a0),
                           ir.Constant(_INDEX_PAIR, [1, 1]), ir.Constant(_INDEX_PAIR, [0, 0])))
        candidates = zip(_lanes(builder, value), _lanes(builder, weight),
                         _lanes(builder, vertex))
        return context.make_tuple(
            builder, signature.return_type,
            [found, *(part for candidate in candidates for part in candidate),
             *_lanes(builder, builder.zext(first, _INDEX_PAIR))])

    return signature, codegen


@njit(cache=True, inline="always")
def _lowest_bit(bits):
    """Index of the lowest set bit of a 4-bit mask (not 0)."""
    if bits & 1:
        return 0
    if bits & 2:
        return 1
    if bits & 4:
        return 2
    return 3


@njit(cache=True, inline="always")
def _twice_area(x0, y0, x1, y1, x2, y2):
    return (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)


@intrinsic
def _row_span(typingctx, py, x0, y0, x1, y1, x2, y2, x3, y3, orientation):
    """Bounds ``(low, high)`` on x of row `py` inside a convex cell (corner slots 0-3).

    `orientation` is the sign of the cell's twice area. Each side a → b of the
    quadrilateral TL, TR, BR, BL bounds x from below or from above (inside,
    ``orientation * cross(b - a, p - a) >= 0``) where it crosses the row; `low` is the
    largest bound from below (-inf: none), `high` the smallest from above (inf). A nearly
    horizontal side (within ``_FLAT_SIDE``) bounds nothing, as its crossing is
    ill-conditioned, so the span is a superset either way; rounding stays far below
    ``_BOX_MARGIN``. The four sides are the lanes of vectors; the compiler keeps what
    does not depend on `py` out of the loop over a cell's rows.
    """
    signature = types.UniTuple(types.float64, 2)(*([types.float64] * 10))

    def codegen(context, builder, signature, args):
        py, x0, y0, x1, y1, x2, y2, x3, y3, orientation = args
        xs, ys = (x0, x1, x2, x3), (y0, y1, y2, y3)
        starts, ends = (0, 1, 3, 2), (1, 3, 2, 0)

        def quad(lanes):
            return _vector(builder, _QUAD, lanes)

        ax, ay = quad([xs[k] for k in starts]), quad([ys[k] for k in starts])
        dx = builder.fsub(quad([xs[k] for k in ends]), ax)
        dy = builder.fsub(quad([ys[k] for k in ends]), ay)
        crossing = builder.fadd(ax, builder.fmul(builder.fdiv(dx, dy),
                                                 builder.fsub(quad([py] * 4), ay)))
        absolute = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_QUAD, [_QUAD]), "llvm.fabs.v4f64")
        flat = builder.fcmp_ordered("<=", builder.call(absolute, [dy]),
                                    quad([ir.Constant(_F64, _FLAT_SIDE)] * 4))
        from_above = builder.fcmp_ordered(">", builder.fmul(quad([orientation] * 4), dy),
                                          quad([ir.Constant(_F64, 0.0)] * 4))
        lows = _lanes(builder, builder.select(
            builder.or_(flat, from_above), quad([ir.Constant(_F64, -math.inf)] * 4), crossing))
        highs = _lanes(builder, builder.select(
            builder.or_(flat, builder.not_(from_above)),
            quad([ir.Constant(_F64, math.inf)] * 4), crossing))

        def extreme(relation, values):
            best = values[0]
            for value in values[1:]:
                best = builder.select(builder.fcmp_ordered(relation, value, best), value, best)
            return best

        return context.make_tuple(builder, signature.return_type,
                                  [extreme(">", lows), extreme("<", highs)])

    return signature, codegen


@njit(cache=True)
def _is_ordinary_cell(x0, y0, x1, y1, x2, y2, x3, y3, low_x, high_x, low_y, high_y, width,
                      height, keeps_all_triangles):
    """Can a four-corner cell (TL, TR, BL, BR) take all four triangles on its whole box?

    Yes when it lies inside the image (no clamping, so no triangle is skipped for a
    zero-wide box), is convex (so its triangles lie in the quadrilateral TL, TR, BR, BL),
    has no sliver triangle and none of its triangles is dropped.
    Scalar arguments only: arrays would cost reference counting per cell.
    """
    if not (keeps_all_triangles and low_x >= 0.0 and high_x <= width - 1.0
            and low_y >= 0.0 and high_y <= height - 1.0):
        return False
    # Triangles (TL,TR,BL) and (BR,TL,TR) turn one way, (TR,BL,BR) and (BL,BR,TL) the
    # other, exactly when the quadrilateral is convex.
    area0 = _twice_area(x0, y0, x1, y1, x2, y2)
    area1 = _twice_area(x1, y1, x2, y2, x3, y3)
    area2 = _twice_area(x2, y2, x3, y3, x0, y0)
    area3 = _twice_area(x3, y3, x0, y0, x1, y1)
    if not (area0 * area3 > 0.0 and area1 * area2 > 0.0 and area0 * area1 < 0.0):
        return False
    # The cell's magnitude bounds each triangle's, so this sliver test is the stricter.
    limit = _SLIVER_RATIO * (width + height + max(high_x, high_y)) ** 2
    return min(abs(area0), abs(area1), abs(area2), abs(area3)) > limit


# The numpy error model: the first loop divides unused sums too, harmlessly.
@njit(cache=True, error_model="numpy")
def _finish_band(raster_filter, acc, count, span, log_head, log_value, log_weight, log_raster,
                 log_next, image, counts):
    """Write the final value of every pixel of the band into `image` (flat, (P,)), its
    candidate count into `counts` (flat, (P,), or empty: not wanted), and clear `count`.

    With a reference filter, a pixel holding a candidate more than 1 raster step from its
    reference (foreground and background meet there, :func:`_is_conflict`) keeps only the
    candidates within ±1 of it: they are taken from its log chain, in their order, and its
    count becomes theirs. The other pixels keep all their candidates.
    """
    filtering = raster_filter != FILTER_NONE
    # The pairs kept lazily (most pixels): only their sums are in acc, and their weights
    # (each at least 1/3) never sum to 0. Divided for every pixel, in a loop the compiler
    # vectorises; the loop below overwrites the other pixels.
    for pixel in range(count.shape[0]):
        image[pixel] = acc[SUM_WEIGHTED_VALUE, pixel] / acc[SUM_WEIGHT, pixel]
    wants_counts = counts.shape[0] > 0
    for pixel in range(count.shape[0]):
        n = count[pixel]
        count[pixel] = 0
        if n < 0:
            if wants_counts:
                counts[pixel] = 2
            continue
        if filtering and n > 1:
            ref_rx, ref_ry = span[pixel, REF_RX], span[pixel, REF_RY]
            if _is_conflict(ref_rx, ref_ry, span[pixel, LOW_RX], span[pixel, HIGH_RX],
                            span[pixel, LOW_RY], span[pixel, HIGH_RY]):
                value, kept = _chain_average(n, log_head[pixel], log_value, log_weight,
                                             log_raster, log_next, True, ref_rx, ref_ry)
                if wants_counts:
                    counts[pixel] = kept
                image[pixel] = value
                continue
        if wants_counts:
            counts[pixel] = n
        image[pixel] = pixel_average(n, acc[FIRST_VALUE, pixel], acc[SUM_WEIGHT, pixel],
                                     acc[SUM_WEIGHTED_VALUE, pixel])


@njit(cache=True, inline="always")
def _chain_average(n, entry, values, log_weight, log_raster, log_next, selective, ref_rx,
                   ref_ry):
    """The average of a pixel's `n` logged candidates, its chain starting at `entry`, each
    candidate's value from `values` (indexed by log entry), and how many it kept: all, or
    with `selective` only those within ±1 raster step of the reference ``(ref_rx, ref_ry)``,
    in their order (:func:`_finish_band`)."""
    kept = 0
    first_value = sum_weight = sum_weighted_value = 0.0
    for _ in range(n):
        if not selective or (abs(log_raster[entry, 0] - ref_rx) <= 1
                             and abs(log_raster[entry, 1] - ref_ry) <= 1):
            value, weight = values[entry], log_weight[entry]
            if kept == 0:
                first_value, sum_weight = value, weight
                sum_weighted_value = weight * value
            else:
                sum_weight += weight
                sum_weighted_value += weight * value
            kept += 1
        entry = log_next[entry]
    return pixel_average(kept, first_value, sum_weight, sum_weighted_value), kept


@njit(cache=True, inline="always")
def _is_conflict(ref_rx, ref_ry, low_rx, high_rx, low_ry, high_ry):
    """Does a pixel hold a candidate more than 1 raster step from its reference, given the
    range of its candidates' raster indices? (Scalars: no reference counting per pixel.)"""
    return (high_rx - ref_rx > 1 or ref_rx - low_rx > 1 or high_ry - ref_ry > 1
            or ref_ry - low_ry > 1)


# As _rasterise_band, so that the pairs are computed again bit for bit.
@njit(cache=True, fastmath={"nnan", "nsz"}, error_model="numpy")
def _finish_channels(grid, positions, channels, squared_from, raster_filter, band_top, width,
                     count, span, log_head, log_weight, log_raster, log_next, log_channels,
                     channel_images):
    """Write every channel's value of every pixel of the band into `channel_images`
    (·, H·W), averaged over the candidates :func:`_finish_band` keeps for the pixel's value,
    with their weights and in their order; NaN where the value has none. Channels
    ``[0, squared_from)`` are written to their rows; the squares of the others (if any) are
    summed, in their order, into row `squared_from`. Call it before :func:`_finish_band`,
    which clears `count`.

    A pair kept lazily (``count`` ``~cell``) is computed again from its cell; the other
    pixels' candidates are in their log chains (`log_channels`, (C, K): each candidate's
    channel values, interpolated like its value). The other parameters are those of
    :func:`_rasterise_band`.
    """
    filtering = raster_filter != FILTER_NONE
    cells_per_row = grid.shape[1] - 1
    offset = band_top * width
    corner_point = np.empty(4, dtype=np.int64)
    pair = np.empty((2, channels.shape[0]))
    pixel_values = np.empty(channels.shape[0])
    for pixel in range(count.shape[0]):
        n = count[pixel]
        out = offset + pixel
        if n == 0:
            for row in range(channel_images.shape[0]):
                channel_images[row, out] = np.nan
            continue
        if n < 0:
            cy, cx = divmod(~n, cells_per_row)
            tl, tr = grid[cy, cx], grid[cy, cx + 1]
            bl, br = grid[cy + 1, cx], grid[cy + 1, cx + 1]
            corner_point[0], corner_point[1], corner_point[2], corner_point[3] = tl, tr, bl, br
            x0, y0 = positions[tl, 0], positions[tl, 1]
            x1, y1 = positions[tr, 0], positions[tr, 1]
            x2, y2 = positions[bl, 0], positions[bl, 1]
            x3, y3 = positions[br, 0], positions[br, 1]
            f0, f1, f2, f3, g0, g1, g2, g3 = _cell_edges(
                float(pixel % width), float(band_top + pixel // width), x0, y0, x1, y1, x2,
                y2, x3, y3)
            weight_a, weight_b = _pair_channels(channels, pair, 0, corner_point, f0, f1, f2,
                                                f3, g0, g1, g2, g3,
                                                _orientation(x0, y0, x1, y1, x2, y2))
            for channel in range(channels.shape[0]):
                # as _finish_band divides the lazy pair's sums
                pixel_values[channel] = ((weight_a * pair[0, channel]
                                          + weight_b * pair[1, channel])
                                         / (weight_a + weight_b))
        else:
            selective = False
            ref_rx = ref_ry = 0
            if filtering and n > 1:  # (span has rows only with a filter)
                ref_rx, ref_ry = span[pixel, REF_RX], span[pixel, REF_RY]
                selective = _is_conflict(ref_rx, ref_ry, span[pixel, LOW_RX],
                                         span[pixel, HIGH_RX], span[pixel, LOW_RY],
                                         span[pixel, HIGH_RY])
            for channel in range(channels.shape[0]):
                pixel_values[channel] = _chain_average(
                    n, log_head[pixel], log_channels[:, channel], log_weight, log_raster,
                    log_next, selective, ref_rx, ref_ry)[0]
        for channel in range(squared_from):
            channel_images[channel, out] = pixel_values[channel]
        if squared_from < channels.shape[0]:
            squares = pixel_values[squared_from] * pixel_values[squared_from]
            for channel in range(squared_from + 1, channels.shape[0]):
                squares += pixel_values[channel] * pixel_values[channel]
            channel_images[squared_from, out] = squares
