"""Sensor2's rendered images: shading against hand-computed radiance, the sensor model, and
the acceptance that a classical matcher works on diffuse surfaces and fails on glass."""

import math

import cv2
import numpy as np
import pytest

from transpec3d.dataset.materials import CODE_OF_KIND
from transpec3d.geometry.transform import make_transform, rotation_about_axis
from transpec3d.sim import scene as S
from transpec3d.sim._render_kernel import (BACKGROUND_DIFFUSE, ENVIRONMENT_RADIANCE,
                                          LOW_TEXTURE_CONTRAST, METAL_DIFFUSE, TEXTURE_CONTRAST,
                                          TRANSLUCENT_PASS, TRANSLUCENT_SCATTER,
                                          shininess_from_roughness)
from transpec3d.sim.config import build_true_rig, default_sim_config
from transpec3d.sim.generator import single_kind_scene
from transpec3d.sim.lighting import blinn_phong, fresnel_dielectric
from transpec3d.sim.render import (EXPOSURE_DN, emitter_positions, expose, raw_camera_directions,
                                   render_camera3, render_radiance_images, render_stereo_raw)
from transpec3d.sim.texture import solid_texture
from transpec3d.sim.trace import camera_rays, cast_rays, pack_objects, pack_scene
from transpec3d.sim.truth import scene_truth
from transpec3d.stereo.matching import compute_disparity
from transpec3d.stereo.rectify import rectify_pair

PAPER = S.Material("paper", "diffuse", albedo=0.7, texture_seed=4, texture_scale_mm=3.0)
SIZE = (40, 30)
K_SMALL = np.array([[60.0, 0.0, 19.5], [0.0, 60.0, 14.5], [0.0, 0.0, 1.0]])
AMBIENT = 0.2


@pytest.fixture(scope="module")
def config():
    return default_sim_config()


@pytest.fixture(scope="module")
def rig(config):
    return build_true_rig(config, 0.5)


def wall(z=300.0):
    """Diffuse plane z = `z` facing a camera at the origin looking along +z."""
    pose = make_transform(np.eye(3), np.array([0.0, 0.0, z]))
    return S.SceneObject("wall", "wall", PAPER, (S.plane(pose, flip=True),))


def expected_diffuse(packed, points, distances, normals, emitter, power, material=PAPER,
                     contrast=TEXTURE_CONTRAST):
    """Hand-shaded radiance of unshadowed diffuse points (textured albedo, Lambert, ambient)."""
    prim = cast_rays(packed, points - 0.01 * normals, normals).primitive  # the surface itself
    local = np.einsum("nij,nj->ni", packed.to_object[prim][:, :3, :3], points) \
        + packed.to_object[prim][:, :3, 3]
    texture = np.array([solid_texture(*p, material.texture_seed, material.texture_scale_mm,
                                      d / K_SMALL[0, 0]) for p, d in zip(local, distances)])
    albedo = material.albedo * (1 - contrast + 2 * contrast * texture)
    to_light = emitter - points
    r = np.linalg.norm(to_light, axis=1)
    cos = np.maximum(0.0, np.sum(normals * to_light, axis=1) / r)
    return albedo * (AMBIENT + power * cos / r**2)


def render_small(packed, emitter, power, T_cam_to_wcs=np.eye(4)):
    return render_radiance_images(packed, K_SMALL, None, SIZE, T_cam_to_wcs,
                                  np.array([emitter], float), np.array([power]), AMBIENT)[0]


def test_lambertian_shading_matches_hand_computation():
    packed = pack_objects([], wall(), np.eye(4))
    emitter, power = np.array([80.0, -50.0, 20.0]), 9.0e4
    image = render_small(packed, emitter, power)
    origins, directions = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    hits = cast_rays(packed, origins, directions)
    expected = expected_diffuse(packed, hits.points, hits.t, hits.normals, emitter, power)
    np.testing.assert_allclose(image.ravel(), expected, rtol=1e-5)


@pytest.mark.parametrize("kind", ["diffuse", "transparent"])
def test_shadows_of_an_opaque_and_of_a_glass_plate(kind):
    """A plate between a lamp and the wall, outside the camera's view: the opaque plate
    leaves only ambient light, the glass one passes (1 - R)² at its two faces."""
    lamp, power = np.array([300.0, 0.0, 0.0]), 9.0e4
    normal = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2.0)     # facing the lamp's light
    plate_pose = make_transform(rotation_about_axis(np.array([0.0, 1.0, 0.0]), np.deg2rad(-45)),
                                np.array([150.0, 0.0, 150.0]))
    material = PAPER if kind == "diffuse" else S.Material("glass", "transparent",
                                                          refractive_index=1.5)
    plate = S.SceneObject("plate", "plate", material,
                          (S.box((60.0, 60.0, 2.0)).moved(plate_pose),))
    packed = pack_objects([plate], wall(), np.eye(4))
    image = render_small(packed, lamp, power)
    origins, directions = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    hits = cast_rays(packed, origins, directions)
    assert np.all(hits.instance == 0)                       # the camera sees only the wall
    to_lamp = lamp - hits.points
    entry = cast_rays(packed, hits.points, to_lamp, t_min=1e-3)
    blocked = entry.instance == 1
    assert 0.1 < blocked.mean() < 0.9
    # leave out the light rays that cross the plate's 2 mm rim
    exit_ = cast_rays(packed, np.where(blocked[:, None], entry.points, hits.points), to_lamp,
                      t_min=1e-3)
    through_faces = (np.abs(entry.normals @ normal) > 0.999) & (np.abs(exit_.normals @ normal)
                                                                > 0.999)
    clean = ~blocked | through_faces
    assert clean.mean() > 0.95
    lit = expected_diffuse(packed, hits.points, hits.t, hits.normals, lamp, power)
    unlit = expected_diffuse(packed, hits.points, hits.t, hits.normals, lamp, 0.0)
    if kind == "diffuse":
        transmitted = np.zeros(len(lit))
    else:
        cos = np.abs(to_lamp @ normal) / np.linalg.norm(to_lamp, axis=1)
        transmitted = (1 - np.array([fresnel_dielectric(c, 1.0, 1.5) for c in cos])) ** 2
    expected = np.where(blocked, unlit + transmitted * (lit - unlit), lit)
    np.testing.assert_allclose(image.ravel()[clean], expected[clean], rtol=1e-5)


@pytest.mark.parametrize("kind", ["transparent", "translucent"])
def test_plate_in_front_of_the_wall(kind):
    """A 2 mm plate (faces z = 99, 101) before the wall, ambient light only: the wall is seen
    shifted by the plate's refraction at (1-R)² (glass; the translucent plate passes a
    further TRANSLUCENT_PASS and scatters TRANSLUCENT_SCATTER of the entering light back
    with little texture), and the reflected branches see the environment."""
    n = 1.5
    material = S.Material("plate", kind, refractive_index=n, albedo=0.8, texture_seed=9)
    plate = S.SceneObject("plate", "plate", material,
                          (S.box((400.0, 400.0, 2.0), (0.0, 0.0, 100.0)),))
    packed = pack_objects([plate], wall(), np.eye(4))
    emitter, power = np.array([0.0, 0.0, -1.0]), 0.0
    image = render_small(packed, emitter, power)
    origins, d = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    cos_out = d[:, 2]
    sin_in = np.sqrt(1 - cos_out**2) / n
    cos_in = np.sqrt(1 - sin_in**2)
    lateral = np.hypot(d[:, 0], d[:, 1])
    # inside the plate the ray runs at the refracted angle: it exits 2·tanθt off sideways
    # instead of 2·tanθ; afterwards it is parallel to d again
    shift = 2.0 * (sin_in / cos_in - lateral / cos_out)
    direction_xy = d[:, :2] / np.maximum(lateral, 1e-12)[:, None]
    points = origins + (300.0 / cos_out)[:, None] * d
    points[:, :2] += shift[:, None] * direction_xy
    length = 99.0 / cos_out + 2.0 / cos_in + 199.0 / cos_out
    facing = np.tile([0, 0, -1.0], (len(d), 1))
    wall_radiance = expected_diffuse(packed, points, length, facing, emitter, power)
    r = np.array([fresnel_dielectric(c, 1.0, n) for c in cos_out])   # equal at both faces
    passed = 1.0 if kind == "transparent" else TRANSLUCENT_PASS
    expected = (1 - r) * passed * (1 - r) * wall_radiance + r * ENVIRONMENT_RADIANCE \
        + (1 - r) * passed * r * ENVIRONMENT_RADIANCE
    if kind == "translucent":
        entry = origins + (99.0 / cos_out)[:, None] * d
        expected += (1 - r) * TRANSLUCENT_SCATTER * expected_diffuse(
            packed, entry, 99.0 / cos_out, facing, emitter, power, material,
            LOW_TEXTURE_CONTRAST)
    np.testing.assert_allclose(image.ravel(), expected, rtol=1e-5)


def test_metal_shows_a_highlight_a_dark_diffuse_term_and_reflects():
    steel = S.Material("steel", "metal", albedo=0.7, roughness=0.2, texture_seed=2)
    pose = make_transform(np.eye(3), np.array([0.0, 0.0, 300.0]))
    sheet = S.SceneObject("sheet", "sheet", steel, (S.plane(pose, flip=True),))
    packed = pack_objects([sheet], None, np.eye(4))
    lamp, power = np.array([20.0, 10.0, -5.0]), 9.0e4
    image = render_small(packed, lamp, power)
    origins, d = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    hits = cast_rays(packed, origins, d)
    diffuse = METAL_DIFFUSE * expected_diffuse(packed, hits.points, hits.t, hits.normals, lamp,
                                               power, steel, LOW_TEXTURE_CONTRAST)
    to_lamp = lamp - hits.points
    distance = np.linalg.norm(to_lamp, axis=1)
    lobe = np.array([blinn_phong(*normal, *(-view), *(light / dist),
                                 shininess_from_roughness(0.2))
                     for normal, view, light, dist in zip(hits.normals, d, to_lamp, distance)])
    expected = diffuse + 0.7 * power / distance**2 * lobe + 0.7 * ENVIRONMENT_RADIANCE
    np.testing.assert_allclose(image.ravel(), expected, rtol=1e-5)
    assert image.max() > 3 * np.median(image)                      # the highlight stands out


@pytest.mark.parametrize("flip", [False, True])
def test_thin_film_passes_the_wall_unbent_from_either_side(flip):
    film_pose = make_transform(np.eye(3), np.array([0.0, 0.0, 100.0]))
    film = S.SceneObject("film", "foil", S.Material("foil", "thin_film", refractive_index=1.6),
                         (S.plane(film_pose, flip=flip),))
    packed = pack_objects([film], wall(), np.eye(4))
    image = render_small(packed, np.array([0.0, 0.0, -1.0]), 0.0)
    origins, d = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    bare = pack_objects([], wall(), np.eye(4))
    hits = cast_rays(bare, origins, d)
    wall_radiance = expected_diffuse(bare, hits.points, hits.t, hits.normals, np.zeros(3), 0.0)
    r = np.array([fresnel_dielectric(c, 1.0, 1.6) for c in d[:, 2]])
    np.testing.assert_allclose(image.ravel(), (1 - r) * wall_radiance + r * ENVIRONMENT_RADIANCE,
                               rtol=1e-5)


def test_mirror_shows_the_reflected_wall():
    """A mirror at 45° in front of the camera shows a wall beside it, times its reflectance."""
    mirror_material = S.Material("mirror", "specular", albedo=0.9)
    mirror_pose = make_transform(rotation_about_axis(np.array([1.0, 0, 0]), np.deg2rad(-135)),
                                 np.array([0.0, 0.0, 100.0]))
    mirror = S.SceneObject("m", "mirror", mirror_material, (S.plane(mirror_pose),))
    side_wall_pose = make_transform(rotation_about_axis(np.array([1.0, 0, 0]), np.deg2rad(90)),
                                    np.array([0.0, 150.0, 0.0]))
    side = S.SceneObject("wall", "wall", PAPER, (S.plane(side_wall_pose),))
    packed = pack_objects([mirror], side, np.eye(4))
    image = render_small(packed, np.array([0.0, 0.0, -1.0]), 0.0)
    origins, d = camera_rays(K_SMALL, None, SIZE, np.eye(4))
    at_mirror = cast_rays(packed, origins, d)
    assert np.all(at_mirror.code == 4)
    n = at_mirror.normals
    reflected = d - 2 * np.sum(d * n, axis=1)[:, None] * n
    at_wall = cast_rays(packed, at_mirror.points, reflected, t_min=1e-3)
    wall_radiance = expected_diffuse(packed, at_wall.points, at_mirror.t + at_wall.t,
                                     at_wall.normals, np.zeros(3), 0.0)
    np.testing.assert_allclose(image.ravel(), 0.9 * wall_radiance, rtol=1e-5)


def test_exposure_noise_statistics_and_clipping():
    rng = np.random.default_rng(0)
    level = 0.4
    image = expose(np.full((200, 200), level, np.float32), rng, read_noise_dn=1.0,
                   full_well_electrons=10000.0)
    signal = EXPOSURE_DN * level
    assert image.dtype == np.uint8
    assert image.mean() == pytest.approx(signal, abs=0.1)
    assert image.std() == pytest.approx(math.sqrt(signal * 255 / 10000 + 1 + 1 / 12), rel=0.05)
    assert np.all(expose(np.full((4, 4), 5.0, np.float32), rng) == 255)


def test_exposure_is_the_noise_model_bit_for_bit():
    # the kernel against the model written in numpy, negatives, highlights and halves included
    radiance = np.random.default_rng(1).uniform(-0.2, 1.3, (60, 70)).astype(np.float32)
    radiance[0, :4] = np.array([0.5, 1.5, 2.5, 254.5], np.float32) / EXPOSURE_DN
    for read_noise, full_well in ((1.0, 10000.0), (0.0, 10000.0), (2.5, 500.0)):
        draws = np.random.default_rng(3).standard_normal(radiance.shape)
        signal = EXPOSURE_DN * radiance.astype(float)
        sigma = np.sqrt(np.clip(signal, 0, 255) * (255 / full_well) + read_noise ** 2)
        noisy = signal + sigma * draws
        expected = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        image = expose(radiance, np.random.default_rng(3), read_noise_dn=read_noise,
                       full_well_electrons=full_well)
        np.testing.assert_array_equal(image, expected)


def test_raw_rays_reproject_onto_the_pixel_centres(rig):
    calib = rig.sensor2
    directions = raw_camera_directions(calib.K1, calib.D1, calib.raw_size)
    assert raw_camera_directions(calib.K1, calib.D1, calib.raw_size) is directions   # cached
    pixels, _ = cv2.projectPoints(directions[::97].reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                  calib.K1, calib.D1)
    width = calib.raw_size[0]
    index = np.arange(0, len(directions), 97)
    expected = np.column_stack([index % width, index // width]).astype(float)
    np.testing.assert_allclose(pixels.reshape(-1, 2), expected, atol=1e-3)


def test_pairs_are_reproducible_and_lightings_differ(rig, config):
    scene = single_kind_scene("diffuse", np.random.default_rng(1), config, rig, n_objects=2)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    emitters = emitter_positions(2, rig, np.random.default_rng(2))
    first = render_stereo_raw(packed, rig, emitters, rng=np.random.default_rng(5), size_scale=0.25)
    again = render_stereo_raw(packed, rig, emitters, rng=np.random.default_rng(5), size_scale=0.25)
    assert len(first) == 2
    width, height = rig.sensor2.raw_size
    for (left, right), (left2, right2) in zip(first, again, strict=True):
        assert left.shape == right.shape == (round(height / 4), round(width / 4))
        assert left.dtype == np.uint8
        assert np.array_equal(left, left2) and np.array_equal(right, right2)
    assert np.mean(np.abs(first[0][0].astype(int) - first[1][0])) > 2.0


def test_camera3_image(rig, config):
    scene = single_kind_scene("diffuse", np.random.default_rng(1), config, rig, n_objects=1)
    image = render_camera3(pack_scene(scene, scene.table_angle_deg, rig), rig,
                           np.random.default_rng(0))
    assert image.shape == (rig.camera3.size[1], rig.camera3.size[0])
    assert 20 < image.mean() < 200 and image.std() > 10


# --- acceptance: SGBM on diffuse vs transparent scenes ----------------------------------

def sgbm_against_truth(rig, config, kind):
    scene = single_kind_scene(kind, np.random.default_rng(3), config, rig)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    (left, right), = render_stereo_raw(packed, rig, emitter_positions(1, rig,
                                                                      np.random.default_rng(4)),
                                       rng=np.random.default_rng(0))
    truth = scene_truth(packed, rig)
    low = math.floor(np.nanmin(truth.disp0)) - 4
    count = 16 * math.ceil((np.nanmax(truth.disp0) + 4 - low) / 16)
    estimate = compute_disparity(*rectify_pair(rig.sensor2, left, right), "sgbm", low, count)
    return truth.disp0, estimate, truth.materials


def test_sgbm_matches_a_diffuse_scene(rig, config):
    truth, estimate, _ = sgbm_against_truth(rig, config, "diffuse")
    both = np.isfinite(truth) & np.isfinite(estimate)
    assert both.mean() > 0.5
    assert np.mean(np.abs(estimate[both] - truth[both]) > 2.0) <= 0.05


def test_sgbm_fails_on_transparent_objects(rig, config):
    truth, estimate, code = sgbm_against_truth(rig, config, "transparent")
    glass = (code == CODE_OF_KIND["transparent"]) & np.isfinite(truth)
    assert glass.sum() > 1000
    matched = glass & np.isfinite(estimate)
    empty = 1.0 - matched.sum() / glass.sum()
    bad = np.mean(np.abs(estimate[matched] - truth[matched]) > 2.0) if matched.any() else 1.0
    assert bad >= 0.3 or empty >= 0.3


def test_the_background_traced_once_gives_the_radiance_of_every_path_traced(rig, config,
                                                                           monkeypatch):
    from transpec3d.sim import render as render_module
    from transpec3d.sim.camera_scale import scaled_camera
    from transpec3d.sim.generator import generate_scenes

    calib = rig.sensor2
    K, size = scaled_camera(calib.K1, calib.raw_size, 0.25)
    emitters = emitter_positions(2, rig, np.random.default_rng(3))
    power = np.sum((emitters - rig.axis.point) ** 2, axis=1)
    scenes = [pack_scene(s, s.table_angle_deg, rig)
              for s in generate_scenes(8, 3, config, rig)[5:8]]  # the room and every material

    def radiance(packed):
        return render_radiance_images(packed, K, calib.D1, size, rig.T_s_to_wcs, emitters,
                                      power, AMBIENT)

    reused = [radiance(packed) for packed in scenes]
    state = next(reversed(render_module._SURFACE_CACHE.values()))[0]
    assert np.mean(state == BACKGROUND_DIFFUSE) > 0.9  # most rays meet the diffuse room first
    monkeypatch.setattr(render_module, "object_spheres", lambda packed: None)  # trace all
    for packed, image in zip(scenes, reused, strict=True):
        assert np.array_equal(radiance(packed), image)
