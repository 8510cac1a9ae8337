"""Calibrate a rig from a capture directory (docs/design.md §4.1-4.5, §6.1): `calibrate`.

Inputs (pinned names, all under the capture directory):

- ``capture.yaml``: ``format_version: 1``; ``specimens`` (``ball_diameter_mm``,
  ``hemisphere_diameter_mm``, ``hemisphere_centres_mm`` (4 × 3, they fix s0..s3),
  ``sphere_bar`` when bar scans exist); ``table`` (``specimen_angle_deg`` α_S, default the
  measured Δα; ``axis_scan_angles_deg`` optional, checked against the fitted angles;
  ``prism_steps`` optional, gives steps per degree, else ``steps_per_degree`` is taken as
  given); ``stereo_calibration`` (passed to
  :func:`transpec3d.pipeline._stereo_calibration.calibrate_from_capture`); optional
  ``calibration: {fit_threshold_mm: 0.25, apply_scale_factor: auto}``: the RANSAC inlier
  distance of every fit, and whether the sphere-bar scale factor is applied (``auto``:
  when it differs from 1 significantly (a t test at 0.27 %), see
  :func:`transpec3d.rig.scale.decide_scale`; ``always``; ``never``); optional
  ``table.angle_sigma_deg``, the table's angle repeatability (deg, default 0.0: unknown),
  copied into the rig's ``uncertainty`` section, and so is the optional
  ``sensor1.materials`` (per material kind ``noise_factor`` and ``bias_sigma_mm``, against
  the calibration specimens' coating).
- ``calibration/sensor2.yaml`` or ``calibration/stereo/left_NNN.png`` + ``right_NNN.png``;
- ``calibration/axis/sphere_NN.ply`` (≥ 3, sensor1, in turning order);
- ``calibration/angle/prism_0.ply``, ``prism_1.ply`` (sensor1);
- ``calibration/wcs/sensor1.ply`` (gt frame, α = 0) and ``sensor2.ply`` (s frame, α_S);
- optional ``calibration/spherebar/bar_NN.ply`` (sensor2) and ``calibration/camera3.yaml``
  (``K``, ``D``, ``size [W, H]``, ``T_s_to_cam3``).

Order: sensor2's calibration; the wcs in sensor1 (``T_wcs_to_gt``); the axis from the ball
centres (gt, then wcs); Δα from the prism faces about that axis; sensor2's scale factor from
the sphere bars (1.0 without them or when not applied); sensor2's hemisphere scan,
multiplied by the scale factor, gives the
specimen pose ``T_spec_to_s`` and ``T_wcs_to_s = T_spec_to_s · M(α_S)⁻¹``. Every fit's
residuals and the VDI/VDE 2634-2 style figures go into ``rig.residuals`` and the report.
Then the bootstrap (:mod:`transpec3d.rig.bootstrap`, :attr:`CalibrateParams.bootstrap`
replicates) gives ``rig.uncertainty``: sample rigs, and sensor1's noise along its rays from
its hemisphere fits' residuals (:func:`transpec3d.rig.bootstrap.sensor1_noise_mm`).
The capture's ``background`` and ``measuring_volume_wcs`` keys are not used here: the
specimen segmentation removes planes itself and the scans need no crop.

The steps' independent parts run on the local process pool
(:func:`transpec3d.pipeline._pool.run_tasks`, one worker per core), whose fork server is
started first and imports while the capture is checked and read: the checkerboard pairs'
corner searches first, then every scan's fit (sensor2's hemisphere scan at scale 1, the
sphere bars, sensor1's hemisphere scan, the prism, the balls); sensor2 is calibrated here
once the last pair is in, while the workers fit. The steps then take their fits in the
order above, so an input error is the one the sequential order would meet first.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

from transpec3d.capture.layout import (
    ANGLE_DIR,
    AXIS_DIR,
    BAR_SCAN,
    CALIBRATION_DIR,
    CAPTURE_FILE,
    SCENES_DIR,
    SPHERE_SCAN,
    SPHEREBAR_DIR,
    WCS_DIR,
)
from transpec3d.capture.scans import numbered_scans, read_scan
from transpec3d.capture.settings import read_capture_settings
from transpec3d.errors import InputError, ParameterError, TranspecError
from transpec3d.geometry.frame import PAIR_NAMES
from transpec3d.geometry.transform import invert_transform
from transpec3d.io.outdir import check_output_file, output_errors
from transpec3d.io.yamlio import require
from transpec3d.pipeline._pool import run_tasks, start_default_pool, worker_count
from transpec3d.pipeline._stereo_calibration import (
    checkerboard_setup,
    run_job,
    value_or_raise,
)
from transpec3d.pipeline.check import refuse_unsound_capture
from transpec3d.rig import characterise
from transpec3d.rig.angle import prism_faces, rotary_angle_deg, signed_angle_about
from transpec3d.rig.axis import MIN_AXIS_SCANS, AxisFit, ball_fit, turning_axis
from transpec3d.rig.bootstrap import BootstrapInputs, bootstrap_samples, sensor1_noise_mm
from transpec3d.rig.chain import T_wcs_to_s_from_specimen
from transpec3d.rig.model import Rig, RigUncertainty, TurningAxis
from transpec3d.rig.rigfile import save_rig
from transpec3d.rig.scale import SphereBarFit, decide_scale, fit_scale_model, fit_sphere_bar
from transpec3d.rig.wcs import WcsFit, fit_wcs

#: Bootstrap replicates by default: the spread of Δα, the axis and the translations settles
#: to within ~15 % (the standard error of a standard deviation from n samples is
#: 1/sqrt(2n)), and the replicates cost well under a second together.
DEFAULT_BOOTSTRAP = 32
#: The module the pool's fork server imports (the jobs' functions are this module's).
_POOL_PRELOAD = "transpec3d.pipeline.calibrate"


@dataclass(frozen=True)
class CalibrateParams:
    """How :func:`calibrate_capture` estimates the rig's uncertainty, checked when built.

    Attributes
    ----------
    bootstrap : int
        Bootstrap replicates of the calibration stored as sample rigs in
        ``rig.uncertainty`` (:mod:`transpec3d.rig.bootstrap`); 0 stores none (the section
        then has sensor1's noise only).
    seed : int
        Seed of the resampling.

    Raises
    ------
    ParameterError
        A negative or non-integer count, naming the parameter.

    Examples
    --------
    >>> CalibrateParams().bootstrap
    32
    >>> CalibrateParams(bootstrap=-1)
    Traceback (most recent call last):
    ...
    transpec3d.errors.ParameterError: bootstrap: must be an integer >= 0, got -1
    """

    bootstrap: int = DEFAULT_BOOTSTRAP
    seed: int = 0

    def __post_init__(self):
        for name in ("bootstrap", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ParameterError(name, f"must be an integer >= 0, got {value!r}")


@dataclass(frozen=True)
class ReportTable:
    """One table of the calibration report: a title, column names and rows of cells."""

    title: str
    columns: tuple[str, ...]
    rows: list[tuple] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The calibrated rig and the report tables that describe how well it fits."""

    rig: Rig
    tables: list[ReportTable]


class _StepProgress:
    """The ``progress(stage, done, total)`` reports of one calibration: one unit per
    checkerboard pair (their corner detection takes most of the time), one per step."""

    def __init__(self, progress: Callable[[str, int, int | None], None] | None, steps: int):
        self._progress = progress
        self._steps = steps
        self._started = 0
        self._pairs: int | None = None
        self._pairs_done = 0

    def step(self, stage: str) -> None:
        """Report that `stage` starts (every step before it has finished)."""
        self._send(stage, self._started)
        self._started += 1

    def pairs(self, stage: str, done: int, total: int | None) -> None:
        """Forward the corner detection's reports (in the first step)."""
        self._pairs, self._pairs_done = total, done
        self._send(stage, self._started - 1)

    def finish(self) -> None:
        self._send("calibrated", self._started)

    def _send(self, stage: str, steps_finished: int) -> None:
        if self._progress is None:
            return
        pairs = self._pairs or 0
        done = (self._pairs_done if steps_finished == 0 else pairs) + steps_finished
        total = None if self._pairs is None and steps_finished == 0 else pairs + self._steps
        self._progress(stage, done, total)


def calibrate_capture(capture_dir: str | os.PathLike, *,
                      progress: Callable[[str, int, int | None], None] | None = None,
                      out: str | os.PathLike | None = None,
                      params: CalibrateParams | None = None) -> CalibrationResult:
    """Calibrate the rig of a capture directory.

    Parameters
    ----------
    capture_dir : str or os.PathLike
        Capture directory (layout in the module docstring).
    progress : callable, optional
        ``progress(stage, done, total)`` before each step and each checkerboard pair's
        corner detection, counting one unit per pair and per step, and once at the end
        with ``done == total``.
    out : str or os.PathLike, optional
        Where to write the rig file (atomically); nothing is written without it.
    params : CalibrateParams, optional
        The bootstrap's replicates and seed; default ``CalibrateParams()``.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        A missing or inconsistent input, naming the file and what to do (every one that
        :mod:`transpec3d.capture.check` finds, before anything is computed).
    """
    params = CalibrateParams() if params is None else params
    # the pool's fork server imports this module's dependencies while the capture is read
    start_default_pool(_POOL_PRELOAD)
    root = Path(capture_dir)
    calibration = root / CALIBRATION_DIR
    # before the checks and the calibration, which takes a while; of a missing capture the
    # checks say so
    if out is not None and root.is_dir():
        check_output_file(out, [root / CAPTURE_FILE, calibration, root / SCENES_DIR])
    refuse_unsound_capture(root, purpose="calibrate")
    settings = read_capture_settings(root)
    bar_paths = numbered_scans(calibration / SPHEREBAR_DIR, BAR_SCAN)
    steps = _StepProgress(progress, 6 + bool(bar_paths) + (out is not None))
    say = steps.step
    capture_path = settings.path
    specimens = settings.calibration_specimens()
    table = settings.table
    threshold = settings.fit_threshold_mm

    say("sensor2 stereo calibration")
    stereo_given, setup = checkerboard_setup(root, settings.stereo_calibration)
    nominal = require(specimens, "hemisphere_centres_mm", (4, 3), capture_path, where="specimens")
    hemisphere = require(specimens, "hemisphere_diameter_mm", float, capture_path,
                         where="specimens")
    ball = require(specimens, "ball_diameter_mm", float, capture_path, where="specimens")
    ball_paths = _ball_scans(calibration / AXIS_DIR)
    bar_setting = _sphere_bar_setting(specimens, capture_path) if bar_paths else None
    fits = _specimen_fits(calibration, nominal, hemisphere, threshold, ball, ball_paths,
                          bar_paths, bar_setting)
    (stereo, stereo_report), fitted = _run_in_parallel(setup, stereo_given, fits, steps.pairs)

    say("wcs from sensor1's hemisphere scan")
    wcs_gt, points_gt = value_or_raise(fitted["wcs sensor1"])
    T_wcs_to_gt = wcs_gt.T_spec_to_sensor  # the specimen at table angle 0 defines the wcs

    say("turning axis from the ball scans")
    balls = [value_or_raise(fitted[f"ball {index}"]) for index in range(len(ball_paths))]
    axis_fit = turning_axis(np.array([b.centre for b in balls]))
    T_gt_to_wcs = invert_transform(T_wcs_to_gt)  # the rig is being built: no Rig yet
    axis_point, axis_direction = axis_fit.transformed(T_gt_to_wcs)
    axis_angles = _axis_angle_check(axis_fit, balls, table, capture_path)

    say("rotary angle from the prism scans")
    faces, prism_scans = value_or_raise(fitted["prism"])
    delta_alpha = rotary_angle_deg(faces[0].normal, faces[1].normal, axis_fit.direction)
    steps_per_degree = _steps_per_degree(table, delta_alpha, capture_path)

    if bar_paths:
        say(f"sensor2 scale from {len(bar_paths)} sphere-bar scans")
    bars = [value_or_raise(fitted[f"bar {index}"]) for index in range(len(bar_paths))]
    decision = decide_scale([bar.scale for bar in bars], settings.scale_policy) \
        if bars else None
    scale_factor = decision.factor if bars else 1.0

    say("wcs from sensor2's hemisphere scan")
    specimen_angle = (require(table, "specimen_angle_deg", float, capture_path, where="table")
                      if "specimen_angle_deg" in table else delta_alpha)
    # fitted beside the others at scale 1, the usual case; fitted again if a factor applies
    wcs_s, points_s = (value_or_raise(fitted["wcs sensor2"]) if scale_factor == 1.0 else
                       _fit_wcs_file(calibration / WCS_DIR / "sensor2.ply", nominal, hemisphere,
                                     threshold, scale=scale_factor))
    T_wcs_to_s = T_wcs_to_s_from_specimen(wcs_s.T_spec_to_sensor, axis_point, axis_direction,
                                          specimen_angle)

    residuals = {
        "sensor2_calibration": _stereo_figures(stereo_report),
        "axis": _axis_figures(axis_fit, balls, ball, axis_angles),
        "rotary_angle": {"face_0": characterise.plane_figures(faces[0]),
                         "face_1": characterise.plane_figures(faces[1])},
        "wcs_sensor1": _wcs_figures(wcs_gt, hemisphere),
        "wcs_sensor2": _wcs_figures(wcs_s, hemisphere),
    }
    if bars:
        residuals["sphere_bar"] = characterise.sphere_bar_figures(
            bars, fit_scale_model(np.array([b.midpoint for b in bars]), [b.scale for b in bars]),
            decision, specimens["sphere_bar"]["diameters_mm"])
    rig = Rig(sensor2=stereo, axis=TurningAxis(point=axis_point, direction=axis_direction),
              delta_alpha_deg=delta_alpha, specimen_angle_deg=float(specimen_angle),
              T_wcs_to_gt=T_wcs_to_gt, T_wcs_to_s=T_wcs_to_s, scale_factor=scale_factor,
              steps_per_degree=steps_per_degree, camera3=settings.camera3, residuals=residuals)
    say(f"bootstrap, {params.bootstrap} replicates")
    inputs = BootstrapInputs(
        ball_centres_gt=np.array([b.centre for b in balls]),
        prism_faces=tuple((scan[face.inliers], face.normal)
                          for scan, face in zip(prism_scans, faces)),
        hemispheres_sensor1=_hemispheres(wcs_gt, points_gt),
        hemispheres_sensor2=_hemispheres(wcs_s, points_s), nominal_centres=nominal,
        bar_scales=tuple(bar.scale for bar in bars), scale_policy=settings.scale_policy,
        scale_factor=scale_factor,
        specimen_angle_deg=float(specimen_angle) if "specimen_angle_deg" in table else None,
        stereo=_stereo_linearisation(stereo, stereo_report),
        table_angle_sigma_deg=_table_angle_sigma(table, capture_path))
    rig = replace(rig, uncertainty=RigUncertainty(
        method="bootstrap",
        sensor1_noise_mm=sensor1_noise_mm(inputs.hemispheres_sensor1),
        table_angle_sigma_deg=inputs.table_angle_sigma_deg,
        sensor1_materials=settings.sensor1_materials,
        samples=bootstrap_samples(inputs, _raw_cameras(stereo), params.bootstrap,
                                  seed=params.seed)))
    if out is not None:
        say(f"writing {out}")
        with output_errors(out):
            save_rig(out, rig)
    steps.finish()
    return CalibrationResult(rig=rig, tables=_tables(rig, wcs_gt, wcs_s))


# --- inputs ----------------------------------------------------------------------------------

def _fit_wcs_file(path: Path, nominal, diameter, threshold,
                  scale: float = 1.0) -> tuple[WcsFit, np.ndarray]:
    """The wcs fit of a specimen scan, and the scan's points (mm, times `scale`)."""
    points = read_scan(path, "the four-hemisphere specimen scan") * scale
    try:
        return fit_wcs(points, nominal, diameter, fit_threshold=threshold), points
    except TranspecError as error:
        raise InputError(path, str(error)) from None


def _ball_scans(folder: Path) -> list[Path]:
    paths = numbered_scans(folder, SPHERE_SCAN)
    if len(paths) < MIN_AXIS_SCANS:
        raise InputError(folder, f"found {len(paths)} ball scans sphere_NN.ply, need at least "
                                 f"{MIN_AXIS_SCANS} (the paper uses 18, one per 20° of table turn)")
    return paths


def _fit_ball(path: Path, diameter: float, threshold: float, index: int):
    try:
        return ball_fit(read_scan(path, "a ball scan"), diameter, fit_threshold=threshold,
                        seed=index)
    except TranspecError as error:
        raise InputError(path, f"{error}; check specimens.ball_diameter_mm") from None


def _axis_angle_check(axis_fit: AxisFit, balls, table: dict, path: Path):
    """Fitted table angle of each ball position minus the nominal one (degrees), or None."""
    if "axis_scan_angles_deg" not in table:
        return None
    nominal = require(table, "axis_scan_angles_deg", (-1,), path, where="table")
    if len(nominal) != len(balls):
        raise InputError(path, f"table.axis_scan_angles_deg lists {len(nominal)} angles but "
                               f"there are {len(balls)} ball scans")
    offsets = [b.centre - axis_fit.point for b in balls]
    fitted = np.array([np.rad2deg(signed_angle_about(offsets[0], o, axis_fit.direction))
                       for o in offsets])
    return (fitted - (nominal - nominal[0]) + 180.0) % 360.0 - 180.0


def _steps_per_degree(table: dict, delta_alpha: float, path: Path) -> float | None:
    """Motor steps per degree: measured from ``prism_steps`` and Δα, else as given."""
    if table.get("prism_steps") is not None:
        return require(table, "prism_steps", float, path, where="table") / delta_alpha
    if table.get("steps_per_degree") is not None:
        return require(table, "steps_per_degree", float, path, where="table")
    return None


def _prism_faces(folder: Path, threshold: float):
    before = read_scan(folder / "prism_0.ply", "the prism scan with its face towards sensor1")
    after = read_scan(folder / "prism_1.ply", "the prism scan turned towards sensor2")
    try:
        return prism_faces(before, after, fit_threshold=threshold), (before, after)
    except TranspecError as error:
        raise InputError(folder, str(error)) from None


def _sphere_bar_setting(specimens: dict, capture_path: Path) -> tuple:
    """``(distance_mm, diameters_mm)`` of ``specimens.sphere_bar``."""
    bar = require(specimens, "sphere_bar", dict, capture_path, where="specimens")
    distance = require(bar, "distance_mm", float, capture_path, where="specimens.sphere_bar")
    diameters = require(bar, "diameters_mm", (2,), capture_path, where="specimens.sphere_bar")
    return distance, diameters


def _fit_bar(path: Path, distance: float, diameters, threshold: float,
             index: int) -> SphereBarFit:
    try:
        return fit_sphere_bar(read_scan(path, "a sphere-bar scan"), distance, diameters,
                              fit_threshold=threshold, seed=index)
    except TranspecError as error:
        raise InputError(path, f"{error}; check specimens.sphere_bar") from None


# --- the parallel part ---------------------------------------------------------------------------

def _specimen_fits(calibration: Path, nominal, hemisphere, threshold, ball, ball_paths,
                   bar_paths, bar_setting) -> list[tuple[str, partial]]:
    """The scans' fits as ``(key, fit)`` jobs for worker processes (partials of module
    functions pickle), the largest clouds first (they take longest, and the pool ends
    sooner when the small ones come last)."""
    wcs = calibration / WCS_DIR
    fits = [("wcs sensor2", partial(_fit_wcs_file, wcs / "sensor2.ply", nominal, hemisphere,
                                    threshold))]
    fits += [(f"bar {index}", partial(_fit_bar, path, *bar_setting, threshold, index))
             for index, path in enumerate(bar_paths)]
    fits += [("wcs sensor1", partial(_fit_wcs_file, wcs / "sensor1.ply", nominal, hemisphere,
                                     threshold)),
             ("prism", partial(_prism_faces, calibration / ANGLE_DIR, threshold))]
    fits += [(f"ball {index}", partial(_fit_ball, path, ball, threshold, index))
             for index, path in enumerate(ball_paths)]
    return fits


def _run_in_parallel(setup, stereo_given, fits: list, progress) -> tuple:
    """The stereo calibration, and the `fits`' outcomes by key.

    The checkerboard pairs' corner searches go first on the local process pool, then the
    scans' fits; once the last pair is in, this process calibrates sensor2 from them while
    the workers go on with the fits. A fit's InputError is its outcome (raised by the
    caller, in the order of the steps); the stereo calibration's is raised at once, as
    before any fit.
    """
    searches = () if setup is None else setup.searches
    jobs = [(f"pair {search.name}", search) for search in searches] + fits
    stereo, outcomes, pairs_done = stereo_given, {}, 0
    with closing(run_tasks(run_job, jobs, worker_count(None),
                           preload=_POOL_PRELOAD)) as finished:
        for key, outcome in finished:
            outcomes[key] = outcome
            if key.startswith("pair "):
                progress(f"checkerboard corners {key.removeprefix('pair ')}", pairs_done,
                         len(searches))
                pairs_done += 1
            if stereo is None and pairs_done == len(searches):
                stereo = setup.calibrate([value_or_raise(outcomes[f"pair {search.name}"])
                                          for search in searches], progress)
    return stereo, outcomes


# --- uncertainty -------------------------------------------------------------------------------

def _hemispheres(wcs: WcsFit, points: np.ndarray) -> tuple:
    return tuple((points[s.inliers], s.centre, s.radius) for s in wcs.spheres)


def _raw_cameras(stereo) -> tuple:
    return (stereo.K1, stereo.D1, stereo.K2, stereo.D2, stereo.R, stereo.T)


def _stereo_linearisation(stereo, report):
    """The checkerboard calibration linearised for its bootstrap; None for a given file."""
    if report.board is None:
        return None
    from transpec3d.stereo.bootstrap import linearise_stereo
    return linearise_stereo(report.board, *_raw_cameras(stereo))


def _table_angle_sigma(table: dict, path: Path) -> float:
    sigma = require(table, "angle_sigma_deg", float, path, where="table", finite=True) \
        if table.get("angle_sigma_deg") is not None else 0.0
    if sigma < 0:
        raise InputError(path, f"table.angle_sigma_deg: must be >= 0, got {sigma}")
    return sigma


# --- figures -----------------------------------------------------------------------------------

def _stereo_figures(report) -> dict:
    figures = {"source": report.source, "views_used": len(report.used),
               "views_rejected": len(report.rejected), "views_undetected": len(report.undetected),
               "focal_px": report.focal, "baseline_mm": report.baseline, "doffs_px": report.doffs}
    if report.rms is not None:
        figures["reprojection_rms_px"] = report.rms
    return figures


def _axis_figures(axis_fit: AxisFit, balls, ball_diameter, angle_errors) -> dict:
    figures = {"scans": len(balls), "circle_radius_mm": axis_fit.circle.radius,
               "circle_rms_mm": axis_fit.circle.rms,
               "circle_range_mm": axis_fit.circle.residual_range,
               "balls": characterise.spheres_summary(balls, ball_diameter)}
    if angle_errors is not None:
        figures["angle_error_max_abs_deg"] = float(np.max(np.abs(angle_errors)))
    return figures


def _wcs_figures(wcs: WcsFit, diameter: float) -> dict:
    errors = wcs.match.distances - wcs.match.nominal_distances
    return {"centre_distance_errors_mm": dict(zip(PAIR_NAMES, errors.tolist())),
            "centre_distance_rms_mm": wcs.match.rms_mismatch,
            "hemispheres": characterise.spheres_summary(wcs.spheres, diameter),
            "planes": [characterise.plane_figures(p) for p in wcs.planes]}


def _tables(rig: Rig, wcs_gt: WcsFit, wcs_s: WcsFit) -> list[ReportTable]:
    r = rig.residuals

    def um(value):
        return f"{1000.0 * value:.1f}"

    summary = ReportTable("Rig", ("quantity", "value"), [
        ("Δα (deg)", f"{rig.delta_alpha_deg:.5f}"),
        ("α_S, specimen angle (deg)", f"{rig.specimen_angle_deg:.5f}"),
        ("steps per degree",
         "-" if rig.steps_per_degree is None else f"{rig.steps_per_degree:.4f}"),
        ("axis point, wcs (mm)", _vector(rig.axis.point, 4)),
        ("axis direction, wcs", _vector(rig.axis.direction, 6)),
        ("sensor2 scale factor", f"{rig.scale_factor:.7f}"),
        ("T_wcs_to_gt translation (mm)", _vector(rig.T_wcs_to_gt[:3, 3], 4)),
        ("T_wcs_to_s translation (mm)", _vector(rig.T_wcs_to_s[:3, 3], 4)),
    ])
    fits = ReportTable("Fits (µm)", ("fit", "RMS", "range / P_F", "P_S", "points"))
    axis = r["axis"]
    fits.rows.append((f"axis circle ({axis['scans']} ball centres)", um(axis["circle_rms_mm"]),
                      um(axis["circle_range_mm"]), "-", str(axis["scans"])))
    fits.rows.append(_sphere_row("balls, sensor1 (worst)", axis["balls"], um))
    for name, key in (("hemispheres, sensor1 (worst)", "wcs_sensor1"),
                      ("hemispheres, sensor2 (worst)", "wcs_sensor2")):
        fits.rows.append(_sphere_row(name, r[key]["hemispheres"], um))
        for index, plane in enumerate(r[key]["planes"]):
            fits.rows.append((f"  plane {index} of that scan (std {um(plane['std_mm'])})",
                              um(plane["rms_mm"]), um(plane["flatness_mm"]), "-",
                              str(plane["inliers"])))
    for index in (0, 1):
        face = r["rotary_angle"][f"face_{index}"]
        fits.rows.append((f"prism face {index} (std {um(face['std_mm'])})", um(face["rms_mm"]),
                          um(face["flatness_mm"]), "-", str(face["inliers"])))
    if "sphere_bar" in r:
        fits.rows.append(_sphere_row("bar spheres, sensor2 (worst)",
                                     r["sphere_bar"]["spheres"], um))
    distances = ReportTable("Hemisphere centre distances (mm)",
                            ("pair", "nominal", "sensor1", "sensor2 (scaled)"),
                            [(name, f"{n:.4f}", f"{a:.4f}", f"{b:.4f}") for name, n, a, b in zip(
                                PAIR_NAMES, wcs_gt.match.nominal_distances, wcs_gt.match.distances,
                                wcs_s.match.distances)])
    tables = [summary, fits, distances]
    if "sphere_bar" in r:
        bar = r["sphere_bar"]
        model = bar["scale_model"]
        rows = [(f"pose {i}", f"{f:.7f}", um(e)) for i, (f, e) in enumerate(
            zip(bar["scale_factors"], bar["spacing_error_mm"]))]
        terms = " + ".join(f"{c:.3g}·Δ{t}" if t != "1" else f"{c:.7f}"
                           for t, c in zip(model["terms"], model["coefficients"]))
        rows.append(("model", terms, f"residual RMS {model['residual_rms']:.2e}"))
        error = bar["scale_factor_standard_error"]
        rows.append(("mean", f"{bar['scale_factor_mean']:.7f}",
                     ("applied" if bar["scale_factor_applied"] else "not applied")
                     + ("" if error is None else f" (standard error {error:.1e})")))
        tables.append(ReportTable("Sphere bar (sensor2)", ("pose", "scale factor",
                                                           "spacing error S_D (µm)"), rows))
    stereo = r["sensor2_calibration"]
    tables.append(ReportTable("Sensor2 stereo calibration", ("quantity", "value"),
                              [(k, f"{v:.6g}" if isinstance(v, float) else str(v))
                               for k, v in stereo.items()]))
    return tables


def _sphere_row(name: str, summary: dict, um) -> tuple:
    return (name, um(summary["rms_max_mm"]), um(summary["probing_form_max_mm"]),
            um(summary["probing_size_max_abs_mm"]), f"{summary['count']} spheres")


def _vector(values, digits: int) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"
