import numpy as np
import pytest

from transpec3d.geometry.transform import (
    apply_transform, invert_transform, make_transform, rotation_about_axis,
)
from transpec3d.rig.chain import gt_to_sensor2, table_motion, wcs_in_sensor2


def test_table_motion_turns_a_point_about_a_vertical_axis():
    # Axis through (10, 0, 0) along +z: the point (20, 0, 5) turned by 90° goes to (10, 10, 5).
    motion = table_motion([10.0, 0.0, 0.0], [0.0, 0.0, 1.0], 90.0)
    np.testing.assert_allclose(apply_transform(motion, [20.0, 0.0, 5.0]), [10.0, 10.0, 5.0],
                               atol=1e-12)


def test_axis_cancels_at_the_specimen_angle_and_matters_elsewhere():
    rng = np.random.default_rng(3)
    T_wcs_to_gt = make_transform(rotation_about_axis([1, 2, 3], 0.4), [5.0, -20.0, 600.0])
    T_spec_to_s = make_transform(rotation_about_axis([0, 1, 0.2], -0.3), [30.0, 4.0, 700.0])
    axis_point, axis_direction = np.array([1.0, 2.0, 50.0]), np.array([0.0, 1.0, 0.0])
    specimen_angle = 31.4
    T_wcs_to_s = wcs_in_sensor2(T_spec_to_s, axis_point, axis_direction, specimen_angle)
    p_gt = rng.normal(size=(10, 3)) * 40
    # At α_S the chain is the specimen pose composed with the sensor1 view of the wcs,
    # whatever the axis: T_spec_to_s · T_gt_to_wcs.
    expected = T_spec_to_s @ invert_transform(T_wcs_to_gt)
    for shifted_point in (axis_point, axis_point + [7.0, 0.0, -3.0]):
        T_wcs_to_s_shifted = wcs_in_sensor2(T_spec_to_s, shifted_point, axis_direction,
                                            specimen_angle)
        chain = gt_to_sensor2(T_wcs_to_gt, T_wcs_to_s_shifted, shifted_point, axis_direction,
                              specimen_angle)
        np.testing.assert_allclose(chain, expected, atol=1e-9)
    # At another angle a shifted axis moves the points.
    a = gt_to_sensor2(T_wcs_to_gt, T_wcs_to_s, axis_point, axis_direction, 0.0)
    shifted = axis_point + [7.0, 0.0, -3.0]
    b = gt_to_sensor2(T_wcs_to_gt, wcs_in_sensor2(T_spec_to_s, shifted, axis_direction,
                                                  specimen_angle),
                      shifted, axis_direction, 0.0)
    assert np.max(np.abs(apply_transform(a, p_gt) - apply_transform(b, p_gt))) > 1.0


def test_chain_angle_is_a_turn_about_the_axis_seen_from_sensor2():
    T_wcs_to_gt = make_transform(np.eye(3), [0.0, 0.0, 500.0])
    T_wcs_to_s = make_transform(rotation_about_axis([0, 1, 0], 0.5), [0.0, 0.0, 600.0])
    axis_point, axis_direction = np.zeros(3), np.array([0.0, 0.0, 1.0])
    p_gt = np.array([[10.0, 0.0, 500.0]])
    p_0 = apply_transform(gt_to_sensor2(T_wcs_to_gt, T_wcs_to_s, axis_point, axis_direction, 0), p_gt)
    p_90 = apply_transform(gt_to_sensor2(T_wcs_to_gt, T_wcs_to_s, axis_point, axis_direction, 90),
                           p_gt)
    p_wcs_90 = apply_transform(invert_transform(T_wcs_to_s), p_90)
    np.testing.assert_allclose(p_wcs_90, [[0.0, 10.0, 0.0]], atol=1e-12)
    assert np.linalg.norm(p_0 - p_90) == pytest.approx(10 * np.sqrt(2))
