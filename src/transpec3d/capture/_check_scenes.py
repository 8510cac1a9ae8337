"""The checks of ``scenes/`` for :mod:`transpec3d.capture.check`: each scene folder's
scene.yaml, materials, files and table angle, and data-set scene names made twice."""

from __future__ import annotations

import difflib
import os
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from transpec3d.capture import layout
from transpec3d.capture._check_clouds import check_sensor1
from transpec3d.capture._check_images import check_images
from transpec3d.capture._check_keys import (
    CAPTURE_ENTRY_KEYS,
    OBJECT_KEYS,
    SCENE_KEYS,
    check_keys,
)
from transpec3d.capture._findings import ERROR, WARNING, Findings, extra_files
from transpec3d.capture.scenes import jobs_of_scene
from transpec3d.io.ply import check_ply
from transpec3d.io.yamlio import load_yaml

#: sensor2 looks at the side sensor1 scanned only within this of the rig's Δα (degrees).
MAX_TURN_FROM_DELTA_ALPHA_DEG = 90.0


def check_scenes(findings: Findings, rig, known_materials: set) -> list:
    """Record the problems of ``scenes/`` in `findings`.

    Returns
    -------
    list of SceneJob
        The data-set scenes of the scene folders whose scene.yaml could be read, sorted by id:
        without errors, those :func:`transpec3d.capture.scenes.scene_jobs` gives.
    """
    scenes = findings.root / layout.SCENES_DIR
    if not scenes.is_dir():
        findings.add(ERROR, scenes, None, "no scenes folder in the capture",
                     "add scenes/<id>/scene.yaml, sensor1.ply and sensor2/")
        return []
    folders = sorted(p for p in scenes.iterdir() if p.is_dir())
    if not folders:
        findings.add(ERROR, scenes, None, "the capture has no scenes",
                     "add scenes/<id>/scene.yaml, sensor1.ply and sensor2/")
    for entry in sorted(p for p in scenes.iterdir() if not p.is_dir()):
        findings.add(WARNING, entry, None, "not a scene folder, ignored",
                     "scenes/ holds one folder per scene")
    for folder in folders:
        if folder.name.startswith("."):
            findings.add(ERROR, folder, None, "a scene folder name must not start with '.'",
                         "rename it")

    def one_scene(folder):
        own = Findings(findings.root)
        return own, _check_scene(own, folder, rig, known_materials)

    ids = {}
    # scenes are independent and NumPy releases the GIL: a thread per core
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for own, jobs in pool.map(one_scene, [f for f in folders if not f.name.startswith(".")]):
            findings.problems.extend(own.problems)
            for job in jobs:
                ids.setdefault(job.scene_id, []).append(job)
    for scene_id, jobs in ids.items():
        if len(jobs) > 1:
            findings.add(ERROR, scenes, None, f"two captures make the data-set scene "
                                              f"{scene_id!r}", "rename one scene folder")
    return [jobs[0] for _, jobs in sorted(ids.items())]


_IMAGE_NAME = re.compile(r"(left|right)_(\d{2})\.png")


def _check_scene(findings: Findings, folder: Path, rig, known_materials: set) -> list:
    path = folder / layout.SCENE_FILE
    config = findings.attempt(load_yaml, path, hint="each scene needs scene.yaml")
    if config is None:
        return []
    check_keys(findings, config, SCENE_KEYS, path)
    objects = config.get("objects") if isinstance(config, dict) else None
    for i, item in enumerate(objects if isinstance(objects, list) else []):
        check_keys(findings, item, OBJECT_KEYS, path, f"objects[{i}]")
    for i, item in enumerate(config.get("captures") or []
                             if isinstance(config.get("captures"), list) else []):
        check_keys(findings, item, CAPTURE_ENTRY_KEYS, path, f"captures[{i}]")
    jobs = findings.attempt(jobs_of_scene, folder, config,
                            hint="see docs/design.md §6.1 for scene.yaml's keys")
    if jobs is None:  # the files scene.yaml does not name can still be checked
        check_sensor1(findings, folder / layout.SENSOR1_CLOUD, rig)
        images = folder / layout.SENSOR2_IMAGES
        found = sorted({int(m.group(2)) for p in images.glob("*.png")
                        if (m := _IMAGE_NAME.fullmatch(p.name))})
        check_images(findings, images, found, rig)
        return []
    _check_materials(findings, path, jobs[0].objects, known_materials)
    check_sensor1(findings, folder / layout.SENSOR1_CLOUD, rig)
    used = {layout.SCENE_FILE, layout.SENSOR1_CLOUD}
    for job in jobs:
        used.add(job.images_dir)
        check_images(findings, folder / job.images_dir, job.lightings, rig)
        for name in (job.sensor2_cloud, job.camera3_image):
            if name is not None:
                used.add(name)
        if job.sensor2_cloud is not None and (folder / job.sensor2_cloud).is_file():
            # header and size: the task reads the data itself, with the same reader
            findings.attempt(check_ply, folder / job.sensor2_cloud, properties=["x", "y", "z"],
                             hint="sensor2's cloud: x y z in mm, frame s")
        if rig is not None:
            _check_table_angle(findings, path, job, rig)
    extra_files(findings, folder, used)
    return jobs


def _check_materials(findings: Findings, path: Path, objects, known_materials: set) -> None:
    if not objects:
        findings.add(WARNING, path, "objects", "the scene does not say what it holds",
                     "list its objects with their materials; annotate --mask-occluders auto "
                     "masks a scene that does not")
    for i, item in enumerate(objects):
        material = item["material"]
        if material == "unknown":
            findings.add(WARNING, path, f"objects[{i}].material", "not given",
                         f"one of {', '.join(sorted(known_materials))}; without it "
                         "--mask-occluders auto masks the scene")
        elif material not in known_materials:
            close = difflib.get_close_matches(material, sorted(known_materials), n=1)
            findings.add(WARNING, path, f"objects[{i}].material",
                         f"{material!r} is not in the material table",
                         f"did you mean {close[0]}?" if close else
                         f"one of {', '.join(sorted(known_materials))}")


def _check_table_angle(findings: Findings, path: Path, job, rig) -> None:
    turn = (job.table_angle_deg - rig.delta_alpha_deg + 180.0) % 360.0 - 180.0
    if abs(turn) >= MAX_TURN_FROM_DELTA_ALPHA_DEG:
        key = "table_angle_deg" if job.scene_id == job.source_id else "captures"
        findings.add(ERROR, path, key,
                     f"{job.table_angle_deg:g}° is {abs(turn):.0f}° from the rig's "
                     f"Δα {rig.delta_alpha_deg:g}°: sensor2 looks at the side sensor1 did not "
                     "scan", f"within ±{MAX_TURN_FROM_DELTA_ALPHA_DEG:g}° of Δα")
