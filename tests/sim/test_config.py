"""The virtual rig's configuration and the true rig built from it."""

import numpy as np
import pytest

from transpec3d.errors import InputError
from transpec3d.geometry.transform import apply_transform, check_rigid
from transpec3d.rig.chain import table_motion
from transpec3d.rig.rigfile import load_rig, save_rig
from transpec3d.sim.config import (
    build_true_rig, default_sim_config, load_sim_config, look_at, volume_centre_wcs)


def test_default_rig_matches_design_table():
    rig = build_true_rig(default_sim_config())
    assert rig.sensor1.raster_size == (696, 534)
    assert rig.sensor2.raw_size == (1616, 1240) and rig.sensor2.rect_size == (1680, 1304)
    assert rig.sensor2.baseline == pytest.approx(130.0)
    assert rig.sensor2.doffs != 0.0  # convergent pair rectified with flags 0
    assert rig.camera3.size == (1616, 1240)
    assert rig.delta_alpha_deg != 31.4 and abs(rig.delta_alpha_deg - 31.4) < 0.1
    assert np.linalg.norm(rig.axis.direction) == pytest.approx(1.0)
    assert 0 < np.degrees(np.arccos(rig.axis.direction[2])) < 1.0
    check_rigid(rig.T_wcs_to_gt)
    check_rigid(rig.T_wcs_to_s)


def test_volume_is_in_view_and_disparities_stay_in_range():
    config = default_sim_config()
    rig = build_true_rig(config)
    size = np.array(config["volume"]["size_mm"])
    top = config["table"]["top_z_mm"]
    corners = np.array([[sx * size[0] / 2, sy * size[1] / 2, top + sz * size[2]]
                        for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])
    in_gt = apply_transform(rig.T_wcs_to_gt, corners) @ rig.sensor1.K.T
    pixels = in_gt[:, :2] / in_gt[:, 2:]
    assert np.all(pixels > -5) and np.all(pixels < np.array(rig.sensor1.raster_size) + 5)
    turned = apply_transform(table_motion(rig.axis.point, rig.axis.direction,
                                          rig.delta_alpha_deg), corners)
    calib = rig.sensor2
    depth = (apply_transform(rig.T_wcs_to_s, turned) @ calib.R1.T)[:, 2]
    disparity = calib.focal * calib.baseline / depth - calib.doffs
    assert disparity.min() > 0 and disparity.max() < 256


def test_scale_shrinks_sizes_and_focal_lengths():
    full = build_true_rig(default_sim_config())
    half = build_true_rig(default_sim_config(), 0.5)
    assert half.sensor1.raster_size == (348, 267)
    assert half.sensor2.raw_size == (808, 620)
    assert half.sensor1.K[0, 0] == pytest.approx(full.sensor1.K[0, 0] / 2)
    assert half.sensor2.K1[0, 0] == pytest.approx(full.sensor2.K1[0, 0] / 2)
    # disparities scale with the image: d(half) = d(full) / 2 for the same point
    assert half.sensor2.focal * half.sensor2.baseline == pytest.approx(
        full.sensor2.focal * full.sensor2.baseline / 2, rel=2e-3)


def test_true_rig_round_trips_through_the_rig_file(tmp_path):
    rig = build_true_rig(default_sim_config(), 0.25)
    save_rig(tmp_path / "rig.yaml", rig)
    loaded = load_rig(tmp_path / "rig.yaml")
    assert np.array_equal(loaded.sensor2.P2, rig.sensor2.P2)
    assert np.array_equal(loaded.sensor1.K, rig.sensor1.K)
    assert np.array_equal(loaded.camera3.T_s_to_cam3, rig.camera3.T_s_to_cam3)


def test_yaml_overrides_and_errors_name_the_key(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text("sensor2:\n  base_mm: 120\nsensor1:\n  noise_sigma_mm: 0.05\n")
    config = load_sim_config(path)
    assert config["sensor2"]["base_mm"] == 120.0 and config["sensor1"]["noise_sigma_mm"] == 0.05
    assert build_true_rig(config, 0.25).sensor2.baseline == pytest.approx(120.0)
    cases = {
        "sensor2:\n  bas_mm: 120\n": "sensor2.bas_mm: unknown key",
        "sensor2:\n  base_mm: wide\n": "sensor2.base_mm: expected a number",
        "sensor1:\n  raster_size: [696]\n": "sensor1.raster_size: expected a list of 2",
        "sensor1:\n  require_both_views: 1\n": "sensor1.require_both_views: expected true",
        "table: 5\n": "table: expected a mapping",
        "sensor1:\n  dropout_fraction: 1.5\n": "sensor1.dropout_fraction: must lie in",
        "sensor2:\n  raw_size: [0, 100]\n": "sensor2.raw_size: must be positive",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(InputError, match=message.replace("[", r"\[")) as error:
            load_sim_config(path)
        assert str(path) in str(error.value)


def test_look_at_points_the_optical_axis_at_the_target():
    pose = look_at([0.0, -500.0, 200.0], [0.0, 0.0, 0.0])
    check_rigid(pose)
    forward = pose[:3, 2]
    assert np.allclose(forward, np.array([0, 500, -200]) / np.hypot(500, 200))
    assert pose[2, 1] < 0  # image y (down) points down in the world
    assert volume_centre_wcs(default_sim_config())[2] == pytest.approx(40.0)


def test_the_capture_states_the_configured_bias_sigma_not_the_bias_itself():
    # a data sheet's σ of a material's bias is one fact, the bias the simulator applies
    # another (a draw from it, in bench_uncertainty's replicates)
    from transpec3d.sim.config import merge_sim_config
    from transpec3d.sim.write_capture import sensor1_materials_description

    default = sensor1_materials_description(default_sim_config())
    assert {kind: entry["bias_sigma_mm"] for kind, entry in default.items()} == {
        "transparent": 0.005, "translucent": 0.03, "diffuse": 0.0, "specular": 0.01}
    drawn = merge_sim_config({"sensor1": {"material_bias_mm": {"transparent": 0.0123}}})
    assert sensor1_materials_description(drawn)["transparent"]["bias_sigma_mm"] == 0.005
    with pytest.raises(InputError, match="material_bias_sigma_mm: every value must be >= 0"):
        merge_sim_config({"sensor1": {"material_bias_sigma_mm": {"specular": -0.01}}})
