"""Stereo calibration from synthetic checkerboard pairs of a known distorted camera pair."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from transpec3d.pipeline._stereo_calibration import (
    PairSearch,
    calibrate_from_capture,
    detect_pairs,
)
from transpec3d.errors import InputError, TranspecError
from transpec3d.geometry.transform import make_transform, rotation_angle
from transpec3d.io.image import read_grey, write_image
from transpec3d.io.yamlio import save_yaml
from transpec3d.sim.board_views import default_board_poses, render_checkerboard_views
from transpec3d.stereo.calibrate import (
    DETECTION_FLAGS,
    board_points,
    calibrate_from_corners,
    detect_corners,
)
from transpec3d.stereo.corners import refine_corners
from transpec3d.stereo.rectify import rectify_pair

SCALE = 0.4  # 646 x 496 px, f = 960 px: same field of view as the full-size pair
N_VIEWS = 9
SHIFT_MM = 60.0  # boards spread over the field, all in both views
RECT_SIZE = [672, 522]  # 0.4 x the paper's 1680 x 1304


def _write_pairs(folder, views):
    folder.mkdir(parents=True, exist_ok=True)
    for k, (left, right) in enumerate(views):
        write_image(folder / f"left_{k:03d}.png", left)
        write_image(folder / f"right_{k:03d}.png", right)


def _config(board, **extra):
    return {"pattern": {"inner_corners": list(board.inner_corners), "square_mm": board.square_mm},
            "flags": 0, "alpha": 0.0, **extra}


def _ray_image_difference(K_est, D_est, K_true, D_true, size, region=None) -> float:
    """Largest image distance (px) between where the estimated and the true camera
    project the same rays, over pixels of the image (or inside the polygon `region`)."""
    width, height = size
    xs, ys = np.meshgrid(np.linspace(0, width - 1, 41), np.linspace(0, height - 1, 31))
    pixels = np.stack([xs.ravel(), ys.ravel()], axis=1)
    if region is not None:
        hull = cv2.convexHull(region.astype(np.float32))
        pixels = pixels[[cv2.pointPolygonTest(hull, (float(x), float(y)), False) >= 0
                         for x, y in pixels]]
    rays = cv2.undistortPointsIter(pixels.reshape(-1, 1, 2), K_true, D_true, None, None,
                                   (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
    rays = np.concatenate([rays.reshape(-1, 2), np.ones((len(pixels), 1))], axis=1)
    projected, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K_est, D_est)
    return float(np.linalg.norm(projected.reshape(-1, 2) - pixels, axis=1).max())


def _true_corners(poses, K, D, T_s_to_cam, board) -> np.ndarray:
    """Projections (n·cols·rows, 2) of the board corners in all `poses`."""
    points = board_points(board.inner_corners, board.square_mm)
    found = []
    for pose in poses:
        T = T_s_to_cam @ pose
        projected, _ = cv2.projectPoints(points, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, D)
        found.append(projected.reshape(-1, 2))
    return np.concatenate(found)


@pytest.fixture(scope="module")
def capture(tmp_path_factory, sensor2_truth, board):
    """A capture with N_VIEWS noise-free board pairs, calibrated once for several tests."""
    truth = sensor2_truth(SCALE)
    poses = default_board_poses(N_VIEWS, board.distance_mm, np.random.default_rng(7), calib=truth,
                                max_shift_mm=SHIFT_MM)
    views = render_checkerboard_views(truth, poses, board.inner_corners, board.square_mm,
                                      supersample=2)
    root = tmp_path_factory.mktemp("capture")
    _write_pairs(root / "calibration" / "stereo", views)
    calib, report = calibrate_from_capture(root, _config(board, rect_size=RECT_SIZE))
    return {"root": root, "truth": truth, "poses": poses, "views": views, "calib": calib,
            "report": report}


def test_noise_free_boards_reproject_within_a_tenth_of_a_pixel(capture):
    report = capture["report"]
    print(f"\noverall RMS {report.rms:.4f} px; per view "
          + ", ".join(f"{v.name}: {v.rms_left:.4f}/{v.rms_right:.4f}" for v in report.views))
    assert report.source == "checkerboard"
    assert len(report.used) == N_VIEWS and not report.rejected and not report.undetected
    assert report.rms <= 0.1
    assert max(view.rms for view in report.views) <= 0.1


def test_recovered_parameters_match_truth(capture, board):
    """Within the precision Zhang's method has here: corners good to ~0.03 px on a 646 px
    image fix the focal length to ~1.5 px (0.15 %) and the principal point to ~0.5 px (one
    sigma; the same calibration from exact corner projections plus 0.03 px noise errs as
    much), and k2, k3 trade against each other."""
    calib, truth = capture["calib"], capture["truth"]
    focal_error = max(np.abs(np.diag(K)[:2] - np.diag(Kt)[:2]).max()
                      for K, Kt in ((calib.K1, truth.K1), (calib.K2, truth.K2)))
    centre_error = max(np.abs(K[:2, 2] - Kt[:2, 2]).max()
                       for K, Kt in ((calib.K1, truth.K1), (calib.K2, truth.K2)))
    covered1 = _true_corners(capture["poses"], truth.K1, truth.D1, np.eye(4), board)
    covered2 = _true_corners(capture["poses"], truth.K2, truth.D2,
                             make_transform(truth.R, truth.T), board)
    whole1, whole2, board1, board2 = (
        _ray_image_difference(K, D, Kt, Dt, truth.raw_size, region)
        for K, D, Kt, Dt, region in (
            (calib.K1, calib.D1, truth.K1, truth.D1, None),
            (calib.K2, calib.D2, truth.K2, truth.D2, None),
            (calib.K1, calib.D1, truth.K1, truth.D1, covered1),
            (calib.K2, calib.D2, truth.K2, truth.D2, covered2)))
    rotation_error = np.rad2deg(rotation_angle(calib.R @ truth.R.T))
    translation_error = np.linalg.norm(calib.T - truth.T)
    print(f"\nfocal {focal_error:.3f} px, principal point {centre_error:.3f} px "
          f"(f = {truth.K1[0, 0]}); D1 {np.round(calib.D1, 4).tolist()} vs "
          f"{truth.D1.tolist()}; ray-to-pixel difference where the boards were: left "
          f"{board1:.3f} px, right {board2:.3f} px; whole image (extrapolated): "
          f"{whole1:.3f}, {whole2:.3f} px; R {rotation_error:.4f} deg, T {translation_error:.4f} mm "
          f"{np.round(calib.T - truth.T, 4).tolist()}, baseline {calib.baseline:.4f} vs "
          f"{truth.baseline:.4f} mm")
    assert focal_error < 4.0 and centre_error < 2.5
    assert abs(calib.D1[0] - truth.D1[0]) < 0.02 and abs(calib.D2[0] - truth.D2[0]) < 0.02
    # Where the boards were the camera maps rays within the principal point's uncertainty;
    # k2 and k3 extrapolate badly into the image corners no board reached.
    assert board1 < 3.0 and board2 < 3.0
    assert rotation_error < 0.3
    assert translation_error < 1.5
    assert abs(calib.baseline - truth.baseline) < 0.3


def test_estimated_calibration_aligns_rows_within_a_tenth_of_a_pixel(capture, board,
                                                                      render_checkerboard_pair):
    """Rows of the *calibrated* (not the true) rectification, two ways.

    Exactly: true projections of dense points on three fresh board poses, mapped through
    the calibrated undistortion and rectification. In images: one of those poses
    rendered, rectified, its corners detected in both views (detection adds ~0.03 px).
    """
    truth, calib = capture["truth"], capture["calib"]
    poses = default_board_poses(3, board.distance_mm, np.random.default_rng(99), calib=truth,
                                max_shift_mm=SHIFT_MM)
    u, v = np.meshgrid(np.linspace(-80, 80, 33), np.linspace(-50, 50, 21))
    on_board = np.stack([u.ravel(), v.ravel(), np.zeros(u.size), np.ones(u.size)])
    grid = np.concatenate([(pose @ on_board)[:3].T for pose in poses])
    rows = []
    for K, D, T, R_rect, P, Kc, Dc in (
            (truth.K1, truth.D1, np.eye(4), calib.R1, calib.P1, calib.K1, calib.D1),
            (truth.K2, truth.D2, make_transform(truth.R, truth.T), calib.R2, calib.P2, calib.K2,
             calib.D2)):
        raw, _ = cv2.projectPoints(grid, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, D)
        rectified = cv2.undistortPointsIter(raw, Kc, Dc, R_rect, P, (
            cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
        rows.append(rectified.reshape(-1, 2)[:, 1])
    exact = np.abs(rows[0] - rows[1])

    left, right = rectify_pair(calib, *render_checkerboard_pair(truth, poses[1]))
    found_left = detect_corners(left, board.inner_corners)
    found_right = detect_corners(right, board.inner_corners)
    imaged = found_left[:, 1] - found_right[:, 1]
    print(f"\nrow misalignment, calibrated rectification: exact on the boards max "
          f"{exact.max():.4f} px, RMS {np.sqrt((exact**2).mean()):.4f} px; from detected "
          f"corners RMS {np.sqrt((imaged**2).mean()):.4f} px, mean {imaged.mean():.4f} px, "
          f"max {np.abs(imaged).max():.4f} px")
    assert exact.max() <= 0.1
    assert np.sqrt((imaged**2).mean()) <= 0.1 and abs(imaged.mean()) <= 0.05


def test_calibration_board_poses_and_order_match_the_renderer(capture, board):
    """The detected corners are in the board frame of the simulator, without reversal."""
    truth, (left, _) = capture["truth"], capture["views"][0]
    T = capture["poses"][0]
    expected, _ = cv2.projectPoints(board_points(board.inner_corners, board.square_mm),
                                    cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], truth.K1, truth.D1)
    found = detect_corners(left, board.inner_corners)
    error = np.linalg.norm(found - expected.reshape(-1, 2), axis=1)
    print(f"\ncorner error vs projection: RMS {np.sqrt((error**2).mean()):.4f} px, "
          f"max {error.max():.4f} px")
    assert error.max() < 0.15


def test_rectified_size_and_report(capture):
    calib, report = capture["calib"], capture["report"]
    assert calib.rect_size == report.rect_size == tuple(RECT_SIZE)
    assert report.raw_size == capture["truth"].raw_size
    assert report.baseline == pytest.approx(calib.baseline)
    assert report.focal == pytest.approx(calib.focal)
    assert report.doffs == pytest.approx(calib.P2[0, 2] - calib.P1[0, 2])


def _noisy_corners(capture, board, n_views, sigma_px, rng) -> tuple:
    """The left and right corners of the capture's first `n_views` poses, exact projections
    plus N(0, sigma_px²) noise: two lists of (cols·rows, 2) arrays."""
    truth = capture["truth"]
    n_corners = board.inner_corners[0] * board.inner_corners[1]
    return tuple(
        np.split(_true_corners(capture["poses"][:n_views], K, D, T, board)
                 + rng.normal(0.0, sigma_px, (n_views * n_corners, 2)), n_views)
        for K, D, T in ((truth.K1, truth.D1, np.eye(4)),
                        (truth.K2, truth.D2, make_transform(truth.R, truth.T))))


def test_bad_view_is_rejected_and_the_pair_recalibrated(capture, board):
    """Exact corner projections with 0.02 px noise; one view's right corners get 1.5 px."""
    truth, rng, n_views = capture["truth"], np.random.default_rng(3), 6
    lefts, rights = _noisy_corners(capture, board, n_views, 0.02, rng)
    rights[3] = rights[3] + rng.normal(0.0, 1.5, rights[3].shape)
    fit = calibrate_from_corners(lefts, rights, board.inner_corners, board.square_mm,
                                 truth.raw_size)
    print(f"\nview RMS {np.round(fit.view_rms, 3).tolist()}, final RMS {fit.rms:.4f}")
    assert fit.used.tolist() == [k != 3 for k in range(n_views)]
    assert fit.view_rms[3].max() > 0.5 and fit.rms < 0.05


def test_a_view_far_worse_than_a_precise_calibration_is_rejected(capture, board):
    """Views at 0.015 px, one view's left corners at 0.2 px: 13 times the median and below a
    real rig's typical view, but not a view of this calibration (its combined RMS, 0.14 px,
    passed the former 0.25 px floor)."""
    truth, rng, n_views = capture["truth"], np.random.default_rng(5), 8
    lefts, rights = _noisy_corners(capture, board, n_views, 0.015, rng)
    lefts[5] = lefts[5] + rng.normal(0.0, 0.2 / np.sqrt(2), lefts[5].shape)
    fit = calibrate_from_corners(lefts, rights, board.inner_corners, board.square_mm,
                                 truth.raw_size)
    assert fit.used.tolist() == [k != 5 for k in range(n_views)]
    assert 0.1 < np.sqrt(np.mean(fit.view_rms[5] ** 2)) < 0.25


def test_board_with_three_circle_marker_is_detected(sensor2_truth, board, render_checkerboard_pair):
    truth = sensor2_truth(SCALE)
    pose = default_board_poses(1, board.distance_mm, np.random.default_rng(1), calib=truth)[0]
    left, _ = render_checkerboard_pair(truth, pose, marker=True)
    plain = detect_corners(left, board.inner_corners)
    required = detect_corners(left, board.inner_corners,
                              flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_MARKER)
    expected, _ = cv2.projectPoints(board_points(board.inner_corners, board.square_mm),
                                    cv2.Rodrigues(pose[:3, :3])[0], pose[:3, 3], truth.K1, truth.D1)
    assert plain is not None and required is not None
    assert np.abs(plain - expected.reshape(-1, 2)).max() < 0.2


def _sb_corners(image, inner_corners):
    """The corners the way detect_corners found them before its quick search:
    findChessboardCornersSB refined once."""
    found, corners = cv2.findChessboardCornersSB(image, inner_corners, flags=DETECTION_FLAGS)
    assert found
    return refine_corners(image, corners.reshape(-1, 2).astype(float), inner_corners)


@pytest.mark.parametrize("scale", [0.5, 1.0])  # the demo's images and full size
def test_quick_search_gives_the_sb_corners_in_their_order(sensor2_truth, board, scale,
                                                         monkeypatch):
    """The classic detector's corners, reordered and refined twice, agree with the refined
    findChessboardCornersSB ones to 0.01 px on boards turned every way and rendered as the
    simulator does (4 × 4 samples per pixel, noise 1 grey level), and are as close to the
    exact corners; findChessboardCornersSB is not called."""
    truth = sensor2_truth(scale)
    poses = default_board_poses(4, board.distance_mm, np.random.default_rng(11), calib=truth,
                                max_shift_mm=SHIFT_MM)
    turns = [make_transform(cv2.Rodrigues(np.array([0.0, 0.0, angle]))[0], [0.0, 0.0, 0.0])
             for angle in np.deg2rad([0.0, 100.0, 180.0, 260.0])]
    poses = [pose @ turn for pose, turn in zip(poses, turns)]  # turned in the board plane
    views = render_checkerboard_views(truth, poses, board.inner_corners, board.square_mm,
                                      supersample=4, noise=1.0, rng=np.random.default_rng(2))
    exact = _true_corners(poses, truth.K1, truth.D1, np.eye(4), board).reshape(len(poses), -1, 2)
    expected = [_sb_corners(left, board.inner_corners) for left, _ in views]

    def no_sb(*args, **kwargs):
        raise AssertionError("findChessboardCornersSB called")

    monkeypatch.setattr(cv2, "findChessboardCornersSB", no_sb)
    for (left, _), want, true in zip(views, expected, exact):
        got = detect_corners(left, board.inner_corners)
        assert np.abs(got - want).max() < 0.01
        assert np.abs(want - true).max() < 0.1  # SB's order is the renderer's
        assert np.sqrt(((got - true) ** 2).mean()) < 1.2 * np.sqrt(((want - true) ** 2).mean())


def test_where_the_quick_search_fails_sb_searches(capture, board, monkeypatch):
    """No board for the classic detector, a half-turn symmetric board, or the marker
    required: findChessboardCornersSB's refined corners, as before."""
    left = capture["views"][0][0]
    expected = _sb_corners(left, board.inner_corners)
    monkeypatch.setattr(cv2, "findChessboardCorners", lambda *args, **kwargs: (False, None))
    np.testing.assert_array_equal(detect_corners(left, board.inner_corners), expected)
    monkeypatch.undo()
    calls = []
    original = cv2.findChessboardCorners
    monkeypatch.setattr(cv2, "findChessboardCorners",
                        lambda *args, **kwargs: calls.append(args) or original(*args, **kwargs))
    symmetric = (board.inner_corners[0] - 1, board.inner_corners[1])  # both even
    assert detect_corners(left, symmetric) is None  # SB wants the whole board
    with_marker = detect_corners(left, board.inner_corners,
                                 flags=DETECTION_FLAGS | cv2.CALIB_CB_MARKER)
    assert with_marker is None and calls == []  # this board has no marker


def test_given_calibration_file_wins_over_checkerboards(capture, sensor2_parameters, tmp_path):
    p = sensor2_parameters(SCALE)
    (tmp_path / "calibration").mkdir()
    save_yaml(tmp_path / "calibration" / "sensor2.yaml",
              {"K1": p["K1"], "D1": p["D1"], "K2": p["K2"], "D2": p["D2"], "R": p["R"],
               "T": p["T"], "image_size": list(p["raw_size"]), "rect_size": [680, 520]})
    calib, report = calibrate_from_capture(tmp_path, {"rect_size": [100, 100], "alpha": 0.5})
    assert calib.rect_size == (680, 520) and calib.alpha == 0.5
    assert report.source.endswith("sensor2.yaml") and report.rms is None and not report.views
    np.testing.assert_allclose(calib.K1, p["K1"])
    np.testing.assert_allclose(calib.R, p["R"], atol=1e-12)


# --- inputs that cannot be used -------------------------------------------------------------

def _blank_pairs(folder, count, size=(160, 120)):
    blank = np.full(size[::-1], 128, np.uint8)
    _write_pairs(folder, [(blank, blank)] * count)


def test_board_never_found_names_the_folder_and_the_pattern(tmp_path, board):
    folder = tmp_path / "calibration" / "stereo"
    _blank_pairs(folder, 3)
    with pytest.raises(InputError, match="never found.*inner_corners") as error:
        calibrate_from_capture(tmp_path, _config(board))
    assert error.value.path == str(folder)


def test_too_few_views(tmp_path, capture, board):
    folder = tmp_path / "calibration" / "stereo"
    _write_pairs(folder, capture["views"][:2])
    with pytest.raises(InputError, match="only 2 pair.*at least 3"):
        calibrate_from_capture(tmp_path, _config(board))


def test_images_of_different_sizes(tmp_path, capture, board):
    folder = tmp_path / "calibration" / "stereo"
    _write_pairs(folder, capture["views"][:3])
    write_image(folder / "right_002.png", np.zeros((100, 120), np.uint8))
    with pytest.raises(InputError, match="120x100 but .*must have the sensor's raw size") as error:
        calibrate_from_capture(tmp_path, _config(board))
    assert error.value.path.endswith("right_002.png")


def test_pair_without_partner_and_badly_named_files(tmp_path, board):
    folder = tmp_path / "calibration" / "stereo"
    _blank_pairs(folder, 3)
    (folder / "right_001.png").unlink()
    with pytest.raises(InputError, match="no matching right_001.png") as error:
        calibrate_from_capture(tmp_path, _config(board))
    assert error.value.path.endswith("left_001.png")
    (folder / "left_001.png").rename(folder / "left_1.png")
    with pytest.raises(InputError, match="three digits"):
        calibrate_from_capture(tmp_path, _config(board))


def test_missing_inputs_and_bad_configuration(tmp_path, board):
    with pytest.raises(InputError, match="no sensor2.yaml and no stereo/ folder"):
        calibrate_from_capture(tmp_path, _config(board))
    _blank_pairs(tmp_path / "calibration" / "stereo", 3)
    with pytest.raises(InputError, match="stereo_calibration.pattern: missing key") as error:
        calibrate_from_capture(tmp_path, {})
    assert error.value.path.endswith("capture.yaml")
    bad = _config(board)
    bad["pattern"]["square_mm"] = -1.0
    with pytest.raises(InputError, match="square_mm > 0"):
        calibrate_from_capture(tmp_path, bad)
    with pytest.raises(InputError, match="rect_size"):
        calibrate_from_capture(tmp_path, _config(board, rect_size=[10]))


def test_too_few_corner_views_in_memory(board):
    corners = board_points(board.inner_corners, board.square_mm)[:, :2]
    with pytest.raises(TranspecError, match="at least 3"):
        calibrate_from_corners([corners] * 2, [corners] * 2, board.inner_corners,
                               board.square_mm, (640, 480))


def test_parallel_corner_detection_equals_the_sequential_one(capture, board, tmp_path):
    """Same corners, bit for bit, whatever the order of the pairs; a blank pair undetected;
    progress once per pair."""
    folder = capture["root"] / "calibration" / "stereo"
    pairs = [(f"{k:03d}", folder / f"left_{k:03d}.png", folder / f"right_{k:03d}.png")
             for k in range(4)]
    blank = np.full(capture["views"][0][0].shape, 255, np.uint8)
    write_image(tmp_path / "left_blank.png", blank)
    pairs.append(("blank", tmp_path / "left_blank.png", pairs[0][2]))
    size = capture["truth"].raw_size
    expected = [[detect_corners(read_grey(path), board.inner_corners) for path in (left, right)]
                for _, left, right in pairs]
    expected[-1] = [None, None]  # the right image is not searched without the left
    for order in (pairs, pairs[::-1]):
        calls = []
        searches = [PairSearch(name, left, right, size, board.inner_corners, DETECTION_FLAGS)
                    for name, left, right in order]
        found = detect_pairs(searches, lambda *call: calls.append(call), workers=2)
        wanted = expected if order is pairs else expected[::-1]
        for got, want in zip(found, wanted, strict=True):
            for got_side, want_side in zip(got, want, strict=True):
                assert (got_side is None) == (want_side is None)
                if want_side is not None:
                    np.testing.assert_array_equal(got_side, want_side)
        assert [done for _, done, _ in calls] == list(range(len(pairs)))
        assert sorted(stage.split()[-1] for stage, _, _ in calls) == sorted(
            name for name, _, _ in pairs)
