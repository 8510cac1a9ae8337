import numpy as np
import pytest

from transpec3d.errors import TranspecError
from transpec3d.geometry.transform import rotate_vectors
from transpec3d.rig.angle import prism_faces, rotary_angle_deg, signed_angle_about

import synthetic_rig as synthetic


def test_signed_angle_by_hand():
    z = np.array([0.0, 0.0, 1.0])
    assert np.rad2deg(signed_angle_about([1, 0, 0], [0, 1, 0], z)) == pytest.approx(90.0)
    assert np.rad2deg(signed_angle_about([1, 0, 0], [0, 1, 0], -z)) == pytest.approx(-90.0)
    # Components along the axis do not count.
    assert np.rad2deg(signed_angle_about([1, 0, 5], [1, 1, -3], z)) == pytest.approx(45.0)
    with pytest.raises(TranspecError, match="parallel"):
        signed_angle_about([0, 0, 1], [1, 0, 0], z)


def test_delta_alpha_from_two_prism_scans_with_a_static_background():
    rig = synthetic.TrueRig()
    rng = np.random.default_rng(3)
    before, after = rig.scan_prism(0.0, rng), rig.scan_prism(rig.delta_alpha_deg, rng)
    face_0, face_1 = prism_faces(before, after, fit_threshold=0.1)
    axis_gt = rotate_vectors(rig.T_wcs_to_gt, rig.axis_direction)
    delta = rotary_angle_deg(face_0.normal, face_1.normal, axis_gt)
    print(f"Δα = {delta:.5f}° (error {delta - rig.delta_alpha_deg:+.5f}°), face points "
          f"{face_0.inlier_count} / {face_1.inlier_count}")
    assert abs(delta - rig.delta_alpha_deg) <= 0.005
    assert face_0.normal[2] < 0 and face_1.normal[2] < 0  # towards sensor1
    with pytest.raises(TranspecError, match="static background"):
        prism_faces(before, before, fit_threshold=0.1)
