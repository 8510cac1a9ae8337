"""Ray casting against analytic primitives, checked against hand-computed hits."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from transpec3d.geometry.transform import make_transform, rotation_about_axis
from transpec3d.rig.model import TurningAxis
from transpec3d.sim import scene as S
from transpec3d.sim.trace import camera_rays, cast_rays, pack_objects, pack_scene

GLASS = S.Material("glass", "transparent")
PAPER = S.Material("paper", "diffuse")
FOIL = S.Material("foil", "thin_film")


def cast_one(primitives, origin, direction, *, t_min=0.0, pose=None, material=GLASS):
    obj = S.SceneObject("obj_000", "test", material, tuple(primitives))
    if pose is not None:
        obj = obj.placed(pose)
    packed = pack_objects([obj], None, np.eye(4))
    hits = cast_rays(packed, np.array([origin], float), np.array([direction], float),
                     t_min=t_min)
    return hits.t[0], hits.normals[0], hits.primitive[0]


def test_sphere_from_outside_and_inside():
    t, n, i = cast_one([S.sphere(10.0)], (0, 0, -50), (0, 0, 1))
    assert t == pytest.approx(40.0) and np.allclose(n, [0, 0, -1]) and i == 0
    t, n, _ = cast_one([S.sphere(10.0)], (0, 0, 0), (0, 0, 1))
    assert t == pytest.approx(10.0) and np.allclose(n, [0, 0, 1])  # exiting: d·n > 0
    t, n, _ = cast_one([S.sphere(10.0, inward=True)], (0, 0, -50), (0, 0, 1))
    assert np.allclose(n, [0, 0, 1])


def test_sphere_oblique_hit():
    # x=3, y=4 on a sphere of radius 13 lies at z = ±12
    t, n, _ = cast_one([S.sphere(13.0, (1, 1, 1))], (4, 5, -99), (0, 0, 2))
    assert t == pytest.approx(88.0) and np.allclose(n, np.array([3, 4, -12]) / 13)


def test_hemisphere_cap_ignores_the_cut_half():
    t, n, _ = cast_one([S.sphere(10.0, z_min=0.0)], (0, 0, -50), (0, 0, 1))
    assert t == pytest.approx(60.0) and np.allclose(n, [0, 0, 1])
    t, _, i = cast_one([S.sphere(10.0, z_min=0.0)], (0, -50, -1), (0, 1, 0))
    assert i == -1 and np.isinf(t)


def test_box_entry_and_exit_faces():
    b = S.box((10, 20, 30), (0, 0, 0))
    t, n, _ = cast_one([b], (-50, 1, 2), (1, 0, 0))
    assert t == pytest.approx(45.0) and np.allclose(n, [-1, 0, 0])
    t, n, _ = cast_one([b], (0, 1, 2), (1, 0, 0))
    assert t == pytest.approx(5.0) and np.allclose(n, [1, 0, 0])
    t, n, _ = cast_one([b], (1, 2, 100), (0, 0, -1))
    assert t == pytest.approx(85.0) and np.allclose(n, [0, 0, 1])
    assert cast_one([b], (-50, 11, 2), (1, 0, 0))[2] == -1


def test_cylinder_wall_outward_and_inward():
    wall = S.cylinder_wall(10.0, 20.0)
    t, n, _ = cast_one([wall], (-50, 0, 5), (1, 0, 0))
    assert t == pytest.approx(40.0) and np.allclose(n, [-1, 0, 0])
    t, n, _ = cast_one([wall], (-50, 0, 5), (1, 0, 0), t_min=40.0 + 1e-6)
    assert t == pytest.approx(60.0) and np.allclose(n, [1, 0, 0])
    assert cast_one([wall], (-50, 0, 21), (1, 0, 0))[2] == -1
    inner = S.cylinder_wall(10.0, 20.0, inward=True)
    assert np.allclose(cast_one([inner], (-50, 0, 5), (1, 0, 0))[1], [1, 0, 0])


def test_cone_frustum_hit_and_normal():
    # radius 10 at z=0 to 5 at z=10: at z=5 the radius is 7.5, outward normal ∝ (-2, 0, 1)
    t, n, _ = cast_one([S.cone_wall(10.0, 5.0, 10.0)], (-50, 0, 5), (1, 0, 0))
    assert t == pytest.approx(42.5) and np.allclose(n, np.array([-2, 0, 1]) / np.sqrt(5))
    # a vertical ray at rho = 6 meets the wall where the radius is 6 (z = 8)
    t, n, _ = cast_one([S.cone_wall(10.0, 5.0, 10.0)], (6, 0, 50), (0, 0, -1))
    assert t == pytest.approx(42.0) and np.allclose(n, np.array([2, 0, 1]) / np.sqrt(5))


def test_annulus_and_bounded_plane():
    ring = S.disc(10.0, r_inner=5.0, centre=(0, 0, 3), down=True)
    t, n, _ = cast_one([ring], (7, 0, 50), (0, 0, -1))
    assert t == pytest.approx(47.0) and np.allclose(n, [0, 0, -1])
    assert cast_one([ring], (3, 0, 50), (0, 0, -1))[2] == -1
    assert cast_one([ring], (11, 0, 50), (0, 0, -1))[2] == -1
    patch = S.plane(half_size=(4.0, 2.0))
    assert cast_one([patch], (3.9, 1.9, 5), (0, 0, -1))[0] == pytest.approx(5.0)
    assert cast_one([patch], (3.9, 2.1, 5), (0, 0, -1))[2] == -1


def test_nearest_primitive_wins_and_pose_moves_normals():
    rotation = rotation_about_axis([0, 1, 0], np.pi / 2)  # object z axis -> world +x
    pose = make_transform(rotation, [100.0, 0.0, 0.0])
    prims = [S.disc(5.0, centre=(0, 0, 20)), S.disc(5.0, centre=(0, 0, 10))]
    t, n, i = cast_one(prims, (200, 0, 0), (-1, 0, 0), pose=pose)
    assert t == pytest.approx(80.0) and i == 0 and np.allclose(n, [1, 0, 0])


def test_pack_scene_turns_objects_but_not_the_background():
    rig = type("R", (), {"axis": TurningAxis(np.zeros(3), np.array([0.0, 0.0, 1.0]))})()
    ball = S.SceneObject("obj_000", "ball", GLASS, (S.sphere(5.0),)).placed(
        make_transform(np.eye(3), [50.0, 0.0, 0.0]))
    back = S.SceneObject("background", "wall", PAPER, (S.plane_through([0, -200, 0], [0, 1, 0]),))
    scene = S.Scene("scene_000", [ball], back, 90.0)
    packed = pack_scene(scene, 90.0, rig)
    origins = np.array([[0.0, 100.0, 0.0], [50.0, 100.0, 0.0]])
    hits = cast_rays(packed, origins, np.array([[0.0, -1.0, 0.0]] * 2))
    assert hits.t[0] == pytest.approx(45.0) and hits.instance[0] == 1 and hits.code[0] == 2
    assert hits.t[1] == pytest.approx(300.0) and hits.instance[1] == 0 and hits.code[1] == 1
    assert np.allclose(hits.points[1], [50, -200, 0])


def test_skip_codes_let_rays_pass_thin_film():
    film = S.SceneObject("obj_001", "film", FOIL, (S.disc(10.0, centre=(0, 0, 10)),))
    base = S.SceneObject("obj_002", "base", PAPER, (S.disc(10.0),))
    packed = pack_objects([film, base], None, np.eye(4))
    ray = (np.array([[0.0, 0.0, 50.0]]), np.array([[0.0, 0.0, -1.0]]))
    assert cast_rays(packed, *ray).instance[0] == 1
    passed = cast_rays(packed, *ray, opaque_skip_codes=(6,))
    assert passed.instance[0] == 2 and passed.t[0] == pytest.approx(50.0)
    missed = cast_rays(packed, np.array([[50.0, 0, 50]]), ray[1])
    assert missed.primitive[0] == -1 and np.isnan(missed.points[0]).all()
    assert missed.instance[0] == -1 and missed.code[0] == 0


@settings(max_examples=40, deadline=None)
@given(st.floats(-8, 8), st.floats(-8, 8), st.floats(0.05, np.pi - 0.05),
       st.floats(0, 2 * np.pi))
def test_random_rays_on_box_land_on_its_surface_first(y, z, polar, azimuth):
    half = np.array([6.0, 9.0, 12.0])
    target = np.array([0.0, y, z])
    direction = np.array([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                          np.cos(polar)])
    origin = target - 60.0 * direction
    t, n, i = cast_one([S.box(2 * half)], origin, direction)
    point = origin + t * direction
    assert i == 0
    assert np.max(np.abs(point) / half) == pytest.approx(1.0)
    assert np.dot(n, direction) < 0 and np.isclose(np.abs(n).sum(), 1.0)
    earlier = origin + np.linspace(0, t * (1 - 1e-9), 50)[:, None] * direction
    assert np.all(np.max(np.abs(earlier) / half, axis=1) >= 1.0 - 1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_random_rays_on_sphere_hit_the_surface(a, b, c):
    centre = np.array([3.0, -2.0, 1.0])
    direction = np.array([a, b, c + 2.5])
    origin = centre - 40.0 * direction / np.linalg.norm(direction) + [1.0, 2.0, 0.0]
    t, n, i = cast_one([S.sphere(9.0, centre)], origin, direction)
    point = origin + t * direction / np.linalg.norm(direction)
    assert i == 0 and np.linalg.norm(point - centre) == pytest.approx(9.0)
    assert np.allclose(n, (point - centre) / 9.0)


def test_rectified_camera_rays_reproject_to_their_pixels():
    K = np.array([[800.0, 0, 320.0], [0, 800.0, 240.0], [0, 0, 1]])
    T_rect_to_cam = make_transform(rotation_about_axis([0, 1, 0], 0.1).T, np.zeros(3))
    T_cam_to_wcs = make_transform(rotation_about_axis([1, 0, 0], 0.2), [10.0, 20.0, 30.0])
    pose = T_cam_to_wcs @ T_rect_to_cam  # the rectified camera's pose
    origins, directions = camera_rays(K, None, (64, 48), pose)
    assert origins.shape == (64 * 48, 3) and np.allclose(origins, [10, 20, 30])
    in_rect = directions @ pose[:3, :3]  # world -> rectified camera
    pixels = in_rect @ K.T
    pixels = pixels[:, :2] / pixels[:, 2:]
    ys, xs = np.divmod(np.arange(64 * 48), 64)
    assert np.allclose(pixels, np.column_stack([xs, ys]), atol=1e-9)


def test_raw_camera_rays_reproject_through_the_distortion():
    K = np.array([[900.0, 0, 40.0], [0, 900.0, 30.0], [0, 0, 1]])
    D = np.array([-0.08, 0.05, 0.001, -0.0005, 0.0])
    _, directions = camera_rays(K, D, (80, 60), np.eye(4))
    projected, _ = cv2.projectPoints(directions, np.zeros(3), np.zeros(3), K, D)
    ys, xs = np.divmod(np.arange(80 * 60), 80)
    assert np.allclose(projected.reshape(-1, 2), np.column_stack([xs, ys]), atol=1e-6)


@pytest.mark.parametrize("count", [0, 1, 2, 3, 10, 1958, 4096])
def test_spread_stride_visits_every_block_once_and_shares_each_part(count):
    from transpec3d.sim._trace_kernel import spread_stride

    order = (np.arange(count) * spread_stride(count)) % count
    assert np.array_equal(np.sort(order), np.arange(count))
    if count >= 1000:  # a thread's run of j (here the first half) covers each tenth alike
        tenths = np.bincount(order[:count // 2] * 10 // count, minlength=10)
        assert tenths.min() >= 0.9 * count / 20 and tenths.max() <= 1.1 * count / 20
