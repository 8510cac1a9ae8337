"""``transpec3d annotate``: a capture directory and a rig file in, a stereo data set out.

Every scene of ``CAPTURE/scenes/`` becomes one or more data-set scenes, computed in
parallel processes by the pure :func:`transpec3d.annotate.scene.annotate_scene` and written by
:func:`transpec3d.annotate.scene_files.write_scene_outputs`.

The batch is **atomic** and **resumable**: a worker writes each scene into a hidden
temporary folder ``scenes/.partial-<id>-<pid>``; this process then records the scene in
``dataset.json`` (rewritten atomically, scenes sorted by id; the scenes that finish while a
rewrite waits go into the next one, see :class:`~transpec3d.pipeline._resume.SceneRecorder`)
and only then renames the folder into place, so every scene folder in place has its manifest
entry. A rerun keeps the scenes an earlier run finished (:mod:`transpec3d.pipeline._resume`).
An interrupted run (KeyboardInterrupt or any other exception) stops its workers
(:mod:`transpec3d.pipeline._pool`) and removes its temporary folders; every run first removes
those a killed run left behind.

The capture is read by :mod:`transpec3d.capture` (one data-set scene per sensor2 capture,
see :mod:`transpec3d.capture.scenes`).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from transpec3d.annotate.params import AnnotateParams
from transpec3d.annotate.scene import annotate_scene
from transpec3d.annotate.scene_files import write_scene_outputs
from transpec3d.annotate.uncertainty import uncertainty_summary
from transpec3d.capture.scene import read_scene
from transpec3d.capture.scenes import SceneJob
from transpec3d.capture.settings import CaptureSettings, read_capture_settings
from transpec3d.dataset.layout import CLOUD_FILES, Manifest, SceneEntry, scene_dir, sha256_file
from transpec3d.errors import InputError, OutputError, ParameterError
from transpec3d.io.atomic import write_bytes_atomic
from transpec3d.io.outdir import output_errors, refuse_overlap
from transpec3d.pipeline.check import refuse_unsound_capture
from transpec3d.pipeline._pool import Placement, refuse_unusable_scheduler, run_tasks, \
    scheduler_address, start_fork_server, worker_count
from transpec3d.pipeline._resume import SceneRecorder, reusable_entries
from transpec3d.pipeline.annotate_summary import (
    LRCheck,
    ObjectCoverage,
    base_distance_notes,
    lr_checks,
    object_coverage,
    uncertainty_notes,
    withheld_warnings,
)
from transpec3d.rig.model import Rig
from transpec3d.rig.rigfile import load_rig

RIG_FILE = "rig.yaml"
_PARTIAL_PREFIX = ".partial-"
_REPLACED_PREFIX = ".replaced-"
@dataclass
class AnnotateResult:
    """What :func:`annotate_capture` did.

    Attributes
    ----------
    dataset : Path
    annotated, skipped : list of str
        Scene ids computed in this run / kept from an earlier run.
    seconds : dict
        Seconds per stage summed over the annotated scenes (``read``, ``transform``,
        ``tmrp_left``, ``tmrp_right``, ``rectify``, ``write`` ...); ``wall`` is the whole run.
    parameters : dict
        The manifest's ``parameters``.
    coverage : list of ObjectCoverage
        Per scene of the data set (annotated or kept), sorted by id: how much of its
        object pixels got ground truth and how much the occluder mask withheld.
    coverage_total : ObjectCoverage or None
        The same summed over the scenes (``scene == "all"``).
    warnings : list of str
        One per scene whose occluder mask withheld more than
        :data:`~transpec3d.pipeline.annotate_summary.WITHHELD_WARNING_SHARE` of its object
        pixels: why, and what would help.
    notes : list of str
        Summary lines on the mask as a whole
        (:func:`~transpec3d.pipeline.annotate_summary.base_distance_notes`).
    lr_check : list of LRCheck
        Per scene of the data set, sorted by id: the left-right self-check.
    lr_check_total : LRCheck or None
        The same summed over the scenes (``scene == "all"``).
    placement : Placement
        Where the scenes annotated in this run ran (scheduler, dashboard, scenes per worker).
    """

    dataset: Path
    annotated: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    coverage: list = field(default_factory=list)
    coverage_total: ObjectCoverage | None = None
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    lr_check: list = field(default_factory=list)
    lr_check_total: LRCheck | None = None
    placement: Placement = field(default_factory=Placement)


def annotate_capture(capture_dir, rig_path, out_dir, params: AnnotateParams | None = None, *,
                     workers: int | None = None, scheduler: str | None = None, progress=None,
                     class_masks=None, background=None) -> AnnotateResult:
    """Annotate every scene of a capture into a data set.

    Parameters
    ----------
    capture_dir : path
        Capture directory (docs/design.md §6.1).
    rig_path : path
        Rig file from ``transpec3d calibrate``; copied to ``out_dir/rig.yaml``.
    out_dir : path
        Data-set directory (created; an earlier run's results are reused where valid).
    params : AnnotateParams, optional
        The annotation's parameters (checked when built); default ``AnnotateParams()``.
    workers : int, optional
        Worker processes; default ``os.cpu_count()``; 1 runs in this process. Workers come
        from a fork server (a fresh interpreter), so a script that calls this with several
        workers needs the usual ``if __name__ == "__main__":`` guard.
    scheduler : str, optional
        None or ``"local"``: the local pool of `workers`; ``"dask-local:N"`` (N worker
        processes) or ``"tcp://host:port"`` (a running ``dask scheduler``): Dask, one task
        per capture scene, on workers that see `capture_dir` and `out_dir` under the same
        paths. The data set is the same either way.
    progress : callable, optional
        ``progress(stage, done, total)``: once before the work starts and after each
        scene (``"kept <id>"`` for one an earlier run finished, ``"annotated <id>"``), with
        the number of scenes finished out of all.
    class_masks : path, optional
        Folder with ``<scene id>/materials.png`` (8-bit material codes in the rectified left
        view, e.g. the simulator's ``truth/scenes``), copied to ``materials0.png``.
    background : None, str or dict, optional
        Overrides ``capture.yaml``'s ``background`` (same forms).
    Returns
    -------
    AnnotateResult

    Raises
    ------
    InputError
        Missing or malformed capture files, rig file or class masks.
    ParameterError
        `workers` below 1, or given with a Dask `scheduler`; a malformed `scheduler` (all
        before anything is read or written); Dask not installed, its scheduler out of reach.
    """
    start = time.perf_counter()
    annotate_params = AnnotateParams() if params is None else params
    scheduler = scheduler_address(scheduler)
    if scheduler is not None and workers is not None:
        raise ParameterError("workers", f"does not go with the Dask scheduler {scheduler} "
                                        "(its workers are the scheduler's)")
    workers = worker_count(workers)
    refuse_unusable_scheduler(scheduler)
    if scheduler is None and workers > 1:
        # the pool's fork server imports this module (a second of CPU) while the capture is
        # checked; it writes nothing
        start_fork_server(__name__)
    jobs = refuse_unsound_capture(capture_dir, rig_path, purpose="annotate").jobs
    settings = read_capture_settings(capture_dir, background)
    rig_path = Path(rig_path)
    rig = load_rig(rig_path)
    if settings.camera3 is not None and rig.camera3 is None:
        rig = replace(rig, camera3=settings.camera3)
    class_root = None if class_masks is None else Path(class_masks)
    if class_root is not None and not class_root.is_dir():
        raise InputError(class_root, "class-mask folder not found")

    out = Path(out_dir)
    refuse_overlap(out, [settings.root])
    _refuse_links(out, jobs)
    with output_errors(out):  # a full disk or a read-only folder is the user's to fix
        (out / "scenes").mkdir(parents=True, exist_ok=True)
        _remove_leftovers(out / "scenes")
        write_bytes_atomic(out / RIG_FILE, rig_path.read_bytes())
    rig_sha = sha256_file(out / RIG_FILE)
    parameters = _manifest_parameters(annotate_params, settings, class_root)
    manifest = Manifest(parameters=parameters, rig={"file": RIG_FILE, "sha256": rig_sha})

    reusable = reusable_entries(out, manifest, jobs)
    result = AnnotateResult(dataset=out, parameters=parameters)
    result.skipped = sorted(reusable)
    todo = [job for job in jobs if job.scene_id not in reusable]
    total = len(jobs)
    done = 0
    for scene_id in result.skipped:
        done += 1
        if progress is not None:
            progress(f"kept {scene_id}", done, total)
    with output_errors(out):
        recorder = SceneRecorder(out, manifest, reusable, _move_into_place)
    if progress is not None:
        progress(f"annotating {len(todo)} scene(s)", done, total)

    # absolute paths: a Dask worker's working folder is its own
    task = _SceneTask(replace(settings, root=settings.root.absolute()), rig, rig_sha,
                      annotate_params, None if class_root is None else class_root.absolute(),
                      out.absolute())
    shared = [task.settings.root, task.out / "scenes"]
    try:
        with output_errors(out), contextlib.closing(run_tasks(
                task, todo, workers, preload=__name__, prepare=compile_kernels,
                scheduler=scheduler, placement=result.placement,
                shared_paths=shared)) as finished:
            for entry, seconds, partial in finished:
                recorder.add(entry, partial)
                _add_seconds(result, seconds)
                result.annotated.append(entry.id)
                done += 1
                if progress is not None:
                    progress(f"annotated {entry.id}", done, total)
            recorder.flush()
    except BaseException:
        # The workers have stopped (closing the generator terminates them), so no one is
        # writing into the temporary folders any more.
        _remove_leftovers(out / "scenes")
        raise
    _remove_leftovers(out / "scenes")  # what a Dask worker that died mid-scene was writing
    result.annotated.sort()
    result.coverage, result.coverage_total = object_coverage(manifest.scenes)
    result.lr_check, result.lr_check_total = lr_checks(manifest.scenes)
    result.warnings = withheld_warnings(result.coverage, settings.sensor1_base_mm)
    result.notes = base_distance_notes(result.coverage_total, settings.sensor1_base_mm)
    result.notes += uncertainty_notes(manifest.scenes, rig.uncertainty is not None)
    result.seconds["wall"] = time.perf_counter() - start
    return result


def _add_seconds(result: AnnotateResult, seconds: dict) -> None:
    for stage, value in seconds.items():
        result.seconds[stage] = result.seconds.get(stage, 0.0) + value


# --- the batch -----------------------------------------------------------------------------

@dataclass(frozen=True)
class _SceneTask:
    """Everything a worker needs besides the job; pickled once per scene."""

    settings: CaptureSettings
    rig: Rig
    rig_sha: str
    params: AnnotateParams
    class_root: Path | None
    out: Path

    def __call__(self, job: SceneJob):
        seconds = {}
        clock = time.perf_counter()
        camera3 = self.rig.camera3
        inputs = read_scene(self.settings, job, self.class_root, self.rig.sensor2.raw_size,
                            camera3.size if camera3 is not None else None)
        seconds["read"] = time.perf_counter() - clock
        outputs = annotate_scene(
            inputs, self.rig, self.params, maps=_sensor2_maps(self.rig_sha, self.rig),
            undistortion_maps=(_sensor2_maps(self.rig_sha, self.rig, "undistorted")
                               if "undistorted" in self.params.images else None))
        seconds.update(outputs.stats["seconds"])
        clock = time.perf_counter()
        scenes = self.out / "scenes"
        partial = scenes / f"{_PARTIAL_PREFIX}{job.scene_id}-{os.getpid()}"
        if partial.exists():
            shutil.rmtree(partial)
        files = write_scene_outputs(outputs, partial)
        seconds["write"] = time.perf_counter() - clock
        described = job.describe()
        entry = SceneEntry(
            id=job.scene_id, split=None, category=described["category"],
            objects=described["objects"], lightings=described["lightings"],
            table_angle_deg=described["table_angle_deg"], image_size=outputs.image_size,
            density=round(outputs.density, 6), files=files,
            object_pixels=outputs.object_pixels,
            withheld_pixels=outputs.stats["pixels_withheld_left"],
            lr_disagreeing_pixels=outputs.stats["pixels_lr_disagreeing_left"],
            images=list(self.params.images),
            resolutions=list(self.params.resolutions),
            clouds=list(CLOUD_FILES) if self.params.clouds else None,
            uncertainty=(None if outputs.uncertainty is None else uncertainty_summary(
                outputs.uncertainty.total(), outputs.uncertainty.sources)),
        )
        return entry, seconds, partial


_MAPS_CACHE: dict = {}


def _sensor2_maps(rig_sha: str, rig: Rig, kind: str = "rectified"):
    """Rectification (or, for ``kind='undistorted'``, undistortion) maps of the rig,
    computed once per process; fixed point, which remaps faster to the same images."""
    if (rig_sha, kind) not in _MAPS_CACHE:
        import cv2

        from transpec3d.stereo.rectify import rectification_maps, undistortion_maps
        if any(key[0] != rig_sha for key in _MAPS_CACHE):
            _MAPS_CACHE.clear()
        build = undistortion_maps if kind == "undistorted" else rectification_maps
        _MAPS_CACHE[rig_sha, kind] = build(rig.sensor2, map_type=cv2.CV_16SC2)
    return _MAPS_CACHE[rig_sha, kind]


def compile_kernels() -> None:
    """Run TMRP and the occluder test once on a tiny cloud, which compiles their kernels
    into numba's cache.

    Without this, on a fresh installation every worker process would compile them itself
    (tens of seconds each, in parallel).
    """
    from transpec3d.annotate.occlusion import hidden_by_unmeasured, sensor1_coverage
    from transpec3d.raster.tmrp import tmrp

    rx, ry = np.meshgrid(np.arange(3), np.arange(3))
    index = np.column_stack([rx.ravel(), ry.ravel()])
    tmrp(index.astype(float), np.ones(9), index, (4, 4), "max")
    # a plane 100 mm before a pinhole raster with f = 100 px: x = rx, y = ry
    points = np.column_stack([index, np.full(9, 100.0)]).astype(float)
    coverage = sensor1_coverage(points, index, 10.0)
    hidden_by_unmeasured(points, np.zeros(3), coverage, np.eye(4))


def _refuse_links(out: Path, jobs: list[SceneJob]) -> None:
    """Refuse, before writing, scene folders (or ``scenes/``) that are symbolic links."""
    for path in [out / "scenes"] + [scene_dir(out, job.scene_id) for job in jobs]:
        if path.is_symlink():
            raise OutputError(path, "is a symbolic link; annotate never writes through or "
                                    "removes links: remove it first")


def _move_into_place(partial: Path, target: Path) -> None:
    """Rename the finished temporary folder onto the scene folder (replacing an old one)."""
    if target.is_symlink():
        raise OutputError(target, "is a symbolic link; annotate never replaces links")
    if target.exists():
        replaced = target.with_name(f"{_REPLACED_PREFIX}{target.name}-{os.getpid()}")
        os.replace(target, replaced)
        os.replace(partial, target)
        shutil.rmtree(replaced)
    else:
        os.replace(partial, target)


def _remove_leftovers(scenes: Path) -> None:
    """Delete temporary folders a killed run left behind."""
    for path in scenes.iterdir():
        if (path.is_dir() and not path.is_symlink()
                and path.name.startswith((_PARTIAL_PREFIX, _REPLACED_PREFIX))):
            shutil.rmtree(path)


# --- parameters ----------------------------------------------------------------------------

def _manifest_parameters(params: AnnotateParams, settings: CaptureSettings, class_root) -> dict:
    volume = None
    if settings.volume_wcs is not None:
        volume = {"min": [float(v) for v in settings.volume_wcs[0]],
                  "max": [float(v) for v in settings.volume_wcs[1]]}
    parameters = dict(params.to_dict())
    parameters.update(background=settings.background.to_dict(), measuring_volume_wcs=volume,
                      sensor1_base_mm=settings.sensor1_base_mm,
                      class_masks=class_root is not None)
    # The manifest stores JSON; compare like with like on resume.
    return json.loads(json.dumps(parameters))
