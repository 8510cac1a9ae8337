"""The TMRP kernel's vector intrinsics against the scalar expressions they stand for.

Bit for bit: the edge signs decide pixels exactly on an edge, and the candidates' values and
weights must not depend on which lanes computed them. The cells are random quadrilaterals
around unit raster cells, with integer corners for some (pixels then lie exactly on their
sides and diagonals).
"""

import math

import numpy as np
from numba import njit

from transpec3d.raster import _tmrp_kernel as kernel

CELLS = 400


@njit
def _edges_and_pairs(pixels, corners, orientations, values):
    """_cell_edges and _ordinary_pair of every pixel (P, 2) with its cell (P, 8): (P, 8) edge
    signs and (P, 7) pair results (found, value, weight, slot of a; of b; as floats)."""
    edges = np.empty((len(pixels), 8))
    pairs = np.empty((len(pixels), 7))
    for i in range(len(pixels)):
        x0, y0, x1, y1, x2, y2, x3, y3 = corners[i]
        f0, f1, f2, f3, g0, g1, g2, g3 = kernel._cell_edges(pixels[i, 0], pixels[i, 1], x0, y0,
                                                            x1, y1, x2, y2, x3, y3)
        edges[i, 0], edges[i, 1], edges[i, 2], edges[i, 3] = f0, f1, f2, f3
        edges[i, 4], edges[i, 5], edges[i, 6], edges[i, 7] = g0, g1, g2, g3
        v0, v1, v2, v3 = values[i]
        found, value_a, weight_a, slot_a, value_b, weight_b, slot_b = kernel._ordinary_pair(
            f0, f1, f2, f3, g0, g1, g2, g3, orientations[i], v0, v1, v2, v3)
        pairs[i, 0], pairs[i, 1], pairs[i, 2] = 1.0 if found else 0.0, value_a, weight_a
        pairs[i, 3], pairs[i, 4], pairs[i, 5], pairs[i, 6] = slot_a, value_b, weight_b, slot_b
    return edges, pairs


@njit
def _row_spans(rows, corners, orientations):
    spans = np.empty((len(rows), 2))
    for i in range(len(rows)):
        x0, y0, x1, y1, x2, y2, x3, y3 = corners[i]
        spans[i, 0], spans[i, 1] = kernel._row_span(rows[i], x0, y0, x1, y1, x2, y2, x3, y3,
                                                    orientations[i])
    return spans


def _edge_sign(px, py, ax, ay, bx, by):
    return (px - bx) * (ay - by) - (ax - bx) * (py - by)


def _barycentric(a0, a1, a2, v0, v1, v2):
    """The scalar kernel's candidate (value, weight, vertex), in plain Python floats."""
    inverse_total = 1.0 / (a0 + a1 + a2)
    value = v0 * (a0 * inverse_total) + v1 * (a1 * inverse_total) + v2 * (a2 * inverse_total)
    a01 = max(a0, a1)
    return value, max(a01, a2) * inverse_total, 2 if a2 >= a01 else (1 if a1 >= a0 else 0)


def _scalar_pair(edges, orientation, values):
    """_ordinary_pair written out with scalar branches, as the kernel had it."""
    f0, f1, f2, f3, g0, g1, g2, g3 = edges
    v0, v1, v2, v3 = values
    side_a, side_b = f1 * orientation, f3 * orientation
    up_a, up_b = side_a > 0.0, side_b > 0.0
    in_a = ((f0 * orientation >= 0.0 and g0 * orientation >= 0.0) if up_a else
            (f2 * orientation <= 0.0 and g1 * orientation <= 0.0))
    in_b = ((f0 * orientation >= 0.0 and g3 * orientation >= 0.0) if up_b else
            (f2 * orientation <= 0.0 and g2 * orientation <= 0.0))
    found = side_a != 0.0 and side_b != 0.0 and in_a and in_b
    value_a, weight_a, vertex_a = (_barycentric(abs(f1), abs(g0), abs(f0), v0, v1, v2) if up_a
                                   else _barycentric(abs(f2), abs(g1), abs(f1), v1, v2, v3))
    value_b, weight_b, vertex_b = (_barycentric(abs(f0), abs(g3), abs(f3), v3, v0, v1) if up_b
                                   else _barycentric(abs(f3), abs(g2), abs(f2), v2, v3, v0))
    return (found, value_a, weight_a, (1 - up_a + vertex_a) & 3, value_b, weight_b,
            (2 + up_b + vertex_b) & 3)


def _cells(rng, integer):
    """Corners (C, 8) as (x0, y0, …, x3, y3) of slots TL, TR, BL, BR, scaled, sheared and
    jittered unit cells, and their orientations (C,)."""
    unit = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    scale = rng.uniform(1.0, 4.0, (CELLS, 1))
    shear = rng.uniform(-0.5, 0.5, (CELLS, 1))
    corners = unit * scale + rng.uniform(-0.3, 0.3, (CELLS, 8)) * scale
    corners[:, 0::2] += shear * corners[:, 1::2] + rng.uniform(0, 50, (CELLS, 1))
    corners[:, 1::2] += rng.uniform(0, 50, (CELLS, 1))
    if integer:
        corners = np.round(corners * 2)
    x0, y0, x1, y1, x2, y2 = corners[:, :6].T
    orientations = np.where((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) > 0.0, 1.0, -1.0)
    return corners, orientations


def _box_pixels(corners):
    """The integer pixels of each cell's box: pixels (P, 2) and the cell of each (P,)."""
    pixels, cells = [], []
    for cell, corner in enumerate(corners):
        xs, ys = corner[0::2], corner[1::2]
        grid = np.mgrid[math.floor(ys.min()):math.ceil(ys.max()) + 1,
                        math.floor(xs.min()):math.ceil(xs.max()) + 1].reshape(2, -1).T
        pixels.append(grid[:, ::-1].astype(np.float64))
        cells.append(np.full(len(grid), cell))
    return np.concatenate(pixels), np.concatenate(cells)


def test_edge_signs_and_pair_candidates_round_as_the_scalar_expressions():
    rng = np.random.default_rng(7)
    for integer in (False, True):
        corners, orientations = _cells(rng, integer)
        pixels, cells = _box_pixels(corners)
        values = rng.normal(100.0, 30.0, (len(corners), 4))[cells]
        edges, pairs = _edges_and_pairs(pixels, corners[cells], orientations[cells], values)
        found = 0
        for (px, py), corner, orientation, value, edge, pair in zip(
                pixels, corners[cells], orientations[cells], values, edges, pairs):
            x0, y0, x1, y1, x2, y2, x3, y3 = corner
            expected_edges = (
                _edge_sign(px, py, x0, y0, x1, y1), _edge_sign(px, py, x1, y1, x2, y2),
                _edge_sign(px, py, x2, y2, x3, y3), _edge_sign(px, py, x3, y3, x0, y0),
                _edge_sign(px, py, x2, y2, x0, y0), _edge_sign(px, py, x3, y3, x1, y1),
                _edge_sign(px, py, x0, y0, x2, y2), _edge_sign(px, py, x1, y1, x3, y3))
            assert tuple(edge) == expected_edges
            expected = _scalar_pair(expected_edges, orientation, value)
            assert bool(pair[0]) == expected[0]
            if expected[0]:  # the other pixels' candidates are not used
                found += 1
                assert tuple(pair[1:]) == expected[1:]
        assert found > len(pixels) // 4
    # Integer corners put pixels exactly on the diagonals (side 0: not found).
    assert np.count_nonzero((edges[:, 1] == 0.0) | (edges[:, 3] == 0.0)) > 0


def test_row_span_holds_every_pixel_inside_the_quadrilateral():
    rng = np.random.default_rng(8)
    for integer in (False, True):
        corners, orientations = _cells(rng, integer)
        convex = _convex(corners)
        corners, orientations = corners[convex], orientations[convex]
        pixels, cells = _box_pixels(corners)
        spans = _row_spans(pixels[:, 1], corners[cells], orientations[cells])
        inside = _inside_or_on(pixels, corners[cells], orientations[cells])
        in_span = ((pixels[:, 0] >= np.ceil(spans[:, 0] - kernel._BOX_MARGIN))
                   & (pixels[:, 0] <= np.floor(spans[:, 1] + kernel._BOX_MARGIN)))
        assert inside.sum() > len(pixels) // 4
        assert np.all(in_span[inside])
        assert np.count_nonzero(in_span) < 0.9 * len(pixels)  # the span narrows the rows


def _ring(corners):
    """The quadrilaterals TL, TR, BR, BL (slots 0, 1, 3, 2): (C, 4, 2) and their sides."""
    ring = corners.reshape(-1, 4, 2)[:, [0, 1, 3, 2]]
    return ring, np.roll(ring, -1, axis=1) - ring


def _convex(corners):
    ring, sides = _ring(corners)
    following = np.roll(sides, -1, axis=1)
    turns = sides[..., 0] * following[..., 1] - sides[..., 1] * following[..., 0]
    return np.all(turns > 0, axis=1) | np.all(turns < 0, axis=1)


def _inside_or_on(pixels, corners, orientations):
    """Is each pixel (P, 2) inside or on its convex quadrilateral (P, 8)?"""
    ring, sides = _ring(corners)
    offsets = pixels[:, None, :] - ring
    turns = sides[..., 0] * offsets[..., 1] - sides[..., 1] * offsets[..., 0]
    return np.all(turns * orientations[:, None] >= 0, axis=1)
