"""Writing the parts of a simulated capture directory (docs/design.md §6.1).

File names and the format version are those of :mod:`transpec3d.capture.layout`, the module
the reader uses. Each function writes one part — ``capture.yaml``, the calibration scans,
one scene with its truth — from the true rig and the configuration; :func:`transpec3d.pipeline.simulate.
simulate_capture` calls them in order. Every file is written atomically, and nothing
depends on the clock: the same seed gives byte-identical files. Camera images are
uncompressed PNG, as in the data set (:func:`transpec3d.io.image.write_image`): what
compression saves of a noisy camera image costs more to encode, and to decode in every
command that reads it (calibrate, check, annotate), than the bytes cost to store.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from transpec3d.capture import layout as capture
from transpec3d.capture.background import DEFAULT_TOLERANCE_MM
from transpec3d.errors import InputError, TranspecError
from transpec3d.io.image import write_image
from transpec3d.io.ply import write_ply
from transpec3d.io.yamlio import load_yaml, require, save_yaml
from transpec3d.rig.rigfile import save_rig
from transpec3d.sim.active_stereo import active_stereo_cloud
from transpec3d.sim.catalog import catalog_item
from transpec3d.sim.board_views import default_board_poses, render_checkerboard_views
from transpec3d.sim.config import background_plane_wcs, volume_centre_wcs
from transpec3d.sim.generator import (
    SUB_CATEGORIES, TOP_CATEGORIES, make_background, single_kind_scene)
from transpec3d.sim.lighting import emitter_positions
from transpec3d.sim.render import LensEffects, render_camera3, render_stereo_raw
from transpec3d.sim.scene import Scene
from transpec3d.sim.specimens import MATTE_WHITE, SpecimenScans
from transpec3d.sim.table import table_pose
from transpec3d.sim.thermal import scan_scene
from transpec3d.sim.trace import PackedScene, pack_objects, pack_scene
from transpec3d.sim.truth import SceneTruth, scene_truth, write_truth


def sensor1_materials_description(config: dict) -> dict:
    """capture.yaml's ``sensor1.materials``: per thermally visible material kind, sensor1's
    noise factor relative to the specimens' coating and the standard uncertainty of its
    bias, ``sensor1.material_bias_sigma_mm`` (what a sensor's data sheet or a material study
    would state; by default each bias's size against the coating's). annotate does not
    correct the bias (a real sensor's bias on an object is not known to better than its
    order), it widens u by it.

    Examples
    --------
    >>> from transpec3d.sim.config import default_sim_config
    >>> sensor1_materials_description(default_sim_config())["translucent"]
    {'noise_factor': 2.0, 'bias_sigma_mm': 0.03}
    """
    s1, coating = config["sensor1"], MATTE_WHITE.kind
    return {kind: {"noise_factor": float(factor / s1["material_noise_factor"][coating]),
                   "bias_sigma_mm": float(s1["material_bias_sigma_mm"][kind])}
            for kind, factor in s1["material_noise_factor"].items()}


def capture_description(config: dict, rig, scans: SpecimenScans) -> dict:
    """The content of ``capture.yaml`` for a simulated capture."""
    spec, cal = config["specimens"], config["calibration"]
    size = np.asarray(config["volume"]["size_mm"], dtype=float)
    centre = volume_centre_wcs(config)
    point, normal = background_plane_wcs(config)
    face = spec["prism_size_mm"][:2]
    return {
        "format_version": capture.FORMAT_VERSION,
        "rig_name": config["rig_name"],
        "measuring_volume_wcs": {"min": centre - size / 2, "max": centre + size / 2},
        "sensor1": {"base_mm": float(config["sensor1"]["base_mm"]),
                    "materials": sensor1_materials_description(config)},
        "background": {"plane_wcs": [*normal, -float(normal @ point)],
                       "tolerance_mm": DEFAULT_TOLERANCE_MM},
        "specimens": {
            "ball_diameter_mm": spec["ball_diameter_mm"],
            "hemisphere_diameter_mm": spec["hemisphere_diameter_mm"],
            "hemisphere_centres_mm": spec["hemisphere_centres_mm"],
            "prism_face_size_mm": face,
            "sphere_bar": {"distance_mm": spec["sphere_bar_distance_mm"],
                           "diameters_mm": spec["sphere_bar_diameters_mm"]},
        },
        "table": {
            "specimen_angle_deg": float(rig.specimen_angle_deg),
            "axis_scan_angles_deg": scans.axis_angles_deg,
            "prism_steps": scans.prism_steps,
            # the repeatability a table's data sheet states; calibrate stores it in the rig
            "angle_sigma_deg": float(config["table"]["angle_sigma_deg"]),
        },
        "stereo_calibration": {
            "pattern": {"inner_corners": cal["board_inner_corners"],
                        "square_mm": cal["board_square_mm"]},
            "rect_size": list(rig.sensor2.rect_size),
            "flags": int(rig.sensor2.flags),
            "alpha": float(rig.sensor2.alpha),
            "calibrate_flags": cal["board_calibrate_flags"],
        },
    }


def write_rig_truth(root: Path, rig, *, camera3: bool) -> None:
    """``truth/rig.yaml`` (without camera3 unless it is simulated)."""
    save_rig(_folder(root / "truth") / "rig.yaml",
             rig if camera3 else replace(rig, camera3=None))


def write_checkerboards(root: Path, config: dict, rig, rng: np.random.Generator) -> int:
    """``calibration/stereo/left_NNN.png``, ``right_NNN.png``; returns the number of pairs."""
    cal = config["calibration"]
    folder = _folder(root / capture.CALIBRATION_DIR / capture.STEREO_DIR)
    poses = default_board_poses(cal["board_views"], config["sensor2"]["distance_mm"], rng,
                                calib=rig.sensor2, max_shift_mm=cal["board_max_shift_mm"],
                                max_tilt_deg=cal["board_max_tilt_deg"])
    views = render_checkerboard_views(rig.sensor2, poses, tuple(cal["board_inner_corners"]),
                                      cal["board_square_mm"],
                                      supersample=cal["board_supersample"],
                                      noise=cal["board_noise"], rng=rng)
    for k, (left, right) in enumerate(views):
        write_image(folder / f"left_{k:03d}.png", left, compress=False)
        write_image(folder / f"right_{k:03d}.png", right, compress=False)
    return len(views)


def write_specimen_scans(root: Path, scans: SpecimenScans) -> None:
    """The specimen clouds under ``calibration/`` (axis, angle, wcs, spherebar)."""
    calibration = root / capture.CALIBRATION_DIR
    axis = _folder(calibration / capture.AXIS_DIR)
    for k, scan in enumerate(scans.axis):
        write_ply(axis / f"sphere_{k:02d}.ply", scan.ply_columns())
    angle = _folder(calibration / capture.ANGLE_DIR)
    for k, scan in enumerate(scans.prism):
        write_ply(angle / f"prism_{k}.ply", scan.ply_columns())
    wcs = _folder(calibration / capture.WCS_DIR)
    write_ply(wcs / "sensor1.ply", scans.wcs_sensor1.ply_columns())
    write_ply(wcs / "sensor2.ply", _xyz(scans.wcs_sensor2))
    bars = _folder(calibration / capture.SPHEREBAR_DIR)
    for k, cloud in enumerate(scans.sphere_bars):
        write_ply(bars / f"bar_{k:02d}.ply", _xyz(cloud))


def write_camera3_calibration(root: Path, rig) -> None:
    """``calibration/camera3.yaml``: camera3's K, D, size and pose in frame s."""
    camera = rig.camera3
    save_yaml(_folder(root / capture.CALIBRATION_DIR) / capture.CAMERA3_FILE,
              {"K": camera.K, "D": camera.D, "size": list(camera.size),
               "T_s_to_cam3": camera.T_s_to_cam3})


def write_scene(root: Path, scene: Scene, index: int, config: dict, rig, seed: int, *,
                camera3: bool) -> dict:
    """One scene: ``scenes/<id>/`` (scene.yaml, sensor1.ply, sensor2 images, active-stereo
    cloud, camera3.png) and ``truth/scenes/<id>/``.

    Every random part draws from its own generator seeded by ``(seed, index, part)``; the
    table's two moves (0 for sensor1, the scene's angle for sensor2) are
    :func:`~transpec3d.sim.table.table_pose`'s, so the truth is of where the objects really
    were when sensor2 imaged them.

    Returns
    -------
    dict
        Counts for the summary: sensor1 points, sensor2 cloud points, lightings.
    """
    def rng(part: int) -> np.random.Generator:
        return np.random.default_rng([seed, index, part])

    folder = _folder(root / capture.SCENES_DIR / scene.id)
    save_yaml(folder / capture.SCENE_FILE, scene_description(scene))
    scan = scan_scene(scene, rig, config, rng(1),
                      motion=table_pose(config, rig.axis, 0.0, seed, index, 0))
    write_ply(folder / capture.SENSOR1_CLOUD, scan.ply_columns())
    packed = pack_objects(scene.objects, scene.background,
                          table_pose(config, rig.axis, scene.table_angle_deg, seed, index, 1),
                          table_angle_deg=scene.table_angle_deg)
    emitters = emitter_positions(len(scene.lightings), rig, rng(2))
    pairs = render_stereo_raw(packed, rig, emitters, rng=rng(3),
                              lens=LensEffects.from_config(config, rig))
    images = _folder(folder / capture.SENSOR2_IMAGES)
    for k, (left, right) in zip(scene.lightings, pairs, strict=True):
        write_image(images / capture.sensor2_image_name("left", k), left, compress=False)
        write_image(images / capture.sensor2_image_name("right", k), right, compress=False)
    cloud = active_stereo_cloud(packed, rig, rng=rng(4),
                                step=config["calibration"]["active_stereo_step"])
    write_ply(folder / capture.SENSOR2_CLOUD, _xyz(cloud))
    if camera3:
        write_image(folder / capture.CAMERA3_IMAGE, render_camera3(packed, rig, rng(5)),
                    compress=False)
    write_truth(_folder(root / "truth" / "scenes" / scene.id),
                scene_truth(packed, rig, camera3=camera3))
    return {"sensor1_points": len(scan.points), "sensor2_points": len(cloud),
            "lightings": len(pairs)}


@dataclass(frozen=True, eq=False)
class SceneRendering:
    """One scene simulated in memory (no files): sensor2's raw pairs and the truth.

    Attributes
    ----------
    scene : Scene
    packed : PackedScene
        The scene at its table angle.
    pairs : list of (left, right)
        Raw 8-bit sensor2 images per lighting.
    truth : SceneTruth
    """

    scene: Scene
    packed: PackedScene
    pairs: list
    truth: SceneTruth


def render_single_kind_scene(kind: str, config: dict, rig, seed: int = 0, *,
                             n_objects: int = 3, lightings: int = 1) -> SceneRendering:
    """A diffuse-only or transparent-only scene, rendered and with its truth, for checks of
    a stereo matcher on each kind of surface alone."""
    scene = single_kind_scene(kind, np.random.default_rng([seed, 0]), config, rig,
                              n_objects=n_objects, lightings=range(lightings))
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    rng = np.random.default_rng([seed, 1])
    pairs = render_stereo_raw(packed, rig, emitter_positions(lightings, rig, rng), rng=rng,
                              lens=LensEffects.from_config(config, rig))
    return SceneRendering(scene=scene, packed=packed, pairs=pairs,
                          truth=scene_truth(packed, rig))


def scene_description(scene: Scene) -> dict:
    """The content of ``scene.yaml``; object poses are recorded so the scene can be
    simulated again (:func:`read_scene_file`)."""
    return {
        "table_angle_deg": float(scene.table_angle_deg),
        "objects": [{"id": obj.id, "name": obj.name, "material": obj.material.kind,
                     "pose_wcs": obj.pose} for obj in scene.objects],
        "category": dict(scene.category),
        "lightings": list(scene.lightings),
    }


def read_scene_file(path: str | os.PathLike, config: dict, *, scene_id: str,
                    lightings) -> Scene:
    """A scene from a ``scene.yaml`` whose objects are catalog ids with poses.

    ``objects: [{id: obj_012, pose_wcs: 4x4}]`` (the pose at table angle 0; name and
    material, when present, must match the catalog), ``table_angle_deg`` and optional
    ``category``. The lightings come from the simulation.

    Raises
    ------
    InputError
        Naming the file and the key: missing, of the wrong type, an unknown catalog id, a
        pose that is not rigid, a category outside the known ones.
    """
    data = load_yaml(path)
    angle = require(data, "table_angle_deg", float, path)
    entries = require(data, "objects", list, path)
    objects = []
    for k, entry in enumerate(entries):
        where = f"objects[{k}]"
        object_id = require(entry, "id", str, path, where=where)
        try:
            item = catalog_item(object_id)
        except TranspecError as error:
            raise InputError(path, f"{where}.id: {error}") from None
        for key, expected in (("name", item.object.name), ("material", item.kind)):
            if key in entry and entry[key] != expected:
                raise InputError(path, f"{where}.{key}: catalog object {object_id} is "
                                       f"{expected!r}, not {entry[key]!r}")
        pose = require(entry, "pose_wcs", (4, 4), path, where=where)
        try:
            objects.append(item.object.placed(pose))
        except TranspecError as error:
            raise InputError(path, f"{where}.pose_wcs: {error}") from None
    category = data.get("category") or {}
    if category and (not isinstance(category, dict)
                     or category.get("top") not in TOP_CATEGORIES
                     or category.get("sub") not in SUB_CATEGORIES):
        raise InputError(path, f"category: expected {{top: {'|'.join(TOP_CATEGORIES)}, "
                               f"sub: {'|'.join(SUB_CATEGORIES)}}}, got {category!r}")
    return Scene(id=scene_id, objects=objects, background=make_background(config),
                 table_angle_deg=angle, category=dict(category),
                 lightings=[int(k) for k in lightings])


def _xyz(points: np.ndarray) -> dict[str, np.ndarray]:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}


def _folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path
