import numpy as np

from scipy.spatial import cKDTree

from transpec3d.errors import TranspecError
from transpec3d.geometry import segment
from transpec3d.geometry.segment import (
    connected_components,
    remove_planes,
    segment_spheres,
    typical_spacing,
)
from transpec3d.geometry.transform import apply_transform

import synthetic_rig as synthetic


def test_four_hemispheres_on_a_plate_before_a_background():
    rig = synthetic.TrueRig()
    points = rig.scan_wcs_specimen("gt", np.random.default_rng(4), count=40000)
    result = segment_spheres(points, 20.0, fit_threshold=0.1)
    assert len(result.spheres) == 4 and len(result.planes) == 2
    truth = apply_transform(rig.T_wcs_to_gt @ rig.T_spec_to_wcs, synthetic.NOMINAL_CENTRES)
    errors = [np.min(np.linalg.norm(truth - s.centre, axis=1)) for s in result.spheres]
    print("hemisphere centre errors (µm):", np.round(1000 * np.array(errors), 2))
    assert max(errors) < 0.005
    assert all(abs(s.radius - 20.0) < 0.005 for s in result.spheres)
    masks = np.array([s.inliers for s in result.spheres] + [p.inliers for p in result.planes])
    assert masks.sum(axis=0).max() == 1  # no point is given to two shapes


def _sphere_cap(centre, radius, rng, count=3000):
    """Points of the half of a sphere that faces the origin (mm)."""
    directions = rng.normal(size=(3 * count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    facing = directions[directions @ centre < 0][:count]
    return centre + radius * facing + rng.normal(0.0, 0.01, facing.shape)


def test_a_ransac_draw_that_misses_is_drawn_again(monkeypatch):
    # A bar scan of the simulator lost both its spheres when one RANSAC draw (about 1 % of
    # them on small caps) found none: the search must draw again, not give the component up
    rng = np.random.default_rng(5)
    centres = np.array([[-50.0, 0.0, 600.0], [50.0, 0.0, 600.0]])
    points = np.vstack([_sphere_cap(centre, 7.5, rng) for centre in centres])
    real_fit, draws = segment.fit_sphere, []

    def first_draw_misses(*args, **kwargs):
        draws.append(kwargs["seed"])
        if len(draws) == 1:
            raise TranspecError("fit failed: RANSAC found no consistent set of points")
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(segment, "fit_sphere", first_draw_misses)
    found = segment_spheres(points, 7.5, fit_threshold=0.05).spheres
    assert len(found) == 2
    errors = [np.min(np.linalg.norm(centres - sphere.centre, axis=1)) for sphere in found]
    assert max(errors) < 0.01
    assert draws[1] != draws[0]  # the second draw has its own seed


def test_components_and_planes_by_hand():
    rng = np.random.default_rng(1)
    blob_a = rng.normal(0.0, 1.0, (300, 3))
    blob_b = rng.normal(0.0, 1.0, (200, 3)) + [50.0, 0.0, 0.0]
    labels = connected_components(np.vstack([blob_b, blob_a]), link_distance=5.0)
    assert (labels[:200] == 1).all() and (labels[200:] == 0).all()
    grid = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1).reshape(-1, 2)
    plane = np.column_stack([grid, np.full(len(grid), 7.0)])
    planes, remaining = remove_planes(np.vstack([plane, blob_a + 20.0]), 0.1)
    assert len(planes) == 1 and planes[0].inlier_count >= 1600
    assert remaining[1600:].sum() >= 295 and not remaining[:1600].any()


def test_a_cylinder_strip_is_not_a_plane():
    # Half a rod of radius 3 mm seen from above: a 0.45 mm band along its top holds about a
    # third of the points, but they fill the band instead of lying on a plane.
    angle, length = np.meshgrid(np.linspace(0.0, np.pi, 60), np.linspace(0.0, 80.0, 200))
    rod = np.column_stack([length.ravel(), 3 * np.cos(angle.ravel()), 3 * np.sin(angle.ravel())])
    planes, remaining = remove_planes(rod, 0.45)
    assert planes == [] and remaining.all()


def _median_nearest(points):
    return float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))


def test_typical_spacing_is_the_median_nearest_neighbour_distance():
    rng = np.random.default_rng(3)
    grid = np.stack(np.meshgrid(np.arange(100.0), np.arange(60.0), [0.0]), -1).reshape(-1, 3)
    noisy = grid + rng.normal(0.0, 0.05, grid.shape)
    assert typical_spacing(noisy) == _median_nearest(noisy)
    # every fourth point (the sample that bounds the search) has a partner 0.01 mm away; the
    # other half of the points are a grid 1 mm apart, beyond the bound: searched in full
    close = rng.uniform(0.0, 500.0, (1000, 3))
    pairs = np.stack([close, close + [0.01, 0.0, 0.0]], axis=1)
    spread = grid[:2000].reshape(1000, 2, 3) + [1000.0, 0.0, 0.0]
    points = np.concatenate([pairs, spread], axis=1).reshape(-1, 3)
    assert typical_spacing(points) == _median_nearest(points) > 0.01
