import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from transpec3d.errors import TranspecError
from transpec3d.geometry.transform import (
    apply_transform, check_rigid, invert_transform, make_transform, rotation_about_axis,
    rotation_about_line, rotation_angle, skew, transform_difference,
)

unit_vectors = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))
angles = st.floats(-np.pi, np.pi)
points = st.tuples(*[st.floats(-500, 500)] * 3).map(np.array)


def test_rotation_about_z_by_quarter_turn_is_the_textbook_matrix():
    expected = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(rotation_about_axis([0, 0, 2], np.pi / 2), expected, atol=1e-15)


def test_skew_is_the_cross_product():
    a, b = np.array([1.0, -2.0, 3.0]), np.array([0.5, 4.0, -1.0])
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b))


@settings(max_examples=60, deadline=None)
@given(unit_vectors, angles, points, points)
def test_rotation_about_line_keeps_the_line_fixed_and_distances(direction, angle, centre, p):
    motion = rotation_about_line(centre, direction, angle)
    on_line = centre + 37.0 * direction
    np.testing.assert_allclose(apply_transform(motion, on_line), on_line, atol=1e-9)
    distance_before = np.linalg.norm(np.cross(p - centre, direction))
    distance_after = np.linalg.norm(np.cross(apply_transform(motion, p) - centre, direction))
    assert distance_after == pytest.approx(distance_before, abs=1e-9)
    assert rotation_angle(motion[:3, :3]) == pytest.approx(abs(angle), abs=1e-7)


@settings(max_examples=60, deadline=None)
@given(unit_vectors, angles, points, points)
def test_inverse_and_composition(direction, angle, translation, p):
    T_a_to_b = make_transform(rotation_about_axis(direction, angle), translation)
    check_rigid(T_a_to_b)
    np.testing.assert_allclose(invert_transform(T_a_to_b) @ T_a_to_b, np.eye(4), atol=1e-12)
    p_b = apply_transform(T_a_to_b, p)
    np.testing.assert_allclose(apply_transform(invert_transform(T_a_to_b), p_b), p, atol=1e-9)
    shift, turn = transform_difference(T_a_to_b, T_a_to_b)
    assert shift == pytest.approx(0, abs=1e-9) and turn == pytest.approx(0, abs=1e-7)


def test_check_rigid_names_the_problem():
    reflection = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(TranspecError, match="reflection"):
        check_rigid(reflection, "T_x")
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    with pytest.raises(TranspecError, match="T_y: rotation is not orthonormal"):
        check_rigid(sheared, "T_y")
    with pytest.raises(TranspecError, match="4x4"):
        check_rigid(np.eye(3), "T_z")
