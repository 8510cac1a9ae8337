"""Analytic truth: agrees with the noise-free sensor1 cloud carried through the true rig."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from transpec3d.geometry.transform import apply_transform, invert_transform
from transpec3d.io.image import read_image
from transpec3d.io.pfm import read_pfm
from transpec3d.sim.config import background_plane_wcs, build_true_rig, merge_sim_config
from transpec3d.sim.generator import generate_scenes, make_background
from transpec3d.sim.scene import Scene
from transpec3d.sim.thermal import scan_scene
from transpec3d.sim.trace import pack_scene
from transpec3d.sim.truth import scene_truth, write_truth

CONFIG = merge_sim_config({}, ideal=True)  # the back wall alone as background
RIG = build_true_rig(CONFIG, 0.25)
SCENES = generate_scenes(8, 11, CONFIG, RIG)


@pytest.fixture(scope="module")
def truths():
    return [scene_truth(pack_scene(s, s.table_angle_deg, RIG), RIG, camera3=True)
            for s in SCENES[4:8]]


def test_truth_matches_the_projected_noise_free_cloud(truths):
    calib = RIG.sensor2
    errors = []
    for scene, truth in zip(SCENES[4:8], truths, strict=True):
        scan = scan_scene(scene, RIG, CONFIG, np.random.default_rng(0))
        on_object = scan.instance > 0  # the lab-fixed background does not turn
        p = apply_transform(RIG.T_gt_to_s_rect(scene.table_angle_deg), scan.clean_points[on_object])
        x = calib.P1[0, 0] * p[:, 0] / p[:, 2] + calib.P1[0, 2]
        y = calib.P1[1, 1] * p[:, 1] / p[:, 2] + calib.P1[1, 2]
        d = calib.focal * calib.baseline / p[:, 2] - calib.doffs
        disp = truth.disp0.astype(float)
        x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
        inside = (x0 >= 1) & (y0 >= 1) & (x0 < disp.shape[1] - 2) & (y0 < disp.shape[0] - 2)
        x, y, d, x0, y0 = x[inside], y[inside], d[inside], x0[inside], y0[inside]
        primitive = scan.primitive[on_object][inside]
        smooth = np.ones(len(x), dtype=bool)
        for dy in range(-1, 3):  # same surface over the 4 × 4 neighbourhood, no kinks
            for dx in range(-1, 3):
                smooth &= truth.primitives[y0 + dy, x0 + dx] == primitive
        for dy in (0, 1):
            for dx in (0, 1):
                yy, xx = y0 + dy, x0 + dx
                smooth &= np.abs(disp[yy, xx - 1] + disp[yy, xx + 1] - 2 * disp[yy, xx]) < 0.05
                smooth &= np.abs(disp[yy - 1, xx] + disp[yy + 1, xx] - 2 * disp[yy, xx]) < 0.05
        interpolated = map_coordinates(disp, [y[smooth], x[smooth]], order=1)
        errors.append(np.abs(interpolated - d[smooth]))
    errors = np.concatenate(errors)
    assert len(errors) > 3000
    assert errors.max() <= 0.01


def test_right_view_disparity_points_back_to_the_left_view(truths):
    for truth in truths:
        left, right = truth.disp0.astype(float), truth.disp1.astype(float)
        ys, xs = np.nonzero(np.isfinite(right))
        x_left = xs + right[ys, xs]
        sampled = map_coordinates(np.nan_to_num(left, nan=-1e3), [ys, x_left], order=1)
        agree = np.abs(sampled - right[ys, xs]) < 0.05
        assert agree.mean() > 0.9  # the rest is occluded in the left view or at edges


def test_background_pixels_reconstruct_onto_the_background_plane(truths):
    calib = RIG.sensor2
    point, normal = background_plane_wcs(CONFIG)
    for truth in truths:
        ys, xs = np.nonzero((truth.instances == 0) & np.isfinite(truth.disp0))
        z = calib.focal * calib.baseline / (truth.disp0[ys, xs].astype(float) + calib.doffs)
        rect = np.column_stack([(xs - calib.P1[0, 2]) * z / calib.focal,
                                (ys - calib.P1[1, 2]) * z / calib.focal, z])
        wcs = apply_transform(invert_transform(RIG.T_wcs_to_s), rect @ calib.R1)
        assert np.max(np.abs((wcs - point) @ normal)) < 0.01
        assert np.all(truth.materials[truth.instances == 0] == 0)


def test_material_mask_holds_each_objects_code(truths):
    for scene, truth in zip(SCENES[4:8], truths, strict=True):
        for index, obj in enumerate(scene.objects, start=1):
            codes = np.unique(truth.materials[truth.instances == index])
            assert codes.tolist() in ([], [obj.material.code])


def test_camera3_depth_of_an_empty_scene_lies_on_the_background():
    empty = Scene("scene_000", [], make_background(CONFIG), RIG.delta_alpha_deg)
    truth = scene_truth(pack_scene(empty, empty.table_angle_deg, RIG), RIG, camera3=True)
    camera = RIG.camera3
    ys, xs = np.nonzero(np.isfinite(truth.depth_cam3))
    assert len(xs) > 0.9 * truth.depth_cam3.size
    z = truth.depth_cam3[ys, xs].astype(float)
    local = np.column_stack([(xs - camera.K[0, 2]) * z / camera.K[0, 0],
                             (ys - camera.K[1, 2]) * z / camera.K[1, 1], z])
    T_cam3_to_wcs = invert_transform(RIG.T_wcs_to_s) @ invert_transform(camera.T_s_to_cam3)
    point, normal = background_plane_wcs(CONFIG)
    assert np.max(np.abs((apply_transform(T_cam3_to_wcs, local) - point) @ normal)) < 0.01


def test_truth_files_round_trip(tmp_path, truths):
    write_truth(tmp_path, truths[0])
    disp0 = read_pfm(tmp_path / "disp0.pfm")
    assert np.array_equal(np.isnan(disp0), np.isnan(truths[0].disp0))
    assert np.array_equal(disp0[np.isfinite(disp0)], truths[0].disp0[np.isfinite(disp0)])
    instances = read_image(tmp_path / "instances.png")
    assert instances.dtype == np.uint16 and np.array_equal(instances, truths[0].instances)
    assert np.array_equal(read_image(tmp_path / "materials.png"), truths[0].materials)
    assert (tmp_path / "depth_cam3.pfm").is_file()


def test_the_background_cast_once_gives_the_maps_of_every_ray_cast(monkeypatch):
    from transpec3d.sim import truth as truth_module

    config = merge_sim_config({})  # the room: wall, table top and floor
    rig = build_true_rig(config, 0.25)
    scenes = [pack_scene(s, s.table_angle_deg, rig)
              for s in generate_scenes(8, 5, config, rig)[5:8]]
    reused = [scene_truth(packed, rig, camera3=True) for packed in scenes]
    monkeypatch.setattr(truth_module, "object_spheres", lambda packed: None)  # cast all
    for packed, truth in zip(scenes, reused, strict=True):
        again = scene_truth(packed, rig, camera3=True)
        for name in ("disp0", "disp1", "instances", "materials", "primitives", "depth_cam3"):
            assert np.array_equal(getattr(truth, name), getattr(again, name), equal_nan=True), name
        assert np.any(truth.instances > 0) and np.isfinite(truth.disp0).mean() > 0.9
