"""TMRP's variance output: ``Σ cᵢ² σᵢ²`` over the candidates the value projection kept."""

import numpy as np
import pytest

from transpec3d.errors import TranspecError
from transpec3d.raster._pixel_state import BandStatePool
from transpec3d.raster.tmrp import tmrp


def _folded_cloud(seed=3):
    """An 8 × 6 raster folded back over itself at rx = 4 (the back layer nearer: larger
    values), with random values, so that the max filter has conflicts to resolve."""
    rng = np.random.default_rng(seed)
    rx, ry = (v.ravel() for v in np.meshgrid(np.arange(8), np.arange(6)))
    x = np.where(rx < 4, 3.0 * rx, 3.0 * (7 - rx) + 1.3) + rng.uniform(-0.3, 0.3, rx.size)
    y = 3.0 * ry + rng.uniform(-0.3, 0.3, rx.size)
    values = np.where(rx < 4, 10.0, 20.0) + rng.uniform(0.0, 2.0, rx.size)
    sigmas = rng.uniform(0.5, 2.0, rx.size)
    return np.column_stack([x, y]), values, np.column_stack([rx, ry]), sigmas


def _coefficients(positions, values, index, shape, raster_filter):
    """Each pixel's weight of each point, by finite differences (H, W, N)."""
    base = tmrp(positions, values, index, shape, raster_filter)
    step = 1e-6
    columns = []
    for point in range(len(values)):
        moved = values.copy()
        moved[point] += step
        columns.append((tmrp(positions, moved, index, shape, raster_filter) - base) / step)
    return base, np.stack(columns, axis=-1)


def test_a_triangle_at_a_known_barycentre_has_the_squared_weights_variance(tmrp_kernels):
    positions = np.array([[0.0, 0.0], [8.0, 0.0], [0.0, 8.0]])
    sigmas = np.array([0.1, 0.2, 0.4])
    image, variance = tmrp(positions, [1.0, 2.0, 3.0], [[0, 0], [1, 0], [0, 1]], (9, 9),
                           "max", point_variances=sigmas**2)
    # pixel (x, y) = (2, 4): weights (1 - 2/8 - 4/8, 2/8, 4/8)
    weights = np.array([0.25, 0.25, 0.5])
    assert image[4, 2] == pytest.approx(weights @ [1.0, 2.0, 3.0], abs=1e-12)
    assert variance[4, 2] == pytest.approx(np.sum(weights**2 * sigmas**2), abs=1e-12)


@pytest.mark.parametrize("raster_filter", ["max", "min", "none"])
def test_variance_is_exact_within_a_cell_and_bounded_across_cells(tmrp_kernels, raster_filter):
    positions, values, index, sigmas = _folded_cloud()
    shape = (18, 14)
    image, variance = tmrp(positions, values, index, shape, raster_filter,
                           point_variances=sigmas**2)
    base, coefficients = _coefficients(positions, values, index, shape, raster_filter)
    np.testing.assert_array_equal(image, base)
    assert np.array_equal(np.isnan(variance), np.isnan(image))
    valid = np.isfinite(image)
    exact = np.sum(coefficients**2 * sigmas**2, axis=-1)
    # pixels whose points lie in one raster cell: exact
    used = np.abs(coefficients) > 1e-6
    one_cell = np.zeros(shape, dtype=bool)
    for row, column in zip(*np.nonzero(valid)):
        corners = index[used[row, column]]
        one_cell[row, column] = (np.ptp(corners, axis=0) <= 1).all()
    assert one_cell.sum() > 20 and (valid & ~one_cell).sum() > 5
    np.testing.assert_allclose(variance[one_cell], exact[one_cell], rtol=1e-6, atol=1e-9)
    several = valid & ~one_cell
    assert np.all(variance[several] >= exact[several] * (1 - 1e-6))
    assert np.all(variance[several] <= 2 * exact[several] * (1 + 1e-6))


def test_extra_values_are_averaged_over_the_same_candidates(tmrp_kernels):
    positions, values, index, sigmas = _folded_cloud()
    image, extra = tmrp(positions, values, index, (18, 14), "max",
                        extra_values=[values, -values, 2 * sigmas])
    np.testing.assert_array_equal(extra[0], image)
    # with their own filter the negated values would keep the far layer: not here
    np.testing.assert_allclose(extra[1], -image, rtol=1e-12)
    _, coefficients = _coefficients(positions, values, index, (18, 14), "max")
    np.testing.assert_allclose(extra[2], coefficients @ (2 * sigmas), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("log_room", [True, False])
@pytest.mark.parametrize("raster_filter", ["max", "min", "none"])
def test_channels_are_projected_as_their_own_values_would_be(tmrp_kernels, raster_filter,
                                                               log_room, monkeypatch):
    # The values themselves as a channel give the image bit for bit, and the image is the
    # plain call's (the kernel compiled without the channels' code); without a filter,
    # where the candidates do not depend on the values, every channel is its own
    # projection. Also when the candidate log starts without room (the band is redone).
    positions, values, index, sigmas = _folded_cloud()
    if not log_room:
        monkeypatch.setattr("transpec3d.raster._pixel_state.LOG_ENTRIES_PER_PIXEL", 0.0)
        monkeypatch.setattr("transpec3d.raster.tmrp._BAND_STATES", BandStatePool())
    channels = [values, 3.0 * sigmas - values]
    image, counts, extra, variance = tmrp(positions, values, index, (18, 14), raster_filter,
                                          return_counts=True, extra_values=channels,
                                          point_variances=sigmas**2)
    assert (counts > 2).sum() > 20  # pixels of several cells, off the lazy pairs
    np.testing.assert_array_equal(extra[0], image)
    np.testing.assert_array_equal(image, tmrp(positions, values, index, (18, 14),
                                              raster_filter))
    assert np.array_equal(np.isnan(variance), np.isnan(image))
    if raster_filter == "none":
        np.testing.assert_array_equal(
            extra[1], tmrp(positions, channels[1], index, (18, 14), raster_filter))


def test_negative_or_non_finite_variances_are_refused():
    positions, values, index, sigmas = _folded_cloud()
    with pytest.raises(TranspecError, match="variances must be >= 0"):
        tmrp(positions, values, index, (18, 14), "max", point_variances=-sigmas)
    with pytest.raises(TranspecError):
        tmrp(positions, values, index, (18, 14), "max",
             point_variances=np.full(len(values), np.nan))
