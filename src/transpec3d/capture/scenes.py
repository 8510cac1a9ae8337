"""The scenes of a capture: which data-set scenes its ``scenes/<id>/scene.yaml`` files make.

Several table angles from one thermal scan: ``scene.yaml`` may list
``captures: [{table_angle_deg: 31.4, lightings: [0, 1], images: sensor2}, {table_angle_deg:
61.4, lightings: [0, 1], images: sensor2_b, sensor2_cloud: cloud_b.ply, camera3:
camera3_b.png}]``; each entry becomes the data-set scene ``<id>_a<jj>`` (jj = its position,
two digits) with the same objects. Without ``captures`` the scene's own ``table_angle_deg``,
``lightings`` (default: every ``sensor2/left_<kk>.png``), ``sensor2/``,
``sensor2_cloud.ply`` and ``camera3.png`` make the data-set scene ``<id>``. Every path in
``scene.yaml`` is relative to the scene folder and must stay inside it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from transpec3d.capture.layout import (
    CAMERA3_IMAGE,
    LEFT_IMAGE,
    SCENE_FILE,
    SCENES_DIR,
    SENSOR2_CLOUD,
    SENSOR2_IMAGES,
)
from transpec3d.errors import InputError
from transpec3d.io.yamlio import load_yaml, optional, require

_UNKNOWN_CATEGORY = {"top": "unknown", "sub": "unknown"}


@dataclass(frozen=True)
class SceneJob:
    """One data-set scene to make: which files of which capture scene, at which angle.

    Attributes
    ----------
    scene_id : str
        Id of the data-set scene (``<source_id>`` or ``<source_id>_a<jj>``).
    source_id : str
        The capture scene's folder name under ``scenes/``.
    table_angle_deg : float
        Table angle of the sensor2 images (degrees).
    lightings : tuple of int
        Lighting indices 0..99.
    images_dir : str
        Folder of the raw sensor2 images, relative to the scene folder.
    sensor2_cloud, camera3_image : str or None
        Optional files relative to the scene folder (they may be absent).
    objects : tuple of dict
        ``id``, ``name`` and ``material`` of every object.
    category : dict or None
        ``top`` and ``sub`` category as given.
    """

    scene_id: str
    source_id: str
    table_angle_deg: float
    lightings: tuple
    images_dir: str
    sensor2_cloud: str | None
    camera3_image: str | None
    objects: tuple
    category: dict | None

    def describe(self) -> dict:
        """The manifest fields this job fixes (compared on resume)."""
        category = (dict(_UNKNOWN_CATEGORY) if not isinstance(self.category, dict) else
                    {key: str(self.category.get(key, "unknown")) for key in ("top", "sub")})
        return {"category": category, "objects": [dict(o) for o in self.objects],
                "lightings": list(self.lightings), "table_angle_deg": float(self.table_angle_deg)}


def scene_jobs(capture_dir: str | os.PathLike) -> list[SceneJob]:
    """The data-set scenes of a capture, sorted by id (see the module docstring).

    Parameters
    ----------
    capture_dir : str or os.PathLike

    Returns
    -------
    list of SceneJob

    Raises
    ------
    InputError
        No ``scenes`` folder or no scene in it, a malformed ``scene.yaml`` (naming it and
        the key), a path in it leaving the scene folder, two captures making one scene id.

    Examples
    --------
    >>> import tempfile
    >>> from transpec3d.io.yamlio import save_yaml
    >>> root = Path(tempfile.mkdtemp())
    >>> (root / "scenes" / "s0").mkdir(parents=True)
    >>> save_yaml(root / "scenes" / "s0" / "scene.yaml", {"objects": [{"id": "ball"}],
    ...     "captures": [{"table_angle_deg": 30, "lightings": [0]},
    ...                  {"table_angle_deg": 45, "lightings": [0, 1], "images": "sensor2_b"}]})
    >>> [(job.scene_id, job.table_angle_deg, job.images_dir) for job in scene_jobs(root)]
    [('s0_a00', 30.0, 'sensor2'), ('s0_a01', 45.0, 'sensor2_b')]
    """
    scenes_root = Path(capture_dir) / SCENES_DIR
    if not scenes_root.is_dir():
        raise InputError(scenes_root, "no scenes folder in the capture")
    jobs = []
    for folder in sorted(p for p in scenes_root.iterdir() if p.is_dir()):
        if folder.name.startswith("."):
            raise InputError(folder, "a scene folder name must not start with '.'")
        jobs.extend(jobs_of_scene(folder))
    if not jobs:
        raise InputError(scenes_root, f"the capture has no scenes ({SCENES_DIR}/<id>/{SCENE_FILE})")
    ids = [job.scene_id for job in jobs]
    clash = sorted({i for i in ids if ids.count(i) > 1})
    if clash:
        raise InputError(scenes_root, f"two captures make the data-set scene {clash[0]!r}")
    return sorted(jobs, key=lambda job: job.scene_id)


def jobs_of_scene(folder: Path, config: dict | None = None) -> list[SceneJob]:
    """The data-set scenes of one capture scene folder (see :func:`scene_jobs`); `config` is
    its ``scene.yaml`` when the caller has loaded it already (read here otherwise).

    Raises
    ------
    InputError
        A missing or malformed ``scene.yaml``, naming it and the key.
    """
    path = folder / SCENE_FILE
    if config is None:
        config = load_yaml(path)
    objects = config.get("objects") or []
    if not isinstance(objects, list) or not all(isinstance(o, dict) and "id" in o for o in objects):
        raise InputError(path, "objects: expected a list of mappings with at least an id")
    objects = tuple({"id": str(o["id"]), "name": str(o.get("name", o["id"])),
                     "material": str(o.get("material", "unknown"))} for o in objects)
    category = config.get("category")
    if category is not None and not isinstance(category, dict):
        raise InputError(path, "category: expected a mapping with top and sub")
    captures = config.get("captures")
    if captures is None:
        angle = require(config, "table_angle_deg", float, path, finite=True)
        lightings = _lightings(config, path, folder / SENSOR2_IMAGES, "")
        return [SceneJob(folder.name, folder.name, angle, lightings, SENSOR2_IMAGES,
                         SENSOR2_CLOUD, CAMERA3_IMAGE, objects, category)]
    if not isinstance(captures, list) or not captures:
        raise InputError(path, "captures: expected a non-empty list of mappings")
    jobs = []
    for j, capture in enumerate(captures):
        where = f"captures[{j}]"
        if not isinstance(capture, dict):
            raise InputError(path, f"{where}: expected a mapping")
        angle = require(capture, "table_angle_deg", float, path, where=where, finite=True)
        images = _inside(folder, capture, "images", SENSOR2_IMAGES, path, where)
        lightings = _lightings(capture, path, folder / images, where)
        scene_id = folder.name if len(captures) == 1 else f"{folder.name}_a{j:02d}"
        jobs.append(SceneJob(scene_id, folder.name, angle, lightings, images,
                             _inside(folder, capture, "sensor2_cloud", None, path, where),
                             _inside(folder, capture, "camera3", None, path, where),
                             objects, category))
    return jobs


def _inside(folder: Path, capture: dict, key: str, default, path: Path, where: str):
    """``capture[key]``, a path relative to the scene folder that stays inside it."""
    value = optional(capture, key, str, path, default, where=where)
    if value is None:
        return None
    resolved = (folder / value).resolve()
    if Path(value).is_absolute() or not resolved.is_relative_to(folder.resolve()):
        raise InputError(path, f"{where}.{key}: {value!r} must be a path inside the scene "
                               "folder")
    return value


def _lightings(config: dict, path: Path, images: Path, where: str) -> tuple:
    if "lightings" in config:
        values = require(config, "lightings", list, path, where=where)
        if not values or not all(isinstance(k, int) and not isinstance(k, bool) and 0 <= k < 100
                                 for k in values):
            raise InputError(path, f"{where + '.' if where else ''}lightings: expected a list of "
                                   "integers 0..99")
        return tuple(values)
    found = sorted(int(m.group(1)) for p in images.glob("left_*.png")
                   if (m := LEFT_IMAGE.fullmatch(p.name)))
    if not found:
        raise InputError(images, "no sensor2 images left_<kk>.png here")
    return tuple(found)
