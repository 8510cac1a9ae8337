"""TMRP against the reference program's output, hand-computed cells and analytic fields."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from transpec3d.errors import TranspecError
from transpec3d.io.bbf import read_bbf
from transpec3d.io.ply import read_ply
from transpec3d.raster._pixel_state import BandStatePool
from transpec3d.raster.tmrp import place_points_on_raster, tmrp
from test_data import TMRP_CONFORMANCE

# Every test here runs with the ahead-of-time and the JIT kernels (tests/raster/conftest.py).
pytestmark = pytest.mark.usefixtures("tmrp_kernels")

CONFORMANCE = TMRP_CONFORMANCE
CONFORMANCE_SHAPE = (120, 150)


def conformance_cloud():
    columns = read_ply(CONFORMANCE / "cloud.ply")
    positions = np.stack([columns["x"], columns["y"]], axis=1)
    raster_index = np.stack([columns["raster_x"], columns["raster_y"]], axis=1)
    return positions, columns["z"], raster_index


def on_some_triangle_edge(pixel, positions, raster_index):
    """Does the pixel centre lie exactly on a segment between raster neighbours?

    Those are the pixels where the reference's Heron areas can cancel to NaN.
    """
    px, py = pixel
    lookup = {tuple(index): position for index, position in zip(raster_index.tolist(), positions)}
    for (rx, ry), a in lookup.items():
        for dx, dy in ((1, 0), (0, 1), (1, 1), (-1, 1)):
            b = lookup.get((rx + dx, ry + dy))
            if b is None:
                continue
            cross = (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])
            inside = min(a[0], b[0]) <= px <= max(a[0], b[0]) and min(a[1], b[1]) <= py <= max(
                a[1], b[1])
            if cross == 0.0 and inside:
                return True
    return False


@pytest.mark.parametrize("raster_filter", ["min", "max", "none"])
def test_conformance_with_reference_program(raster_filter):
    positions, values, raster_index = conformance_cloud()
    reference = read_bbf(CONFORMANCE / f"tmrp_{raster_filter}.bbf")
    image = tmrp(positions, values, raster_index, CONFORMANCE_SHAPE, raster_filter)

    ours_valid = ~np.isnan(image)
    reference_valid = ~np.isnan(reference)
    # Only the reference's Heron cancellation may leave a pixel NaN that we fill.
    heron_pixels = np.argwhere(ours_valid & ~reference_valid)
    assert not np.any(reference_valid & ~ours_valid)
    for row, column in heron_pixels:
        assert on_some_triangle_edge((column, row), positions, raster_index)
    print(f"{raster_filter}: {len(heron_pixels)} pixel(s) NaN in the reference by Heron "
          f"cancellation; {int(reference_valid.sum())} valid pixels compared")
    both = ours_valid & reference_valid
    assert np.max(np.abs(image[both] - reference[both])) <= 1e-6


def square_cell(values=(10.0, 12.0, 14.0, 16.0), missing=None):
    """A 2x2 raster onto pixels (0,0), (2,0), (0,2), (2,2): TL, TR, BL, BR."""
    positions = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]])
    raster = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    values = np.asarray(values, dtype=float)
    keep = np.array([i != missing for i in range(4)])
    return positions[keep], values[keep], raster[keep]


def test_full_cell_uses_both_diagonals():
    # Values of the linear field 10 + x + 2y at the corners.
    positions, values, raster = square_cell((10.0, 12.0, 14.0, 16.0))
    image, counts = tmrp(positions, values, raster, (3, 3), "none", return_counts=True)
    y, x = np.mgrid[0:3, 0:3]
    np.testing.assert_allclose(image, 10 + x + 2 * y, rtol=0, atol=1e-12)
    # Candidates: [x+y<=2] (TL,TR,BL) + [x+y>=2] (TR,BL,BR) + [y>=x] (BL,BR,TL) + [y<=x].
    expected = (x + y <= 2).astype(int) + (x + y >= 2) + (y >= x) + (y <= x)
    np.testing.assert_array_equal(counts, expected)
    assert counts.dtype == np.int32


@pytest.mark.parametrize("missing", [0, 1, 2, 3])
def test_three_corners_form_one_triangle(missing):
    positions, values, raster = square_cell((10.0, 12.0, 14.0, 16.0), missing=missing)
    image, counts = tmrp(positions, values, raster, (3, 3), "min", return_counts=True)
    y, x = np.mgrid[0:3, 0:3]
    inside = {0: x + y >= 2, 1: y >= x, 2: y <= x, 3: x + y <= 2}[missing]
    np.testing.assert_array_equal(counts, inside.astype(int))
    np.testing.assert_allclose(image[inside], (10 + x + 2 * y)[inside], rtol=0, atol=1e-12)
    assert np.all(np.isnan(image[~inside]))


def test_pixel_on_an_edge_takes_the_edge_interpolation():
    # Pixel (1, 0) lies on the edge TL-TR of the single triangle (TL, TR, BL).
    positions, values, raster = square_cell((4.0, 8.0, 1.0, 0.0), missing=3)
    image = tmrp(positions, values, raster, (3, 3), "none")
    assert image[0, 1] == pytest.approx(6.0, abs=1e-12)
    assert image[1, 1] == pytest.approx((4.0 * 0 + 8.0 * 0.5 + 1.0 * 0.5), abs=1e-12)


def test_single_candidate_keeps_its_value_exactly():
    positions = np.array([[0.3, 0.1], [3.7, 0.4], [0.2, 2.9]])
    values = np.array([1 / 3, np.pi, np.e])
    raster = np.array([[0, 0], [1, 0], [0, 1]])
    image, counts = tmrp(positions, values, raster, (4, 4), "none", return_counts=True)
    # Pixel (1, 1): barycentric weights from twice the sub-triangle areas, by hand.
    p = np.array([1.0, 1.0])

    def twice_area(a, b, c):
        return abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))

    areas = [twice_area(p, positions[1], positions[2]), twice_area(p, positions[2], positions[0]),
             twice_area(p, positions[0], positions[1])]
    candidate = np.dot(values, np.array(areas) / sum(areas))
    assert counts[1, 1] == 1
    assert image[1, 1] == pytest.approx(candidate, rel=1e-15)
    single = counts == 1
    assert np.all(np.isfinite(image[single]))


def test_vertex_pixel_returns_the_point_value_bit_exactly():
    positions = np.array([[1.0, 1.0], [3.5, 1.0], [1.0, 3.5]])
    values = np.array([0.1 + 0.2, 5.0, 7.0])
    image = tmrp(positions, values, np.array([[0, 0], [1, 0], [0, 1]]), (5, 5), "min")
    assert image[1, 1] == values[0]


def test_zero_width_clamped_box_skips_the_triangle():
    # x spans [-2, 0]: floor(min) clamps to 0 == ceil(max), so the reference skips the
    # triangles although pixel column 0 lies on their edges.
    positions = np.array([[-2.0, 0.0], [0.0, 0.0], [-2.0, 2.0], [0.0, 2.0]])
    image = tmrp(positions, np.ones(4), np.array([[0, 0], [1, 0], [0, 1], [1, 1]]), (3, 3))
    assert np.all(np.isnan(image))


def test_degenerate_triangles_give_no_candidates():
    # TL, TR, BL on the line y = x: triangle (TL, TR, BL) has no area; the sliver path
    # (full box, no early stop) must still find the other triangles' pixels.
    positions = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 2.0]])
    raster = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    values = np.array([1.0, 2.0, 3.0, 4.0])
    image, counts = tmrp(positions, values, raster, (3, 3), "none", return_counts=True)
    alone, alone_counts = tmrp(positions[1:], values[1:], raster[1:], (3, 3), "none",
                               return_counts=True)
    # Without TL only (TR, BL, BR) remains, which is triangle 2 of the full cell; the full
    # cell adds triangles 3 (BL, BR, TL) and 4 (BR, TL, TR) on the same pixels.
    assert np.all(counts >= alone_counts)
    valid = ~np.isnan(alone)
    np.testing.assert_array_equal(~np.isnan(image), counts > 0)
    assert np.all(np.isfinite(image[valid]))
    collinear, collinear_counts = tmrp(positions[:3], values[:3], raster[:3], (3, 3),
                                       "none", return_counts=True)
    assert collinear_counts.sum() == 0 and np.all(np.isnan(collinear))


def test_far_away_vertex_is_clamped_like_the_reference():
    # The box of a triangle reaching x = 1e20 is clamped to the image; no integer overflow.
    positions = np.array([[0.0, 0.0], [1e20, 0.0], [0.0, 3.0]])
    values = np.array([1.0, 2.0, 3.0])
    image = tmrp(positions, values, np.array([[0, 0], [1, 0], [0, 1]]), (4, 4), "none")
    assert np.isfinite(image[0]).all() and np.isnan(image[3, 1:]).all()
    assert np.nanmin(image) >= 1.0 - 1e-9 and np.nanmax(image) <= 3.0 + 1e-9


def two_overlapping_surfaces():
    """Raster columns 0-1 (value 5) and 3-4 (value 9) seen on the same 3x3 pixels.

    Column 2 is missing, so no cell joins the two surfaces; every pixel gets candidates
    whose raster indices are 3 apart.
    """
    square = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]])
    near = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    positions = np.concatenate([square, square])
    raster = np.concatenate([near, near + [3, 0]])
    values = np.array([5.0] * 4 + [9.0] * 4)
    return positions, values, raster


@pytest.mark.parametrize("raster_filter, expected", [("min", 5.0), ("max", 9.0), ("none", 7.0)])
def test_reference_filter_separates_surfaces(raster_filter, expected):
    positions, values, raster = two_overlapping_surfaces()
    image, counts = tmrp(positions, values, raster, (3, 3), raster_filter, return_counts=True)
    np.testing.assert_allclose(image, expected, rtol=0, atol=1e-12)
    y, x = np.mgrid[0:3, 0:3]
    one_surface = (x + y <= 2).astype(int) + (x + y >= 2) + (y >= x) + (y <= x)
    factor = 2 if raster_filter == "none" else 1
    np.testing.assert_array_equal(counts, factor * one_surface)


def test_filter_keeps_raster_neighbours_of_the_reference():
    # A 3x2 raster: the max value sits at raster (2, 0); a candidate from the vertex at
    # raster (0, 1) is 2 columns away and must go, those of (1, *) and (2, *) stay.
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0]])
    # Fold the raster: column 2 lands back on the pixels of column 0.
    positions[[2, 5], 0] = 0.0
    raster = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]])
    values = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 3.0])
    image, counts = tmrp(positions, values, raster, (2, 2), "max", return_counts=True)
    unfiltered, all_counts = tmrp(positions, values, raster, (2, 2), "none", return_counts=True)
    assert np.all(counts <= all_counts)
    assert counts[0, 0] < all_counts[0, 0]
    assert image[0, 0] > unfiltered[0, 0]


@settings(max_examples=40, deadline=None)
@given(
    raster_width=st.integers(2, 7),
    raster_height=st.integers(2, 7),
    spacing=st.floats(1.3, 4.0),
    angle=st.floats(-np.pi, np.pi),
    shear=st.floats(-0.4, 0.4),
    coefficients=st.tuples(st.floats(-50, 50), st.floats(-3, 3), st.floats(-3, 3)),
    raster_filter=st.sampled_from(["min", "max", "none"]),
)
def test_affine_raster_reproduces_a_linear_field(raster_width, raster_height, spacing, angle,
                                                 shear, coefficients, raster_filter):
    rx, ry = np.meshgrid(np.arange(raster_width), np.arange(raster_height))
    raster = np.stack([rx.ravel(), ry.ravel()], axis=1)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    linear = spacing * rotation @ np.array([[1.0, shear], [0.0, 1.0]])
    extent = np.abs(linear) @ [raster_width, raster_height]
    offset = extent + 1.5
    positions = raster @ linear.T + offset
    a, b, c = coefficients
    values = a + b * positions[:, 0] + c * positions[:, 1]
    shape = (int(2 * extent[1] + 4), int(2 * extent[0] + 4))
    image = tmrp(positions, values, raster, shape, raster_filter)

    y, x = np.mgrid[0:shape[0], 0:shape[1]]
    valid = ~np.isnan(image)
    expected = a + b * x + c * y
    assert np.max(np.abs(image[valid] - expected[valid]), initial=0.0) <= 1e-9 * (1 + abs(a))
    # Every pixel strictly inside the parallelogram of the raster is covered.
    uv = np.linalg.solve(linear, np.stack([x.ravel() - offset[0], y.ravel() - offset[1]]))
    margin = 1e-9
    inside = ((uv[0] > margin) & (uv[0] < raster_width - 1 - margin)
              & (uv[1] > margin) & (uv[1] < raster_height - 1 - margin)).reshape(shape)
    assert np.all(valid[inside])


def step_surface():
    """A 4x2 raster on pixels 0, 2, 4, 6: values 10, 10 | 100, 100 (a depth step)."""
    rx, ry = np.meshgrid(np.arange(4), np.arange(2))
    raster = np.stack([rx.ravel(), ry.ravel()], axis=1)
    positions = 2.0 * raster.astype(float)
    values = np.where(raster[:, 0] < 2, 10.0, 100.0)
    return positions, values, raster


def test_value_jump_options_cut_the_rubber_sheet():
    positions, values, raster = step_surface()
    joined = tmrp(positions, values, raster, (3, 7), "none")
    assert np.all(np.isfinite(joined[:, 3]))  # bridged between columns 2 and 4
    for options in ({"max_value_jump": 50.0}, {"relative_value_jump": 2.0}):
        cut = tmrp(positions, values, raster, (3, 7), "none", **options)
        assert np.all(np.isnan(cut[:, 3]))
        np.testing.assert_array_equal(cut[:, :3], 10.0)
        np.testing.assert_array_equal(cut[:, 4:], 100.0)
    # A threshold above the step changes nothing.
    same = tmrp(positions, values, raster, (3, 7), "none", max_value_jump=1000.0)
    np.testing.assert_array_equal(same, joined)


def test_relative_jump_keeps_steep_surfaces_and_cuts_steps():
    # Values rx² steepen to steps of 13; between raster columns 4 and 5 a jump of 200.
    rx, ry = np.meshgrid(np.arange(8), np.arange(3))
    raster = np.stack([rx.ravel(), ry.ravel()], axis=1)
    positions = 2.0 * raster.astype(float)
    values = raster[:, 0] ** 2 + np.where(raster[:, 0] >= 5, 200.0, 0.0)
    shape = (5, 15)
    relative = tmrp(positions, values, raster, shape, "none", relative_value_jump=3.0)
    assert np.all(np.isnan(relative[:, 9]))  # between columns 4 and 5: cut
    assert np.all(np.isfinite(relative[:, 11:15]))  # steps 11 and 13 stay
    absolute = tmrp(positions, values, raster, shape, "none", max_value_jump=12.0)
    assert np.all(np.isnan(absolute[:, 13]))  # the absolute limit also cuts the step of 13


def test_value_jump_must_be_positive():
    positions, values, raster = step_surface()
    with pytest.raises(TranspecError, match="positive"):
        tmrp(positions, values, raster, (3, 7), max_value_jump=0.0)


def test_duplicate_raster_indices_are_reported_with_count_and_example():
    positions, values, raster = square_cell()
    raster = np.concatenate([raster, [[1, 0], [1, 1]]])
    positions = np.concatenate([positions, [[5.0, 5.0], [6.0, 6.0]]])
    values = np.concatenate([values, [1.0, 2.0]])
    with pytest.raises(TranspecError, match=r"2 point\(s\) reuse .*point 4 at raster index 1x0"):
        tmrp(positions, values, raster, (8, 8))


@pytest.mark.parametrize("threads", ["1", "2", "3"])
def test_placement_on_threads_agrees_with_one_thread(threads, monkeypatch):
    # Enough points for the placement to be split between threads by point ranges; the
    # points come in shuffled order, with duplicates in the first and in the last rows.
    rng = np.random.default_rng(5)
    rx, ry = np.meshgrid(np.arange(400), np.arange(300))
    raster = np.stack([rx.ravel(), ry.ravel()], axis=1).astype(np.int32)
    order = rng.permutation(len(raster))
    raster = np.concatenate([raster[order], [[7, 299], [3, 0], [7, 299]]]).astype(np.int32)
    positions = raster * 0.5 + rng.uniform(0.0, 0.1, size=raster.shape)
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    with pytest.raises(TranspecError) as alone:
        place_points_on_raster(raster, positions)
    grid, low, high = place_points_on_raster(raster[:-3], positions[:-3])
    monkeypatch.setenv("NUMBA_NUM_THREADS", threads)
    with pytest.raises(TranspecError) as split:
        place_points_on_raster(raster, positions)
    assert str(split.value) == str(alone.value)
    assert "3 point(s) reuse" in str(alone.value) and f"point {len(order)} " in str(alone.value)
    for got, expected in zip(place_points_on_raster(raster[:-3], positions[:-3]),
                             (grid, low, high)):
        np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(np.sort(grid.ravel()), np.arange(len(order)))


@pytest.mark.parametrize("raster", [[[0, 0], [1, 0], [2, 0]], [[0, 0], [0, 1], [0, 2]]])
def test_raster_smaller_than_2x2_is_refused(raster):
    with pytest.raises(TranspecError, match="at least 2 raster columns and 2 rows"):
        tmrp(np.zeros((3, 2)), np.zeros(3), np.array(raster), (4, 4))


def test_empty_cloud_is_refused():
    with pytest.raises(TranspecError, match="at least 2 raster columns"):
        tmrp(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2), dtype=int), (4, 4))


def test_integer_valued_float_raster_is_accepted_and_fractions_are_refused():
    positions, values, raster = square_cell()
    as_float = tmrp(positions, values, raster.astype(float), (3, 3))
    np.testing.assert_array_equal(as_float, tmrp(positions, values, raster, (3, 3)))
    fractional = raster.astype(float)
    fractional[2, 1] = 0.5
    with pytest.raises(TranspecError, match=r"1 non-integer value\(s\) \(first: point 2"):
        tmrp(positions, values, fractional, (3, 3))


@pytest.mark.parametrize("what", ["positions", "values"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_refused(what, bad):
    positions, values, raster = square_cell()
    if what == "positions":
        positions[1, 0] = bad
    else:
        values[3] = bad
    with pytest.raises(TranspecError, match=f"NaN or infinite {what}"):
        tmrp(positions, values, raster, (3, 3))


def test_bad_arguments_are_refused():
    positions, values, raster = square_cell()
    with pytest.raises(TranspecError, match="unknown raster filter"):
        tmrp(positions, values, raster, (3, 3), "median")
    with pytest.raises(TranspecError, match="shape"):
        tmrp(positions, values, raster, (0, 3))
    with pytest.raises(TranspecError, match="raster index must have shape"):
        tmrp(positions, values, raster[:3], (3, 3))


def test_sparse_raster_is_refused_before_allocating():
    positions, values, raster = square_cell()
    raster = raster * 30000
    with pytest.raises(TranspecError, match="raster indices span"):
        tmrp(positions, values, raster, (3, 3))


def tmrp_by_hand(positions, values, raster_index, shape, raster_filter):
    """TMRP written out triangle by triangle in the reference program's order.

    With the kernels' expressions (edge signs, areas, weights, sums in candidate order),
    so the results must agree bit for bit; the reference's own boxes, no shortcuts.
    """
    height, width = shape
    lookup = {(int(rx), int(ry)): i for i, (rx, ry) in enumerate(raster_index)}
    candidates = [[[] for _ in range(width)] for _ in range(height)]

    def edge(px, py, a, b):
        return (px - b[0]) * (a[1] - b[1]) - (a[0] - b[0]) * (py - b[1])

    def span(low, high, size):
        return (int(np.floor(min(max(low, 0.0), size - 1.0))),
                int(np.ceil(min(max(high, 0.0), size - 1.0))))

    low_rx, low_ry = raster_index.min(axis=0)
    high_rx, high_ry = raster_index.max(axis=0)
    for cy in range(low_ry, high_ry):
        for cx in range(low_rx, high_rx):
            slots = [(cx + dx, cy + dy) for dy in (0, 1) for dx in (0, 1)]
            present = [slot for slot in slots if slot in lookup]
            if len(present) < 3:
                continue
            triangles = ([present] if len(present) == 3
                         else [[present[(t + k) % 4] for k in range(3)] for t in range(4)])
            for triangle in triangles:
                corners = [positions[lookup[slot]] for slot in triangle]
                corner_values = [values[lookup[slot]] for slot in triangle]
                xs, ys = [c[0] for c in corners], [c[1] for c in corners]
                first_x, last_x = span(min(xs), max(xs), width)
                first_y, last_y = span(min(ys), max(ys), height)
                if first_x == last_x or first_y == last_y:
                    continue
                for py in range(first_y, last_y + 1):
                    for px in range(first_x, last_x + 1):
                        d01 = edge(float(px), float(py), corners[0], corners[1])
                        d12 = edge(float(px), float(py), corners[1], corners[2])
                        d20 = edge(float(px), float(py), corners[2], corners[0])
                        if not (min(d01, d12, d20) >= 0.0 or max(d01, d12, d20) <= 0.0):
                            continue
                        areas = [abs(d12), abs(d20), abs(d01)]
                        total = areas[0] + areas[1] + areas[2]
                        if total == 0.0:
                            continue
                        inverse = 1.0 / total
                        value = (corner_values[0] * (areas[0] * inverse)
                                 + corner_values[1] * (areas[1] * inverse)
                                 + corner_values[2] * (areas[2] * inverse))
                        vertex = max(range(3), key=lambda k: (areas[k], k))
                        candidates[py][px].append(
                            (value, areas[vertex] * inverse, triangle[vertex]))
    image = np.full(shape, np.nan)
    counts = np.zeros(shape, dtype=np.int32)
    for py in range(height):
        for px in range(width):
            kept = candidates[py][px]
            if kept and raster_filter != "none":
                reference = kept[0]
                for candidate in kept[1:]:
                    if (candidate[0] < reference[0] if raster_filter == "min"
                            else candidate[0] > reference[0]):
                        reference = candidate
                kept = [c for c in kept if abs(c[2][0] - reference[2][0]) <= 1
                        and abs(c[2][1] - reference[2][1]) <= 1]
            counts[py, px] = len(kept)
            if len(kept) == 1:
                image[py, px] = kept[0][0]
            elif kept:
                sum_weight, sum_weighted = kept[0][1], kept[0][1] * kept[0][0]
                for value, weight, _ in kept[1:]:
                    sum_weight += weight
                    sum_weighted += weight * value
                if sum_weight != 0.0:
                    image[py, px] = sum_weighted / sum_weight
    return image, counts


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("raster_filter", ["min", "max", "none"])
def test_cells_agree_bit_for_bit_with_the_triangles_written_out(seed, raster_filter):
    # Jittered rasters, some positions on whole or half pixels (pixels on edges and
    # diagonals), a fold (candidates far apart in the raster), dropouts, parts outside.
    rng = np.random.default_rng(seed)
    rx, ry = np.meshgrid(np.arange(10), np.arange(8))
    raster = np.stack([rx.ravel(), ry.ravel()], axis=1)
    positions = raster * rng.uniform(1.6, 2.6) + rng.uniform(-2.0, 1.0, 2)
    positions += rng.normal(scale=0.3, size=positions.shape)
    snap = rng.random(len(raster)) < 0.3
    positions[snap] = np.round(positions[snap] * 2.0) / 2.0
    positions[raster[:, 0] >= 7, 0] -= rng.uniform(3.0, 6.0)
    values = rng.normal(size=len(raster)) + 0.1 * raster[:, 0]
    keep = rng.random(len(raster)) > 0.08
    positions, values, raster = positions[keep], values[keep], raster[keep]
    shape = (18, 22)
    image, counts = tmrp(positions, values, raster, shape, raster_filter, return_counts=True)
    expected, expected_counts = tmrp_by_hand(positions, values, raster, shape, raster_filter)
    np.testing.assert_array_equal(counts, expected_counts)
    np.testing.assert_array_equal(image, expected)


@pytest.mark.parametrize("raster_filter", ["min", "max"])
def test_a_full_candidate_log_is_enlarged_and_the_band_redone(raster_filter, monkeypatch):
    # A fold puts many candidates far apart in the raster into the same pixels: their
    # filtering needs the candidate log, here given no room at first.
    positions, values, raster_index = conformance_cloud()
    expected, expected_counts = tmrp(positions, values, raster_index, CONFORMANCE_SHAPE,
                                     raster_filter, return_counts=True)
    monkeypatch.setattr("transpec3d.raster._pixel_state.LOG_ENTRIES_PER_PIXEL", 0.0)
    monkeypatch.setattr("transpec3d.raster.tmrp._BAND_STATES", BandStatePool())
    image, counts = tmrp(positions, values, raster_index, CONFORMANCE_SHAPE, raster_filter,
                         return_counts=True)
    np.testing.assert_array_equal(counts, expected_counts)
    np.testing.assert_array_equal(image, expected)


def test_raster_indices_beyond_int32_are_taken_relative_to_their_minimum():
    positions, values, raster_index = conformance_cloud()
    expected = tmrp(positions, values, raster_index, CONFORMANCE_SHAPE, "max")
    far = raster_index.astype(np.int64) + np.array([3 << 40, -(5 << 33)])
    np.testing.assert_array_equal(tmrp(positions, values, far, CONFORMANCE_SHAPE, "max"),
                                  expected)
