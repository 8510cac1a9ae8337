import numpy as np

from transpec3d.geometry.segment import connected_components, remove_planes, segment_spheres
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
