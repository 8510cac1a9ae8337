"""The built-in example cloud: a well-formed raster cloud where TMRP's filter matters."""

import numpy as np

from transpec3d.raster.example import example_cloud
from transpec3d.raster.tmrp import tmrp

RASTER = (70, 54)
IMAGE = (168, 130)


def test_example_cloud_is_a_valid_raster_cloud():
    cloud = example_cloud(raster=RASTER, image=IMAGE, seed=3)
    n = len(cloud.values)
    assert 0.98 * RASTER[0] * RASTER[1] < n < RASTER[0] * RASTER[1]  # a few dropouts
    assert cloud.positions.shape == (n, 2) and cloud.raster_index.shape == (n, 2)
    assert len(np.unique(cloud.raster_index, axis=0)) == n
    assert np.all(np.isfinite(cloud.positions)) and np.all(np.isfinite(cloud.values))
    inside = ((cloud.positions >= -0.5) & (cloud.positions < np.array(IMAGE) - 0.5)).all(axis=1)
    assert inside.mean() > 0.9
    assert set(cloud.properties()) == {"x", "y", "z", "raster_x", "raster_y"}


def test_example_cloud_is_reproducible_and_seeded():
    a = example_cloud(raster=RASTER, image=IMAGE, seed=1)
    b = example_cloud(raster=RASTER, image=IMAGE, seed=1)
    c = example_cloud(raster=RASTER, image=IMAGE, seed=2)
    np.testing.assert_array_equal(a.values, b.values)
    assert len(a.values) != len(c.values) or not np.array_equal(a.values, c.values)


def test_foreground_and_background_meet_in_the_target_image():
    cloud = example_cloud(raster=RASTER, image=IMAGE)
    shape = IMAGE[::-1]
    nearest = tmrp(cloud.positions, cloud.values, cloud.raster_index, shape, "max")
    farthest = tmrp(cloud.positions, cloud.values, cloud.raster_index, shape, "min")
    assert np.mean(~np.isnan(nearest)) > 0.8
    differ = np.abs(nearest - farthest) > 1.0
    assert 0 < differ.sum() < 0.2 * differ.size
    assert np.all(nearest[differ] > farthest[differ])  # larger disparity = nearer
