"""Sensor2's stereo calibration from a capture: the given ``calibration/sensor2.yaml``, or
the checkerboard pairs, searched in parallel and calibrated (docs/design.md §4.8, §6.1).

:func:`checkerboard_setup` checks the configuration and lists one picklable
:class:`PairSearch` per pair; :meth:`CheckerboardSetup.calibrate` calibrates from what they
found. :func:`calibrate_from_capture` runs both, the searches on the local process pool;
``calibrate`` runs the searches on its pool beside the specimen fits.

The capture's files are read by :mod:`transpec3d.capture.stereo_scans`; the calibration
works on arrays (:mod:`transpec3d.stereo.calibrate`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from transpec3d.capture.layout import (
    CALIBRATION_DIR,
    CAPTURE_FILE,
    SENSOR2_CALIBRATION,
    STEREO_DIR,
)
from transpec3d.capture.stereo_scans import (
    calibration_from_given_file,
    common_size,
    config_int,
    config_number,
    image_pairs,
    rectify_options,
    stereo_report,
)
from transpec3d.errors import InputError, TranspecError
from transpec3d.io.image import read_grey
from transpec3d.io.yamlio import require
from transpec3d.stereo.calibrate import (
    DETECTION_FLAGS,
    MIN_VIEWS,
    StereoReport,
    ViewError,
    calibrate_from_corners,
    detect_corners,
)
from transpec3d.stereo.model import StereoCalibration
from transpec3d.stereo.rectify import rectify_calibration


def calibrate_from_capture(capture_dir: str | os.PathLike, config: dict | None,
                           progress=None) -> tuple[StereoCalibration, StereoReport]:
    """Sensor2's calibration and rectification for a capture directory.

    Parameters
    ----------
    capture_dir : str or os.PathLike
        The capture (docs/design.md §6.1).
    config : dict or None
        The ``stereo_calibration`` section of ``capture.yaml``: ``pattern: {inner_corners:
        [cols, rows], square_mm}`` (needed for checkerboards), optional ``rect_size [W,
        H]`` (default: the raw size), ``flags`` (``cv2.stereoRectify``, default 0),
        ``alpha`` (default 0), ``calibrate_flags`` (default 0), ``marker`` (require the
        three-circle marker), ``reject_factor`` (default 3).
    progress : callable, optional
        ``progress(stage, done, total)`` as each checkerboard pair's corners are found (the
        pairs are searched in parallel) and after the last, `done` and `total` counting
        pairs.

    Returns
    -------
    StereoCalibration, StereoReport

    Notes
    -----
    ``calibration/sensor2.yaml`` wins over the checkerboard pairs when both exist; its own
    ``rect_size``, ``flags`` and ``alpha`` win over those of `config`.

    Raises
    ------
    InputError
        Naming the file: no calibration input, a bad `config` value, an unreadable image,
        a pair without partner, images of different sizes, a board never found, or fewer
        than 3 usable views.
    """
    given, setup = checkerboard_setup(capture_dir, config)
    if setup is None:
        return given
    return setup.calibrate(detect_pairs(setup.searches, progress), progress)


def checkerboard_setup(capture_dir: str | os.PathLike, config: dict | None):
    """``(calibration, None)`` from a given ``calibration/sensor2.yaml``, else ``(None,
    setup)``: the :class:`CheckerboardSetup` of the checkerboard pairs (arguments and errors
    as :func:`calibrate_from_capture`'s, but for those of the search and calibration)."""
    capture_dir = Path(capture_dir)
    config = {} if config is None else config
    config_path = capture_dir / CAPTURE_FILE
    if not isinstance(config, dict):
        raise InputError(config_path, "stereo_calibration: expected a mapping")
    given = capture_dir / CALIBRATION_DIR / SENSOR2_CALIBRATION
    if given.exists():
        return calibration_from_given_file(given, config, config_path), None
    folder = capture_dir / CALIBRATION_DIR / STEREO_DIR
    pairs = image_pairs(folder)
    pattern = require(config, "pattern", dict, config_path, where="stereo_calibration")
    inner = require(pattern, "inner_corners", (2,), config_path,
                    where="stereo_calibration.pattern")
    square = require(pattern, "square_mm", float, config_path, where="stereo_calibration.pattern")
    if np.any(inner != np.round(inner)) or np.any(inner < 2) or square <= 0:
        raise InputError(config_path, "stereo_calibration.pattern: inner_corners must be two "
                         f"whole numbers >= 2 and square_mm > 0, got {inner.tolist()}, {square}")
    inner = (int(inner[0]), int(inner[1]))
    options = rectify_options(config, config_path)
    flags = DETECTION_FLAGS | (cv2.CALIB_CB_MARKER if config.get("marker") else 0)
    size = common_size(pairs)
    searches = tuple(PairSearch(name, left, right, size, inner, flags)
                     for name, left, right in pairs)
    return None, CheckerboardSetup(folder, config, config_path, searches, square, options)


@dataclass(frozen=True)
class PairSearch:
    """The corner search of one checkerboard pair (picklable, for a worker process).

    Calling it returns the corners (cols·rows, 2) in the left and in the right image, each
    None where the board was not found; the right image is not searched without the left.
    An unreadable image raises InputError.
    """

    name: str
    left: Path
    right: Path
    size: tuple[int, int]
    inner_corners: tuple[int, int]
    flags: int

    def __call__(self) -> tuple:
        found_left = self._search(self.left)
        return found_left, (None if found_left is None else self._search(self.right))

    def _search(self, path: Path):
        image = read_grey(path, expected_size=self.size)
        return detect_corners(image, self.inner_corners, flags=self.flags)


@dataclass(frozen=True)
class CheckerboardSetup:
    """What :func:`checkerboard_setup` read: the pairs' searches and the calibration's
    settings."""

    folder: Path
    config: dict
    config_path: Path
    searches: tuple[PairSearch, ...]
    square_mm: float
    options: dict

    def calibrate(self, found: list, progress=None) -> tuple[StereoCalibration, StereoReport]:
        """Calibrate from the searches' results, ``(left, right)`` per pair in their order."""
        config, config_path, folder = self.config, self.config_path, self.folder
        inner, size = self.searches[0].inner_corners, self.searches[0].size
        names, lefts, rights, undetected = [], [], [], []
        for search, (found_left, found_right) in zip(self.searches, found, strict=True):
            if found_left is None or found_right is None:
                undetected.append(search.name)
                continue
            names.append(search.name)
            lefts.append(found_left)
            rights.append(found_right)
        if progress is not None:
            progress("stereo calibration", len(found), len(found))

        advice = (f"check stereo_calibration.pattern.inner_corners {list(inner)} in capture.yaml "
                  "(inner corners, not squares) and that the whole board with its white margin "
                  "is visible in both images")
        if not names:
            raise InputError(folder, "checkerboard never found in any of the "
                             f"{len(found)} pairs; " + advice)
        if len(names) < MIN_VIEWS:
            raise InputError(folder, f"the board is found in both images of only {len(names)} "
                             f"pair(s) ({', '.join(names)}); at least {MIN_VIEWS} are needed: "
                             f"add pairs with the board in varied poses, or {advice}")
        try:
            fit = calibrate_from_corners(
                lefts, rights, inner, self.square_mm, size,
                calibrate_flags=config_int(config, "calibrate_flags", 0, config_path),
                reject_factor=config_number(config, "reject_factor", 3.0, config_path))
        except TranspecError as error:
            raise InputError(folder, f"{error}; add better checkerboard pairs") from None
        options = self.options
        try:
            calib = rectify_calibration(fit.K1, fit.D1, fit.K2, fit.D2, fit.R, fit.T, size,
                                        options["rect_size"], flags=options["flags"],
                                        alpha=options["alpha"])
        except TranspecError as error:
            raise InputError(config_path, f"stereo_calibration: {error}") from None
        views = tuple(ViewError(name, float(rms[0]), float(rms[1]), bool(ok))
                      for name, rms, ok in zip(names, fit.view_rms, fit.used))
        report = stereo_report("checkerboard", calib, views, tuple(undetected), fit.rms)
        return calib, replace(report, board=fit.board)


def detect_pairs(searches, progress=None, workers: int | None = None) -> list:
    """(left, right) corners or None per pair, in the order of `searches`.

    The pairs are searched on the local process pool (:func:`~transpec3d.pipeline._pool.
    run_tasks`, `workers` processes, default one per core), one pair per task. `progress`
    is called once per pair as it finishes, `done` counting the pairs finished before it.
    An unreadable image raises after all pairs, the first one in `searches` order, so the
    message does not depend on timing.
    """
    from transpec3d.pipeline._pool import run_tasks, worker_count

    outcomes = {}
    jobs = [(search.name, search) for search in searches]
    for done, (name, outcome) in enumerate(run_tasks(
            run_job, jobs, worker_count(workers),
            preload="transpec3d.pipeline._stereo_calibration")):
        outcomes[name] = outcome
        if progress is not None:
            progress(f"checkerboard corners {name}", done, len(searches))
    return [value_or_raise(outcomes[search.name]) for search in searches]


def run_job(job: tuple) -> tuple:
    """``(key, outcome)`` of a ``(key, callable)`` job run in a worker process: the outcome
    is ``("done", value)``, or ``("failed", path, problem)`` of an InputError, as plain
    values that cross processes (InputError itself does not unpickle); OpenCV on one thread
    meanwhile (one job per core already)."""
    key, work = job
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return key, ("done", work())
    except InputError as error:
        return key, ("failed", error.path, error.problem)
    finally:
        cv2.setNumThreads(threads)


def value_or_raise(outcome: tuple):
    """The value of a :func:`run_job` outcome, or its InputError raised."""
    if outcome[0] == "failed":
        raise InputError(*outcome[1:])
    return outcome[1]
