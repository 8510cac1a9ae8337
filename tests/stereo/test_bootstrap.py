"""stereo.bootstrap: the replicates spread as the calibration does when its corners are
measured again.

Synthetic checkerboard views of a known stereo pair with corner noise σ: the replicates'
covariance must match that of re-fits of the same views with fresh noise, and the residual
σ must be the corner noise. (Over 36 simulated calibration seeds, the truth's z-scores in
the replicates have an RMS near 1: benchmarks/bench_uncertainty.py.)"""

import cv2
import numpy as np
import pytest

from transpec3d.stereo import bootstrap
from transpec3d.stereo.bootstrap import linearise_stereo
from transpec3d.stereo.calibrate import BoardViews, board_points, calibrate_from_corners

INNER_CORNERS = (7, 5)
SQUARE_MM = 20.0
SIZE = (640, 480)
SIGMA_PX = 0.05
K_TRUE = np.array([[800.0, 0, 322.0], [0, 801.0, 238.0], [0, 0, 1]])
D_TRUE = np.array([-0.05, 0.02, 0.0, 0.0, 0.0])
T_TRUE = np.array([-60.0, 0.3, 0.2])
R_TRUE = cv2.Rodrigues(np.array([0.002, -0.01, 0.003]))[0]
TRIALS = 150
REPLICATES = 400


def _views(rng, count=10, noise=SIGMA_PX):
    grid = board_points(INNER_CORNERS, SQUARE_MM)
    lefts, rights = [], []
    for v in range(count):
        rvec = np.array([0.4 * np.sin(1.3 * v), 0.4 * np.cos(0.9 * v), 0.2 * np.sin(v)])
        tvec = np.array([-60.0 + 8 * v, -40.0 + 5 * v, 450.0 + 25 * v])
        left = cv2.projectPoints(grid, rvec, tvec, K_TRUE, D_TRUE)[0][:, 0]
        rotation = R_TRUE @ cv2.Rodrigues(rvec)[0]
        right = cv2.projectPoints(grid, cv2.Rodrigues(rotation)[0], R_TRUE @ tvec + T_TRUE,
                                  K_TRUE, D_TRUE)[0][:, 0]
        lefts.append(left + rng.normal(0, noise, left.shape))
        rights.append(right + rng.normal(0, noise, right.shape))
    return lefts, rights


def _parameters(raw):
    K1, _, K2, _, _, T = raw
    return np.array([K1[0, 0], K1[0, 2], K1[1, 2], K2[0, 2], K2[1, 2], *T])


def _board(lefts, rights):
    return BoardViews(board_points(INNER_CORNERS, SQUARE_MM), np.array(lefts),
                      np.array(rights), SIZE, cv2.CALIB_FIX_K3)


def _refit_step(board, nominal):
    """One Gauss–Newton re-fit (F,) of the free parameters from `nominal` on `board`'s
    corners (the step the replicates stand for), independent of the linearisation object."""
    rotation = cv2.Rodrigues(nominal[4])[0].ravel()
    basis = bootstrap._free_basis(board.calibrate_flags, nominal[0], 5, nominal[2], 5)
    jacobians, residuals = [], []
    poses = []
    for view, (left, right) in enumerate(zip(board.left, board.right)):
        pose = bootstrap._board_pose(board.board_points, left, nominal[0], nominal[1])
        shared, by_pose, residual = bootstrap._view_jacobian(board.board_points, left, right,
                                                             pose, nominal, rotation)
        jacobians.append((shared @ basis, by_pose, view))
        residuals.append(residual)
        poses.append(pose)
    views, free = len(board.left), basis.shape[1]
    full = np.zeros((sum(len(r) for r in residuals), free + 6 * views))
    row = 0
    for (shared, by_pose, view), residual in zip(jacobians, residuals):
        full[row:row + len(residual), :free] = shared
        full[row:row + len(residual), free + 6 * view:free + 6 * view + 6] = by_pose
        row += len(residual)
    step = np.linalg.lstsq(full, -np.concatenate(residuals), rcond=None)[0]
    return step[:free], basis


def test_replicates_spread_as_noisy_corners_refit():
    """The replicates' covariance is that of re-fits of corners with fresh noise of σ."""
    rng = np.random.default_rng(7)
    truth = (K_TRUE, D_TRUE, K_TRUE, D_TRUE, R_TRUE, T_TRUE)
    exact = _views(rng, noise=0.0)
    refits = []
    for _ in range(TRIALS):
        noisy = [[corners + rng.normal(0, SIGMA_PX, corners.shape) for corners in side]
                 for side in exact]
        step, basis = _refit_step(_board(*noisy), truth)
        refits.append(_parameters(bootstrap._apply(truth, basis @ step)))
    model = linearise_stereo(_board(*noisy), *truth)
    assert np.sqrt(model.residual_variance) == pytest.approx(SIGMA_PX, rel=0.1)
    replicates = np.array([_parameters(model.replicate(rng.standard_normal(
        model.free_parameters))) for _ in range(REPLICATES)])
    ratio = replicates.std(axis=0) / np.array(refits).std(axis=0)
    # the standard error of a standard deviation from n draws is 1/sqrt(2n): ~6 % here
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio.round(2)
    # centred on the calibration linearised about
    offset = replicates.mean(axis=0) - _parameters(truth)
    assert np.all(np.abs(offset) < 4 * replicates.std(axis=0) / np.sqrt(REPLICATES))


def test_zero_draw_is_the_nominal_calibration():
    fit = calibrate_from_corners(*_views(np.random.default_rng(1)), INNER_CORNERS, SQUARE_MM,
                                 SIZE, calibrate_flags=cv2.CALIB_FIX_K3)
    model = linearise_stereo(fit.board, fit.K1, fit.D1, fit.K2, fit.D2, fit.R, fit.T)
    replicate = model.replicate(np.zeros(model.free_parameters))
    for value, nominal in zip(replicate, (fit.K1, fit.D1, fit.K2, fit.D2, fit.R, fit.T)):
        np.testing.assert_allclose(value, nominal, atol=1e-12)
