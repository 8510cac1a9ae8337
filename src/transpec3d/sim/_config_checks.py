"""The checks of a virtual rig's configuration for :mod:`transpec3d.sim.config`: overrides
merged key by key against the defaults' types, value ranges and image sizes."""

from __future__ import annotations

from typing import Any

import numpy as np

from transpec3d.errors import InputError, TranspecError
from transpec3d.io.limits import MAX_IMAGE_PIXELS
from transpec3d.sim.camera_scale import scaled_size


def merge_checked(target: dict, overrides: Any, path, where: str) -> None:
    if not isinstance(overrides, dict):
        raise InputError(path, f"{where or 'top level'}: expected a mapping of keys, "
                               f"got {type(overrides).__name__}")
    for key, value in overrides.items():
        dotted = f"{where}.{key}" if where else str(key)
        if key not in target:
            known = ", ".join(target)
            raise InputError(path, f"{dotted}: unknown key (known here: {known})")
        default = target[key]
        if isinstance(default, dict):
            merge_checked(default, value, path, dotted)
        else:
            target[key] = _checked_value(default, value, path, dotted)


def _checked_value(default: Any, value: Any, path, dotted: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise InputError(path, f"{dotted}: expected true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(path, f"{dotted}: expected an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(path, f"{dotted}: expected a number, got {value!r}")
        if not np.isfinite(value):
            raise InputError(path, f"{dotted}: must be finite, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise InputError(path, f"{dotted}: expected a string, got {value!r}")
        return value
    if isinstance(default, list):
        if not isinstance(value, list) or len(value) != len(default):
            raise InputError(path, f"{dotted}: expected a list of {len(default)} items, "
                                   f"got {value!r}")
        return [_checked_value(d, v, path, f"{dotted}[{i}]")
                for i, (d, v) in enumerate(zip(default, value, strict=True))]
    raise TypeError(f"no checker for the default of {dotted}")


_POSITIVE = ("volume.size_mm", "sensor1.raster_size", "sensor1.focal_px", "sensor1.distance_mm",
             "sensor1.base_mm", "sensor2.raw_size", "sensor2.rect_size", "sensor2.focal_px",
             "sensor2.base_mm", "sensor2.distance_mm", "sensor2.convergence_distance_mm",
             "camera3.size", "camera3.focal_px", "table.steps_per_degree",
             "background.distance_mm", "background.texture_scale_mm",
             "background.half_size_mm", "specimens.ball_diameter_mm", "specimens.axis_scans",
             "specimens.hemisphere_diameter_mm", "specimens.plate_size_mm",
             "specimens.prism_size_mm", "specimens.sphere_bar_distance_mm",
             "specimens.sphere_bar_diameters_mm", "sensor2.gain", "room.table_radius_mm",
             "room.floor_drop_mm", "calibration.board_inner_corners",
             "calibration.board_square_mm", "calibration.board_views",
             "calibration.board_max_shift_mm", "calibration.board_max_tilt_deg",
             "calibration.board_supersample", "calibration.active_stereo_step",
             "calibration.specimen_stereo_step")
_UNIT_INTERVAL = ("sensor1.dropout_fraction", "sensor1.outlier_fraction", "background.albedo")
_NON_NEGATIVE = ("sensor1.noise_sigma_mm", "sensor1.outlier_offset_mm", "table.angle_sigma_deg",
                 "table.wobble_deg", "sensor2.blur_sigma_px")


def check_ranges(config: dict, path) -> None:
    for dotted in _POSITIVE:
        if np.any(np.asarray(_lookup(config, dotted), dtype=float) <= 0):
            raise InputError(path, f"{dotted}: must be positive, got {_lookup(config, dotted)}")
    for dotted in _UNIT_INTERVAL:
        value = _lookup(config, dotted)
        if not 0.0 <= value <= 1.0:
            raise InputError(path, f"{dotted}: must lie in [0, 1], got {value}")
    for dotted in _NON_NEGATIVE:
        if np.any(np.asarray(_lookup(config, dotted), dtype=float) < 0):
            raise InputError(path, f"{dotted}: must be >= 0, got {_lookup(config, dotted)}")
    for key in ("material_noise_factor", "material_bias_sigma_mm"):
        if any(value < 0 for value in config["sensor1"][key].values()):
            raise InputError(path, f"sensor1.{key}: every value must be >= 0")
    if not np.linalg.norm(config["table"]["axis_direction"]) > 0:
        raise InputError(path, "table.axis_direction: must be a non-zero vector")
    if not 0.0 <= config["sensor2"]["alpha"] <= 1.0 and config["sensor2"]["alpha"] != -1.0:
        raise InputError(path, "sensor2.alpha: must lie in [0, 1] (or -1 for OpenCV's default)")


_IMAGE_SIZES = ("sensor1.raster_size", "sensor2.raw_size", "sensor2.rect_size", "camera3.size")


def check_image_sizes(config: dict, size_scale: float) -> None:
    """Refuse image sizes beyond the documented limit before anything is allocated."""
    for dotted in _IMAGE_SIZES:
        width, height = scaled_size(_lookup(config, dotted), size_scale)
        if width * height > MAX_IMAGE_PIXELS:
            raise TranspecError(f"{dotted}: {width}x{height} px at scale {size_scale:g} is "
                                f"{width * height} px; at most {MAX_IMAGE_PIXELS} px "
                                "(docs/design.md §9)")


def _lookup(config: dict, dotted: str):
    value = config
    for part in dotted.split("."):
        value = value[part]
    return value
