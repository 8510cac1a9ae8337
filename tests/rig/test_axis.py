import numpy as np
import pytest

from transpec3d.errors import TranspecError
from transpec3d.geometry.transform import apply_transform, rotate_vectors
from transpec3d.rig.axis import ball_fit, turning_axis

import synthetic_rig as synthetic


def _line_distance(point, direction, other_point):
    offset = other_point - point
    return np.linalg.norm(offset - (offset @ direction) * direction)


def test_axis_from_18_noisy_ball_scans():
    rig = synthetic.TrueRig()
    rng = np.random.default_rng(7)
    balls = [ball_fit(rig.scan_ball(angle, rng), 30.0, fit_threshold=0.1, seed=i)
             for i, angle in enumerate(range(0, 360, 20))]
    axis = turning_axis(np.array([b.centre for b in balls]))
    true_point = apply_transform(rig.T_wcs_to_gt, rig.axis_point)
    true_direction = rotate_vectors(rig.T_wcs_to_gt, rig.axis_direction)
    error_deg = np.rad2deg(np.arccos(min(1.0, axis.direction @ true_direction)))
    # Distance between the lines over the height of the measuring volume (±64 mm about
    # the ball's plane) and at its depth limits along the axis.
    heights = np.linspace(-64.0, 64.0, 9)
    distances_um = [1000 * _line_distance(axis.point, axis.direction,
                                          true_point + (h + 20.0) * true_direction)
                    for h in heights]
    print(f"axis direction error {error_deg:.5f}°, max line distance "
          f"{max(distances_um):.2f} µm, circle RMS {1000 * axis.circle.rms:.2f} µm")
    assert error_deg <= 0.005
    assert max(distances_um) <= 5.0
    offset = rig.ball_centre_wcs(0.0) - rig.axis_point
    true_radius = np.linalg.norm(offset - (offset @ rig.axis_direction) * rig.axis_direction)
    assert axis.circle.radius == pytest.approx(true_radius, abs=0.005)
    reversed_axis = turning_axis(np.array([b.centre for b in balls[::-1]]))
    np.testing.assert_allclose(reversed_axis.direction, -axis.direction, atol=1e-12)


def test_sign_follows_the_right_hand_rule_by_hand():
    angles = np.deg2rad([0.0, 20.0, 40.0, 60.0])
    centres = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(4)]) * 40 + [1, 2, 3]
    axis = turning_axis(centres)
    np.testing.assert_allclose(axis.direction, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(axis.point, [1.0, 2.0, 3.0], atol=1e-9)
    with pytest.raises(TranspecError, match="at least 3"):
        turning_axis(centres[:2])


def test_no_ball_of_that_size():
    points = synthetic.cap_scan([0.0, 0.0, 500.0], 15.0, 2000, np.random.default_rng(0))
    with pytest.raises(TranspecError, match="no ball of diameter 50"):
        ball_fit(points, 50.0, fit_threshold=0.1)
