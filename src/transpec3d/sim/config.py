"""The virtual rig's configuration (docs/design.md §5) and the true rig built from it.

The configuration is a nested mapping of plain values; :func:`default_sim_config` gives the
default rig, :func:`load_sim_config` overrides any part of it from a YAML file (unknown keys
and values of the wrong type stop with an :class:`~transpec3d.errors.InputError` naming the
key). :func:`build_true_rig` places the cameras and returns the true
:class:`~transpec3d.rig.model.Rig`.

Geometry of the default rig, in the lab wcs (mm, z up along the nominal table axis; the
wcs is the frame of the four-hemisphere specimen lying on the table at angle 0, its origin
at the mean of the hemisphere centres, ``table.top_z_mm`` below it the table top):

- sensor1 looks at the centre of the measuring volume from azimuth
  ``sensor1.azimuth_deg`` (direction from the volume centre to the sensor, about z) and
  elevation ``sensor1.elevation_deg``; its rectified left camera is the gt frame;
- sensor2 sits at the azimuth of sensor1 plus Δα, so that turning the table by Δα turns the
  side sensor1 saw toward it; a convergent pair whose optical axes cross at
  ``sensor2.convergence_distance_mm``, beyond the volume, so all disparities stay positive;
- the diffuse background plane stands behind the table, leaning back by
  ``background.tilt_deg`` from the vertical, fixed in the lab;
- the true turning axis is slightly off the nominal z axis through the origin and the true
  Δα slightly off 31.4°, so that calibration has something to find.

The rig is imperfect by default (table repeatability and wobble, sensor1's noise, bias and
outliers by material, sensor2's lens blur, vignetting and gains, the room around the table;
docs/design.md §5); ``merge_sim_config(..., ideal=True)`` applies :data:`IDEAL_OVERRIDES`,
which turns all of them off. The checks of a configuration's values: :mod:`._config_checks`.
"""

from __future__ import annotations

import copy
import os
from typing import Any

import numpy as np

from transpec3d.errors import TranspecError
from transpec3d.geometry.transform import invert_transform, make_transform
from transpec3d.io.yamlio import load_yaml
from transpec3d.rig.model import MonoCamera, ReferenceSensor, Rig, TurningAxis
from transpec3d.sim._config_checks import check_image_sizes, check_ranges, merge_checked
from transpec3d.sim.camera_scale import scaled_camera, scaled_size
from transpec3d.stereo.rectify import rectify_calibration

_DEFAULTS: dict[str, Any] = {
    "rig_name": "virtual-transpec3d",
    "volume": {"size_mm": [160.0, 128.0, 100.0]},
    "table": {
        "delta_alpha_deg": 31.43,
        "axis_point_mm": [0.62, -0.41, 0.0],
        "axis_direction": [0.0035, -0.0022, 1.0],
        "top_z_mm": -10.0,
        "steps_per_degree": 100.0,
        "angle_sigma_deg": 0.005,
        "wobble_deg": 0.002,
        "wobble_phase_deg": 40.0,
    },
    "sensor1": {
        "raster_size": [696, 534],
        "focal_px": 1800.0,
        "distance_mm": 520.0,
        "azimuth_deg": -90.0,
        "elevation_deg": 25.0,
        "base_mm": 211.0,
        "noise_sigma_mm": 0.03,
        "dropout_fraction": 0.01,
        "require_both_views": True,
        "material_noise_factor": {"transparent": 0.5, "translucent": 2.0, "diffuse": 1.0,
                                  "specular": 4.0},
        "material_bias_mm": {"transparent": 0.005, "translucent": 0.04, "diffuse": 0.01,
                             "specular": 0.02},
        # what capture.yaml states of each bias (a data sheet's standard uncertainty, mm):
        # by default each one's size against the specimens' diffuse coating's
        "material_bias_sigma_mm": {"transparent": 0.005, "translucent": 0.03, "diffuse": 0.0,
                                   "specular": 0.01},
        "outlier_fraction": 0.001,
        "outlier_offset_mm": [1.0, 5.0],
    },
    "sensor2": {
        "raw_size": [1616, 1240],
        "rect_size": [1680, 1304],
        "focal_px": [2250.0, 2252.5],
        "principal_offset_px": [[3.2, -2.1], [-4.0, 1.5]],
        "distortion": [[-0.060, 0.085, 0.0004, -0.0003, 0.0],
                       [-0.055, 0.070, -0.0002, 0.0005, 0.0]],
        "base_mm": 130.0,
        "distance_mm": 600.0,
        "elevation_deg": 22.0,
        "convergence_distance_mm": 1000.0,
        "roll_deg": 0.3,
        "flags": 0,
        "alpha": 0.0,
        "blur_sigma_px": 0.5,
        "vignetting": [-0.2, 0.0],
        "gain": [1.0, 0.97],
    },
    "camera3": {
        "size": [1616, 1240],
        "focal_px": 2300.0,
        "distortion": [-0.04, 0.03, 0.0, 0.0, 0.0],
        "position_s_mm": [65.0, -45.0, 0.0],
    },
    "specimens": {
        "ball_diameter_mm": 30.0,
        "ball_centre_mm": [42.0, 8.0, 30.0],
        "axis_scans": 18,
        "hemisphere_diameter_mm": 40.0,
        "hemisphere_centres_mm": [[-30.0, 31.0, 0.0], [31.0, 29.5, 0.0], [-28.5, -29.0, 0.0],
                                  [30.5, -27.5, 0.0]],
        "plate_size_mm": [120.0, 120.0, 10.0],
        "prism_size_mm": [60.0, 40.0, 40.0],
        "prism_face_offset_mm": 25.0,
        "sphere_bar_distance_mm": 100.06908,
        "sphere_bar_diameters_mm": [14.99727, 14.99929],
        "sphere_bar_poses": 4,
    },
    "calibration": {
        "board_inner_corners": [11, 8],
        "board_square_mm": 25.0,
        "board_views": 20,
        "board_max_shift_mm": 55.0,
        "board_max_tilt_deg": 45.0,
        "board_calibrate_flags": 128,
        "board_supersample": 4,
        "board_noise": 1.0,
        "active_stereo_step": 2,
        "specimen_stereo_step": 2,
    },
    "background": {
        "distance_mm": 150.0,
        "tilt_deg": 30.0,
        "albedo": 0.55,
        "texture_scale_mm": 3.0,
        "half_size_mm": [600.0, 600.0],
    },
    "room": {
        "enabled": True,
        "table_radius_mm": 150.0,
        "floor_drop_mm": 300.0,
    },
}

#: What ``--ideal`` sets, whatever the defaults and a ``--rig-config`` file say: every
#: imperfection of the virtual rig off (docs/design.md §5).
IDEAL_OVERRIDES: dict[str, Any] = {
    "table": {"angle_sigma_deg": 0.0, "wobble_deg": 0.0},
    "sensor1": {"material_noise_factor": {"transparent": 1.0, "translucent": 1.0,
                                          "diffuse": 1.0, "specular": 1.0},
                "material_bias_mm": {"transparent": 0.0, "translucent": 0.0, "diffuse": 0.0,
                                     "specular": 0.0},
                "material_bias_sigma_mm": {"transparent": 0.0, "translucent": 0.0,
                                           "diffuse": 0.0, "specular": 0.0},
                "outlier_fraction": 0.0},
    "sensor2": {"blur_sigma_px": 0.0, "vignetting": [0.0, 0.0], "gain": [1.0, 1.0]},
    "room": {"enabled": False},
}


def default_sim_config() -> dict[str, Any]:
    """A fresh copy of the default virtual rig's configuration."""
    return copy.deepcopy(_DEFAULTS)


def load_sim_config(path: str | os.PathLike, *, ideal: bool = False) -> dict[str, Any]:
    """The default configuration overridden by the YAML file at `path` (and made ideal by
    `ideal`, see :func:`merge_sim_config`).

    Raises
    ------
    InputError
        For an unknown key, a value of the wrong type or length, or a value out of range;
        the message names the file and the dotted key (``sensor2.base_mm``).
    """
    return merge_sim_config(load_yaml(path), path, ideal=ideal)


def merge_sim_config(overrides: dict, path: str | os.PathLike = "<rig config>", *,
                     ideal: bool = False) -> dict:
    """The default configuration with `overrides` (a nested mapping) applied and checked;
    with `ideal`, :data:`IDEAL_OVERRIDES` on top (every imperfection off).

    Examples
    --------
    >>> merge_sim_config({"table": {"angle_sigma_deg": 0.01}})["table"]["angle_sigma_deg"]
    0.01
    >>> merge_sim_config({"table": {"angle_sigma_deg": 0.01}}, ideal=True)["room"]["enabled"]
    False
    """
    config = default_sim_config()
    merge_checked(config, overrides, path, "")
    if ideal:
        merge_checked(config, IDEAL_OVERRIDES, "<ideal rig>", "")
    check_ranges(config, path)
    return config


def camera_at_scale(focal, size, offset, size_scale: float) -> tuple[np.ndarray, tuple[int, int]]:
    """Camera matrix and image size of a configured camera at `size_scale`.

    The full-size camera has focal lengths `focal` (one or ``(fx, fy)``, px) and its principal
    point `offset` (px) from the image centre ``((W - 1) / 2, (H - 1) / 2)``; it is scaled by
    :func:`~transpec3d.sim.camera_scale.scaled_camera`.

    Examples
    --------
    >>> K, size = camera_at_scale(1800.0, (696, 534), (0.0, 0.0), 0.5)
    >>> K[:2].tolist(), size
    ([[900.0, 0.0, 173.5], [0.0, 900.0, 133.0]], (348, 267))
    """
    fx, fy = np.broadcast_to(np.asarray(focal, dtype=float), (2,))
    cx, cy = (np.asarray(size, dtype=float) - 1) / 2 + np.asarray(offset, dtype=float)
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return scaled_camera(K, size, size_scale)


def volume_centre_wcs(config: dict) -> np.ndarray:
    """Centre of the measuring volume in wcs (mm): above the table top by half its height."""
    return np.array([0.0, 0.0, config["table"]["top_z_mm"] + config["volume"]["size_mm"][2] / 2])


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_cam_to_wcs`` (4, 4) of a camera at `position` looking at `target` (OpenCV axes:
    x right, y down, z forward), with `up` pointing up in the image."""
    position = np.asarray(position, dtype=float)
    forward = np.asarray(target, dtype=float) - position
    forward /= np.linalg.norm(forward)
    up = np.asarray(up, dtype=float)
    down = -(up - np.dot(up, forward) * forward)
    down /= np.linalg.norm(down)
    right = np.cross(down, forward)
    return make_transform(np.column_stack([right, down, forward]), position)


def sensor1_pose(config: dict) -> np.ndarray:
    """``T_gt_to_wcs``: sensor1's rectified left camera in wcs."""
    s1 = config["sensor1"]
    centre = volume_centre_wcs(config)
    return look_at(centre + s1["distance_mm"] * _direction(s1["azimuth_deg"], s1["elevation_deg"]),
                   centre)


def sensor2_poses(config: dict) -> tuple[np.ndarray, np.ndarray]:
    """``T_left_to_wcs`` and ``T_right_to_wcs`` of sensor2's raw cameras."""
    s2 = config["sensor2"]
    centre = volume_centre_wcs(config)
    azimuth = config["sensor1"]["azimuth_deg"] + config["table"]["delta_alpha_deg"]
    rig = look_at(centre + s2["distance_mm"] * _direction(azimuth, s2["elevation_deg"]), centre)
    roll = np.deg2rad(s2["roll_deg"])
    rig[:3, :3] = rig[:3, :3] @ np.array([[np.cos(roll), -np.sin(roll), 0.0],
                                          [np.sin(roll), np.cos(roll), 0.0], [0.0, 0.0, 1.0]])
    right_axis, down_axis, forward = rig[:3, 0], rig[:3, 1], rig[:3, 2]
    convergence = rig[:3, 3] + s2["convergence_distance_mm"] * forward
    half_base = s2["base_mm"] / 2.0
    return (look_at(rig[:3, 3] - half_base * right_axis, convergence, -down_axis),
            look_at(rig[:3, 3] + half_base * right_axis, convergence, -down_axis))


def true_axis(config: dict) -> TurningAxis:
    """The true turning axis (point, unit direction) in wcs."""
    direction = np.asarray(config["table"]["axis_direction"], dtype=float)
    return TurningAxis(point=np.asarray(config["table"]["axis_point_mm"], dtype=float),
                       direction=direction / np.linalg.norm(direction))


def build_true_rig(config: dict, size_scale: float = 1.0) -> Rig:
    """The true rig of a configuration, with every image size and focal length scaled.

    Parameters
    ----------
    config : dict
        From :func:`default_sim_config` or :func:`load_sim_config`.
    size_scale : float
        Factor on every image and raster size and focal length (``--scale``).

    Returns
    -------
    Rig
        With sensor1 and camera3 filled; sensor2 rectified by ``cv2.stereoRectify`` with the
        configured flags (0: convergent pair with ``doffs ≠ 0``) and rectified size.
    """
    if not size_scale > 0:
        raise TranspecError(f"--scale must be positive, got {size_scale}")
    check_image_sizes(config, size_scale)
    s1, s2, c3 = config["sensor1"], config["sensor2"], config["camera3"]
    K_sensor1, raster = camera_at_scale(s1["focal_px"], s1["raster_size"], 0.0, size_scale)
    sensor1 = ReferenceSensor(raster_size=raster, K=K_sensor1,
                              noise_sigma_mm=float(s1["noise_sigma_mm"]))
    (K1, raw_size), (K2, _) = (camera_at_scale(focal, s2["raw_size"], offset, size_scale)
                               for focal, offset in zip(s2["focal_px"], s2["principal_offset_px"],
                                                        strict=True))
    T_left_to_wcs, T_right_to_wcs = sensor2_poses(config)
    T_left_to_right = invert_transform(T_right_to_wcs) @ T_left_to_wcs
    D1, D2 = (np.asarray(d, dtype=float) for d in s2["distortion"])
    calibration = rectify_calibration(
        K1, D1, K2, D2, T_left_to_right[:3, :3], T_left_to_right[:3, 3],
        raw_size, scaled_size(s2["rect_size"], size_scale),
        flags=int(s2["flags"]), alpha=float(s2["alpha"]))
    T_wcs_to_s = invert_transform(T_left_to_wcs)
    camera3_position = (T_left_to_wcs[:3, :3] @ np.asarray(c3["position_s_mm"])
                        + T_left_to_wcs[:3, 3])
    T_cam3_to_wcs = look_at(camera3_position, volume_centre_wcs(config))
    K_camera3, camera3_size = camera_at_scale(c3["focal_px"], c3["size"], 0.0, size_scale)
    camera3 = MonoCamera(
        K=K_camera3, D=np.asarray(c3["distortion"], dtype=float), size=camera3_size,
        T_s_to_cam3=invert_transform(T_cam3_to_wcs) @ T_left_to_wcs)
    delta_alpha = float(config["table"]["delta_alpha_deg"])
    return Rig(sensor2=calibration, axis=true_axis(config), delta_alpha_deg=delta_alpha,
               specimen_angle_deg=delta_alpha,
               T_wcs_to_gt=invert_transform(sensor1_pose(config)), T_wcs_to_s=T_wcs_to_s,
               scale_factor=1.0, steps_per_degree=float(config["table"]["steps_per_degree"]),
               sensor1=sensor1, camera3=camera3, residuals={})


def background_plane_wcs(config: dict) -> tuple[np.ndarray, np.ndarray]:
    """A point and the unit normal (toward the sensors) of the background plane in wcs.

    The plane stands ``background.distance_mm`` behind the table axis at the volume centre's
    height, opposite the mean azimuth of the two sensors, leaning back by ``tilt_deg``.
    """
    bg = config["background"]
    azimuth = config["sensor1"]["azimuth_deg"] + config["table"]["delta_alpha_deg"] / 2.0
    toward_sensors = _direction(azimuth, 0.0)
    point = volume_centre_wcs(config) - bg["distance_mm"] * toward_sensors
    tilt = np.deg2rad(bg["tilt_deg"])
    normal = np.cos(tilt) * toward_sensors + np.sin(tilt) * np.array([0.0, 0.0, 1.0])
    return point, normal


def _direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    azimuth, elevation = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                     np.sin(elevation)])
