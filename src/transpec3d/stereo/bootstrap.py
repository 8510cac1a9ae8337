"""Bootstrap replicates of a stereo calibration from its corners' residual noise, without
re-fitting.

A resampling of the V checkerboard views (with replacement) sees the corner noise only
through the scatter between views: with 15–20 views its own spread is too uncertain to
trust. On the simulator the spread of the resampled calibrations varied by 2× between
calibration seeds, and a seed whose views happened to agree put the truth 2.8 of its
standard deviations off in ``cx1``. Instead each replicate is the parametric (residual)
bootstrap's: the detected corners moved by independent noise of the fit's own residual
variance ``σ² = Σ r² / (n - p)`` (n residuals, p free parameters with the board poses) and
re-fitted by one undamped Gauss–Newton step from the nominal solution. For a linearised
fit that step is ``-(JᵀJ)⁻¹ Jᵀ ε``, so the replicates are draws of ``N(0, σ² N⁻¹)`` with N
the normal matrix of the shared parameters, each view's board pose eliminated (its Schur
complement); they are drawn as such, from standard normal draws the caller makes
(:mod:`transpec3d.rig.bootstrap` makes them with exact sample moments). The replicates
differ from the nominal by a few hundredths of a pixel of reprojection, where the fit is
linear, so this is exact to first order. Over 36 simulated calibration seeds the truth's z-scores in these replicates have an
RMS near 1 in every camera parameter (benchmarks/bench_uncertainty.py prints the check).

What the residuals cannot show — a bias every corner detection shares — the bootstrap does
not report.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from transpec3d.stereo.calibrate import BoardViews

__all__ = ["StereoLinearisation", "linearise_stereo"]

_POSE = 6
# Distortion coefficient indices (k1 k2 p1 p2 k3 k4 k5 k6 s1..s4 τx τy) each flag fixes.
_FIXED_DISTORTION = {cv2.CALIB_FIX_K1: (0,), cv2.CALIB_FIX_K2: (1,),
                     cv2.CALIB_ZERO_TANGENT_DIST: (2, 3), cv2.CALIB_FIX_K3: (4,),
                     cv2.CALIB_FIX_K4: (5,), cv2.CALIB_FIX_K5: (6,), cv2.CALIB_FIX_K6: (7,),
                     cv2.CALIB_FIX_S1_S2_S3_S4: (8, 9, 10, 11),
                     cv2.CALIB_FIX_TAUX_TAUY: (12, 13)}


@dataclass(frozen=True, eq=False)
class StereoLinearisation:
    """A stereo calibration linearised about its solution.

    Built by :func:`linearise_stereo`; :meth:`replicate` gives the raw cameras of a
    bootstrap replicate.

    Attributes
    ----------
    nominal : tuple of ndarray
        ``(K1, D1, K2, D2, R, T)`` of the calibration (px, mm).
    basis : ndarray (P, F)
        The F free directions (the calibration flags' constraints) in the full parameter
        vector ``[fx fy cx cy D1 | fx fy cx cy D2 | rotation vector of R | T]``.
    normal : ndarray (F, F)
        The Gauss–Newton normal matrix of the free parameters (px⁻² per unit), each view's
        board pose eliminated.
    residual_variance : float
        σ² of one corner coordinate's residual (px²), with the degrees of freedom the fit
        used.
    """

    nominal: tuple
    basis: np.ndarray
    normal: np.ndarray
    residual_variance: float

    @property
    def free_parameters(self) -> int:
        """Number of free parameters F (the length of :meth:`replicate`'s draws)."""
        return self.basis.shape[1]

    @cached_property
    def _covariance_factor(self) -> np.ndarray:
        """L (F, F) with ``L Lᵀ = σ² N⁻¹``, Jacobi-scaled (focal px beside distortion)."""
        scale = 1.0 / np.sqrt(np.diag(self.normal))
        inverse = np.linalg.inv(self.normal * np.outer(scale, scale))
        return np.sqrt(self.residual_variance) * scale[:, None] * np.linalg.cholesky(inverse)

    def replicate(self, standard_normal: np.ndarray) -> tuple:
        """``(K1, D1, K2, D2, R, T)`` of the replicate a standard normal draw gives.

        Parameters
        ----------
        standard_normal : ndarray (F,)
            Independent N(0, 1) draws (all zeros: the nominal calibration).

        Returns
        -------
        tuple of ndarray
            The replicate's raw cameras.
        """
        step = self._covariance_factor @ np.asarray(standard_normal, dtype=float)
        return _apply(self.nominal, self.basis @ step)


def linearise_stereo(board: BoardViews, K1, D1, K2, D2, R, T) -> StereoLinearisation:
    """Linearise the stereo calibration of `board`'s views about its solution.

    Parameters
    ----------
    board : BoardViews
        The used views' corners and the calibration flags.
    K1, D1, K2, D2, R, T : array_like
        The calibration (as :func:`~transpec3d.stereo.calibrate.calibrate_from_corners`
        gave it): camera matrices (px), distortion, left-to-right rotation and translation
        (mm).

    Returns
    -------
    StereoLinearisation

    Examples
    --------
    A synthetic calibration with corner noise 0.1 px: the residual σ comes back, and a
    replicate moves the baseline by a little:

    >>> import numpy as np
    >>> from transpec3d.stereo.calibrate import BoardViews, board_points
    >>> K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
    >>> D = np.zeros(5)
    >>> grid = board_points((6, 5), 20.0)
    >>> rng = np.random.default_rng(1)
    >>> views = []
    >>> for v in range(8):
    ...     rvec = np.array([0.5 * np.sin(v), 0.5 * np.cos(v), 0.1 * v])
    ...     tvec = np.array([10.0 * v - 40, 5.0, 500.0 + 40 * v])
    ...     left = cv2.projectPoints(grid, rvec, tvec, K, D)[0][:, 0]
    ...     right = cv2.projectPoints(grid, rvec, tvec + [-60.0, 0, 0], K, D)[0][:, 0]
    ...     views.append((left + rng.normal(0, 0.1, left.shape),
    ...                   right + rng.normal(0, 0.1, right.shape)))
    >>> board = BoardViews(grid, np.array([v[0] for v in views]),
    ...                    np.array([v[1] for v in views]), (640, 480), cv2.CALIB_FIX_K3)
    >>> model = linearise_stereo(board, K, D, K, D, np.eye(3), np.array([-60.0, 0, 0]))
    >>> bool(0.08 < np.sqrt(model.residual_variance) < 0.12)
    True
    >>> np.allclose(model.replicate(np.zeros(model.free_parameters))[5], [-60.0, 0, 0])
    True
    >>> shift = model.replicate(rng.standard_normal(model.free_parameters))[5] - [-60.0, 0, 0]
    >>> bool(0 < np.abs(shift).max() < 1)
    True
    """
    nominal = tuple(np.asarray(value, dtype=float) for value in (K1, D1, K2, D2, R, T))
    K1, D1, K2, D2, R, T = nominal
    rotation = cv2.Rodrigues(R)[0].ravel()
    basis = _free_basis(board.calibrate_flags, K1, D1.size, K2, D2.size)
    normal = np.zeros((basis.shape[1], basis.shape[1]))
    squared, residuals = 0.0, 0
    for left, right in zip(board.left, board.right):
        pose = _board_pose(board.board_points, left, K1, D1)
        jac_shared, jac_pose, residual = _view_jacobian(board.board_points, left, right, pose,
                                                        nominal, rotation)
        jac_shared = jac_shared @ basis
        coupling = jac_shared.T @ jac_pose
        normal += (jac_shared.T @ jac_shared
                   - coupling @ np.linalg.inv(jac_pose.T @ jac_pose) @ coupling.T)
        squared += float(residual @ residual)
        residuals += residual.size
    fitted = basis.shape[1] + _POSE * len(board.left)
    return StereoLinearisation(nominal=nominal, basis=basis, normal=normal,
                               residual_variance=squared / max(residuals - fitted, 1))


def _board_pose(points, corners, K, D) -> np.ndarray:
    """The board's pose in the left camera (rotation vector, translation mm), from its view."""
    _, rvec, tvec = cv2.solvePnP(points, corners, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
    return np.concatenate([rvec.ravel(), tvec.ravel()])


def _view_jacobian(points, left, right, pose, nominal, rotation):
    """Residuals (4M,) of a view in both images and their Jacobians: shared (4M, P), pose
    (4M, 6). The right camera's pose is the board pose composed with (R, T)."""
    K1, D1, K2, D2, _, T = nominal
    projected_left, jac_left = cv2.projectPoints(points, pose[:3], pose[3:], K1, D1)
    composed = cv2.composeRT(pose[:3], pose[3:], rotation, T)
    rvec, tvec = composed[0], composed[1]
    dr_dr1, dr_dt1, dr_dr2, dr_dt2, dt_dr1, dt_dt1, dt_dr2, dt_dt2 = composed[2:]
    projected_right, jac_right = cv2.projectPoints(points, rvec, tvec, K2, D2)
    by_r, by_t = jac_right[:, :3], jac_right[:, 3:6]
    right_pose = np.hstack([by_r @ dr_dr1 + by_t @ dt_dr1, by_r @ dr_dt1 + by_t @ dt_dt1])
    right_extrinsics = np.hstack([by_r @ dr_dr2 + by_t @ dt_dr2, by_r @ dr_dt2 + by_t @ dt_dt2])
    n1, n2 = 4 + D1.size, 4 + D2.size
    rows = len(jac_left)
    shared = np.zeros((2 * rows, n1 + n2 + _POSE))
    shared[:rows, :n1] = jac_left[:, 6:6 + n1]
    shared[rows:, n1:n1 + n2] = jac_right[:, 6:6 + n2]
    shared[rows:, n1 + n2:] = right_extrinsics
    residual = np.concatenate([(projected_left[:, 0] - left).ravel(),
                               (projected_right[:, 0] - right).ravel()])
    return shared, np.vstack([jac_left[:, :6], right_pose]), residual


def _free_basis(flags: int, K1, n_d1: int, K2, n_d2: int) -> np.ndarray:
    """Columns spanning the parameters the calibration flags leave free."""
    starts, size = (0, 4 + n_d1), 8 + n_d1 + n_d2 + _POSE
    vectors = []

    def unit(*entries):
        vector = np.zeros(size)
        for index, value in entries:
            vector[index] = value
        vectors.append(vector)

    fixed = {index for flag, indices in _FIXED_DISTORTION.items() if flags & flag
             for index in indices}
    same_focal = flags & cv2.CALIB_SAME_FOCAL_LENGTH
    for camera, (start, K, n_d) in enumerate(zip(starts, (K1, K2), (n_d1, n_d2))):
        if flags & cv2.CALIB_FIX_INTRINSIC:
            continue
        if not flags & cv2.CALIB_FIX_FOCAL_LENGTH and not (camera == 1 and same_focal):
            # with the same focal length, camera 2's moves with camera 1's
            targets = (start, starts[1]) if same_focal else (start,)
            if flags & cv2.CALIB_FIX_ASPECT_RATIO:
                ratio = K[1, 1] / K[0, 0]
                unit(*[(t, 1.0) for t in targets], *[(t + 1, ratio) for t in targets])
            else:
                unit(*[(t, 1.0) for t in targets])
                unit(*[(t + 1, 1.0) for t in targets])
        if not flags & cv2.CALIB_FIX_PRINCIPAL_POINT:
            unit((start + 2, 1.0))
            unit((start + 3, 1.0))
        for index in range(n_d):
            if index not in fixed:
                unit((start + 4 + index, 1.0))
    for index in range(size - _POSE, size):
        unit((index, 1.0))
    return np.array(vectors).T


def _apply(nominal: tuple, step: np.ndarray) -> tuple:
    """The raw cameras moved by a step of the full parameter vector."""
    K1, D1, K2, D2, R, T = nominal
    n1, n2 = 4 + D1.size, 4 + D2.size
    cameras = []
    for K, D, part in ((K1, D1, step[:n1]), (K2, D2, step[n1:n1 + n2])):
        moved = K.copy()
        moved[0, 0] += part[0]
        moved[1, 1] += part[1]
        moved[0, 2] += part[2]
        moved[1, 2] += part[3]
        cameras += [moved, D + part[4:]]
    rotation = cv2.Rodrigues(cv2.Rodrigues(R)[0].ravel() + step[n1 + n2:n1 + n2 + 3])[0]
    return (*cameras, rotation, T + step[n1 + n2 + 3:])
