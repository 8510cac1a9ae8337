"""Sensor2 stereo calibration from checkerboard pairs (Zhang's method with OpenCV).

:func:`calibrate_from_corners` calibrates from detected corners;
:func:`transpec3d.pipeline._stereo_calibration.calibrate_from_capture` reads a capture's
calibration input and calls it.

Corners come from ``cv2.findChessboardCornersSB`` (boards with the three-circle marker are
found too), refined on the straight edges through them
(:func:`transpec3d.stereo.corners.refine_corners`); the classic
``cv2.findChessboardCorners``, some 50 times faster, is tried first and
``findChessboardCornersSB`` searches only where it fails (:func:`detect_corners`).
Each camera is calibrated alone for a start (``cv2.calibrateCamera``), then both jointly
with ``cv2.stereoCalibrateExtended``, which also gives every view's reprojection RMS. Views
whose RMS exceeds ``reject_factor`` × the median (and ``reject_floor_px``) are dropped and
the pair is calibrated again without them; these rounds use short screening fits, and the
views they keep get one full fit (:func:`calibrate_from_corners`).

The board frame is the one of :mod:`transpec3d.sim.board_views`: origin at the centre of
the inner-corner grid, corner ``(i, j)`` at ``((i - (cols - 1) / 2) s, (j - (rows - 1) / 2)
s, 0)`` for square size s, so the board poses of a calibration compare with the simulator's.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from transpec3d.errors import TranspecError
from transpec3d.stereo.corners import refine_corners

DETECTION_FLAGS = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
#: ``cv2.findChessboardCorners`` flags of the quick search before ``findChessboardCornersSB``:
#: without the adaptive threshold it misses boards under uneven light; normalising the image
#: found no more boards and made its failures 4 times slower.
QUICK_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_FAST_CHECK
MIN_VIEWS = 3
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
#: The rejection rounds' fits stop after 10 iterations (a fifteenth of a full fit's time):
#: their view RMS were within 1e-4 px of the full fit's on a clean capture, and a bad view
#: stood out as clearly (7x the median view RMS instead of 8x).
_SCREENING_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 1e-12)


@dataclass(frozen=True)
class ViewError:
    """Reprojection RMS of one checkerboard pair (px).

    For a rejected view the values are those of the calibration it was rejected from.
    """

    name: str
    rms_left: float
    rms_right: float
    used: bool

    @property
    def rms(self) -> float:
        """RMS over both images of the pair (px)."""
        return float(np.sqrt((self.rms_left**2 + self.rms_right**2) / 2.0))


@dataclass(frozen=True, eq=False)
class BoardViews:
    """The checkerboard views a stereo calibration used, for re-fits without new detection.

    Attributes
    ----------
    board_points : ndarray (M, 3)
        Inner corners in the board frame (mm), :func:`board_points`.
    left, right : ndarray (V, M, 2)
        Corners of the V used views in the raw left and right images (px), in the same
        corner order.
    image_size : (W, H)
        Raw image size (px).
    calibrate_flags : int
        The ``cv2.calibrateCamera`` / ``cv2.stereoCalibrate`` flags of the fit.
    """

    board_points: np.ndarray
    left: np.ndarray
    right: np.ndarray
    image_size: tuple[int, int]
    calibrate_flags: int


@dataclass(frozen=True)
class StereoReport:
    """What a stereo calibration used and how well it fits.

    Attributes
    ----------
    source : str
        ``"checkerboard"`` or the path of the given calibration file.
    views : tuple of ViewError
        Every pair where the board was found in both images, used or rejected.
    undetected : tuple of str
        Pairs where the board was not found in one or both images.
    rms : float or None
        Overall reprojection RMS of the final calibration (px); None for a given file.
    raw_size, rect_size : (W, H)
        Raw and rectified image sizes (px).
    focal, baseline, doffs : float
        Rectified focal length (px), baseline (mm) and ``doffs = cx2 - cx1`` (px).
    board : BoardViews or None
        The corners of the used views (checkerboard calibrations only).
    """

    source: str
    views: tuple[ViewError, ...]
    undetected: tuple[str, ...]
    rms: float | None
    raw_size: tuple[int, int]
    rect_size: tuple[int, int]
    focal: float
    baseline: float
    doffs: float
    board: BoardViews | None = None

    @property
    def used(self) -> tuple[ViewError, ...]:
        return tuple(view for view in self.views if view.used)

    @property
    def rejected(self) -> tuple[ViewError, ...]:
        return tuple(view for view in self.views if not view.used)


@dataclass(frozen=True)
class StereoFit:
    """Result of :func:`calibrate_from_corners` (before rectification).

    ``view_rms`` is (n_views, 2): left and right RMS per view (px); ``used`` marks
    the views of the final fit; ``rms`` is the final overall RMS (px).
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    view_rms: np.ndarray
    used: np.ndarray
    rms: float
    board: BoardViews | None = None


def board_points(inner_corners, square_mm: float) -> np.ndarray:
    """Inner-corner positions (cols·rows, 3) in the board frame (mm), row by row."""
    cols, rows = check_inner_corners(inner_corners)
    j, i = np.mgrid[0:rows, 0:cols]
    points = np.zeros((rows * cols, 3))
    points[:, 0] = (i.ravel() - (cols - 1) / 2.0) * square_mm
    points[:, 1] = (j.ravel() - (rows - 1) / 2.0) * square_mm
    return points


def detect_corners(image: np.ndarray, inner_corners, *,
                   flags: int = DETECTION_FLAGS) -> np.ndarray | None:
    """Checkerboard inner corners (cols·rows, 2) in a grey image, or None if not found.

    ``cv2.findChessboardCornersSB`` finds the board; every corner is then refined on the
    edges through it (:func:`~transpec3d.stereo.corners.refine_corners`). First, on a board
    whose colours fix the corner order (one count odd, the other even, both >= 3) and without
    ``cv2.CALIB_CB_MARKER``, the classic ``cv2.findChessboardCorners`` (:data:`QUICK_FLAGS`)
    tries: its corners, put in ``findChessboardCornersSB``'s order (the first square light),
    are refined twice (their start is 0.2-0.3 px off, SB's a few hundredths; the second
    pass starts where SB's refinement ends), and kept only if every corner was refined; they
    then agree with the refined SB corners to within 0.01 px on the demo's half-size and on
    full-size images (0.008 and 0.004 px on the simulator's; smaller images, fewer rows per
    edge, come to 0.01), as close to the true corners. Otherwise
    ``findChessboardCornersSB`` searches as before.

    Parameters
    ----------
    image : ndarray (H, W) uint8
        Grey image.
    inner_corners : (cols, rows)
        Inner-corner counts.
    flags : int, optional
        ``cv2.findChessboardCornersSB`` flags; add ``cv2.CALIB_CB_MARKER`` to require the
        three-circle marker.
    """
    counts = check_inner_corners(inner_corners)
    if _order_fixed_by_colours(counts) and not int(flags) & cv2.CALIB_CB_MARKER:
        quick = _quick_corners(image, counts)
        if quick is not None:
            return quick
    found, corners = cv2.findChessboardCornersSB(image, counts, flags=int(flags))
    if not found:
        return None
    return refine_corners(image, corners.reshape(-1, 2).astype(np.float64), counts)


def _order_fixed_by_colours(counts) -> bool:
    """Whether the squares' colours tell the board's half turns apart (one count odd, the
    other even), with a third corner along each row to compare two squares."""
    return (counts[0] + counts[1]) % 2 == 1 and min(counts) >= 3


def _quick_corners(image: np.ndarray, counts) -> np.ndarray | None:
    """``cv2.findChessboardCorners``' corners in SB's order, refined twice; None if it
    finds no board or a corner could not be refined (the board near the image border,
    or a corner it misplaced)."""
    found, corners = cv2.findChessboardCorners(image, counts, flags=QUICK_FLAGS)
    if not found:
        return None
    corners = _light_square_first(image, corners.reshape(-1, 2).astype(np.float64), counts)
    for _ in range(2):
        corners, refined = refine_corners(image, corners, counts, return_refined=True)
        if not refined.all():
            return None
    return corners


def _light_square_first(image: np.ndarray, corners: np.ndarray, counts) -> np.ndarray:
    """Corners (cols·rows, 2) in ``findChessboardCornersSB``'s order: row after row, a row
    turning clockwise into the next in the image (x right, y down), and the square between
    the first four corners light."""
    cols, rows = counts
    grid = corners.reshape(rows, cols, 2)
    along_row, along_column = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    if along_row[0] * along_column[1] - along_row[1] * along_column[0] < 0:
        grid = grid[::-1]  # a mirrored order: the rows the other way round
    first = _grey_at(image, grid[:2, :2].reshape(-1, 2).mean(axis=0))
    second = _grey_at(image, grid[:2, 1:3].reshape(-1, 2).mean(axis=0))
    if first < second:
        grid = grid[::-1, ::-1]  # the half turn
    return grid.reshape(-1, 2).copy()


def _grey_at(image: np.ndarray, point: np.ndarray) -> float:
    x, y = np.rint(point).astype(int)
    return float(image[y, x])


def calibrate_from_corners(left_corners, right_corners, inner_corners, square_mm: float,
                           image_size, *, calibrate_flags: int = 0, reject_factor: float = 3.0,
                           reject_floor_px: float = 0.1, max_rounds: int = 3) -> StereoFit:
    """Calibrate a stereo pair from corners found in both images of each view.

    Parameters
    ----------
    left_corners, right_corners : sequence of ndarray (cols·rows, 2)
        Corners per view, in the order of :func:`board_points`.
    inner_corners : (cols, rows)
    square_mm : float
        Square size (mm); sets the unit of T.
    image_size : (W, H)
        Raw image size (px).
    calibrate_flags : int, optional
        Extra ``cv2.calibrateCamera`` / ``cv2.stereoCalibrate`` flags (e.g.
        ``cv2.CALIB_RATIONAL_MODEL``, ``cv2.CALIB_FIX_K3``).
    reject_factor, reject_floor_px : float, optional
        A view is rejected when its RMS exceeds both ``reject_factor`` × the median view
        RMS and ``reject_floor_px``; the floor keeps the near-perfect views of a good
        capture from being thinned out. At 0.25 px it kept a view with one camera at
        0.29 px (19 times the median view) in a simulated capture, whose calibration then
        put the ground truth 0.17 px off (median).
    max_rounds : int, optional
        Rejection rounds at most; each is followed by a new calibration.

    Raises
    ------
    TranspecError
        Fewer than 3 views, or fewer than 3 left after rejection.
    """
    if len(left_corners) != len(right_corners):
        raise TranspecError("left and right corner lists differ in length")
    if len(left_corners) < MIN_VIEWS:
        raise TranspecError(f"{len(left_corners)} views with the board found in both images; "
                            f"at least {MIN_VIEWS} are needed")
    objects = board_points(inner_corners, square_mm).astype(np.float32)
    lefts = [np.asarray(c, dtype=np.float32).reshape(-1, 1, 2) for c in left_corners]
    rights = [_align_corner_order(left, np.asarray(c, dtype=np.float32).reshape(-1, 1, 2))
              for left, c in zip(lefts, right_corners)]
    size = tuple(int(v) for v in image_size)
    used = np.ones(len(lefts), dtype=bool)
    view_rms = np.zeros((len(lefts), 2))
    # The rounds choose the views with short screening fits; the views they keep are then
    # fitted in full, from the same start, so the result is the one full fits in every round
    # would give where the screening picks the same views. Should the full fit still find a
    # bad view, the rounds go on with full fits.
    screening, round_, starts = True, 0, None
    while True:
        chosen = np.flatnonzero(used)
        if starts is None:
            starts = _mono_starts(objects, [lefts[k] for k in chosen],
                                  [rights[k] for k in chosen], size, int(calibrate_flags))
        fit = _stereo_calibrate(objects, [lefts[k] for k in chosen], [rights[k] for k in chosen],
                                size, int(calibrate_flags), starts,
                                _SCREENING_CRITERIA if screening else _CRITERIA)
        rms, K1, D1, K2, D2, R, T, per_view = fit
        view_rms[chosen] = per_view
        combined = np.sqrt((per_view**2).mean(axis=1))
        limit = max(reject_factor * float(np.median(combined)), reject_floor_px)
        bad = combined > limit
        if not bad.any() or round_ == max_rounds:
            if not screening:
                break
            screening = False
            continue
        if chosen.size - bad.sum() < MIN_VIEWS:
            raise TranspecError(
                f"only {chosen.size - bad.sum()} views fit within {limit:.3g} px; at least "
                f"{MIN_VIEWS} are needed (view RMS: {np.round(combined, 3).tolist()})")
        used[chosen[bad]] = False
        round_, starts = round_ + 1, None
    board = BoardViews(objects.astype(float), np.array([lefts[k][:, 0] for k in chosen], float),
                       np.array([rights[k][:, 0] for k in chosen], float), size,
                       int(calibrate_flags))
    return StereoFit(K1=K1, D1=D1.ravel(), K2=K2, D2=D2.ravel(), R=R, T=T.ravel(),
                     view_rms=view_rms, used=used, rms=float(rms), board=board)


def _mono_starts(objects, lefts, rights, size, extra_flags) -> tuple:
    """``(K1, D1, K2, D2)`` of each camera calibrated alone: the stereo fit's start."""
    starts = []
    for corners in (lefts, rights):
        _, K, D, _, _ = cv2.calibrateCamera([objects] * len(corners), corners, size, None, None,
                                            flags=extra_flags, criteria=_CRITERIA)
        starts.extend([K, D])
    return tuple(starts)


def _stereo_calibrate(objects, lefts, rights, size, extra_flags, starts, criteria):
    """The joint stereo fit from `starts` (:func:`_mono_starts`, not changed), with per-view
    errors."""
    K1, D1, K2, D2 = (start.copy() for start in starts)
    result = cv2.stereoCalibrateExtended(
        [objects] * len(lefts), lefts, rights, K1, D1, K2, D2, size, None, None,
        flags=cv2.CALIB_USE_INTRINSIC_GUESS | extra_flags, criteria=criteria)
    rms, K1, D1, K2, D2, R, T = result[:7]
    per_view = result[-1].reshape(-1, 2)
    return rms, K1, D1, K2, D2, R, T, per_view


def _align_corner_order(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Right corners in the left's order.

    A board symmetric under a half turn (both corner counts even or both odd) can be
    reported from opposite ends in the two images. The pair's cameras look the same way,
    so the first-to-last corner direction agrees between the images; reverse it otherwise.
    """
    left_span = left[-1, 0] - left[0, 0]
    right_span = right[-1, 0] - right[0, 0]
    return right if float(left_span @ right_span) >= 0 else right[::-1].copy()


def check_inner_corners(inner_corners) -> tuple[int, int]:
    """``(cols, rows)`` as ints, or raise if not two counts >= 2."""
    counts = tuple(int(v) for v in np.asarray(inner_corners).ravel())
    if len(counts) != 2 or min(counts) < 2:
        raise TranspecError(f"inner_corners: expected [cols, rows] >= 2, got {list(counts)}")
    return counts
