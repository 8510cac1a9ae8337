"""annotate --images: raw and undistorted images beside the rectified ones, with an OpenCV
calibration from which OpenCV itself rectifies the raw images into ours."""

import dataclasses
import shutil

import cv2
import numpy as np
import pytest

from transpec3d.annotate.params import AnnotateParams
from transpec3d.capture.layout import sensor2_image_name
from transpec3d.cli import main
from transpec3d.dataset import StereoDataset
from transpec3d.dataset.layout import read_manifest, sha256_file
from transpec3d.errors import InputError, ParameterError
from transpec3d.io.image import read_grey, read_image
from transpec3d.pipeline.annotate import annotate_capture
from transpec3d.stereo.rectify import rectify_calibration

import synthetic_capture as sc
from png_rows import png_scanlines

ALL = ("rectified", "undistorted", "raw")


def _distorted_rig():
    """The test rig with lens distortion and a slightly convergent right camera, so that
    undistorting and rectifying both move pixels."""
    rig = sc.make_rig()
    K = rig.sensor2.K1
    R, _ = cv2.Rodrigues(np.array([0.01, -0.03, 0.005]))
    sensor2 = rectify_calibration(K, [-0.12, 0.04, 0.001, -0.0005, 0.0], K,
                                  [0.08, -0.02, 0.0, 0.001, 0.0], R, [-60.0, 0.5, 1.0],
                                  sc.RAW_SIZE)
    return dataclasses.replace(rig, sensor2=sensor2)


@pytest.fixture(scope="module")
def annotated(tmp_path_factory):
    root = tmp_path_factory.mktemp("images")
    rig = _distorted_rig()
    capture = sc.make_capture(root / "capture", sc.make_rig(), 2, 2)
    rig_path = sc.save_test_rig(root / "rig.yaml", rig)
    result = annotate_capture(capture, rig_path, root / "ds", AnnotateParams(images=ALL),
                              workers=1)
    return root, capture, rig_path, result


def test_raw_and_undistorted_images_are_written_and_recorded(annotated):
    root, capture, _, result = annotated
    assert result.annotated == ["scene_000", "scene_001"]
    manifest = read_manifest(root / "ds")
    assert manifest.parameters["images"] == list(ALL)
    folder = root / "ds" / "scenes" / "scene_001"
    entry = manifest.scene("scene_001")
    assert entry.images == list(ALL)
    for name in ("im0_01.png", "undistorted/im1_01.png", "raw/im0_00.png", "calib_opencv.yml"):
        assert entry.files[name] == sha256_file(folder / name)
    raw = read_image(folder / "raw" / "im1_01.png")
    captured = read_grey(capture / "scenes" / "scene_001" / "sensor2"
                         / sensor2_image_name("right", 1))
    np.testing.assert_array_equal(raw, captured)
    stored = cv2.FileStorage(str(folder / "calib_opencv.yml"), cv2.FILE_STORAGE_READ)
    K1, D1 = stored.getNode("K1").mat(), stored.getNode("D1").mat()
    undistorted = read_image(folder / "undistorted" / "im0_01.png")
    # cv2.undistort's own maps are fixed point (1/32 px): build float ones, as it would
    maps = cv2.initUndistortRectifyMap(K1, D1, None, K1, sc.RAW_SIZE, cv2.CV_32FC1)
    expected = cv2.remap(read_image(folder / "raw" / "im0_01.png"), *maps, cv2.INTER_LINEAR)
    assert np.abs(undistorted.astype(int) - expected).max() <= 1
    assert np.abs(undistorted.astype(int) - read_image(folder / "raw" / "im0_01.png")).max() > 10


def test_opencv_rectifies_the_raw_images_into_ours(annotated):
    """cv2.stereoRectify from the stored K, D, R, T gives the stored R1 R2 P1 P2 Q, and
    cv2.remap of the raw images with them gives our rectified images (<= 1 grey level)."""
    root = annotated[0]
    folder = root / "ds" / "scenes" / "scene_000"
    stored = cv2.FileStorage(str(folder / "calib_opencv.yml"), cv2.FILE_STORAGE_READ)
    node = {name: stored.getNode(name).mat() for name in
            ("K1", "D1", "K2", "D2", "R", "T", "R1", "R2", "P1", "P2", "Q", "image_size",
             "rect_size")}
    raw_size = tuple(int(v) for v in node["image_size"].ravel())
    rect_size = tuple(int(v) for v in node["rect_size"].ravel())
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        node["K1"], node["D1"], node["K2"], node["D2"], raw_size, node["R"], node["T"],
        flags=int(stored.getNode("flags").real()), alpha=stored.getNode("alpha").real(),
        newImageSize=rect_size)
    for name, value in (("R1", R1), ("R2", R2), ("P1", P1), ("P2", P2), ("Q", Q)):
        np.testing.assert_allclose(value, node[name], atol=1e-9, err_msg=name)
    for view, (K, D, R, P) in enumerate(((node["K1"], node["D1"], R1, P1),
                                         (node["K2"], node["D2"], R2, P2))):
        maps = cv2.initUndistortRectifyMap(K, D, R, P, rect_size, cv2.CV_32FC1)
        for lighting in (0, 1):
            raw = read_image(folder / "raw" / f"im{view}_{lighting:02d}.png")
            ours = read_image(folder / f"im{view}_{lighting:02d}.png")
            opencv = cv2.remap(raw, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            assert np.abs(opencv.astype(int) - ours).max() <= 1, (view, lighting)
            assert ours.std() > 5  # real image content, not an empty frame


def test_camera_images_are_stored_uncompressed_and_masks_compressed(annotated):
    root, _, _, _ = annotated
    folder = root / "ds" / "scenes" / "scene_001"
    for name in ("im0_01.png", "im1_00.png", "undistorted/im0_01.png"):
        stored, rows = png_scanlines(folder / name)
        assert stored >= rows.size and set(rows[:, 0].tolist()) == {0}, name
        np.testing.assert_array_equal(rows[:, 1:], read_image(folder / name))
    stored, rows = png_scanlines(folder / "mask0.png")
    assert stored < rows.size / 10


def test_rerun_keeps_the_scenes_and_loader_reads_each_kind(annotated):
    root, capture, rig_path, _ = annotated
    again = annotate_capture(capture, rig_path, root / "ds", AnnotateParams(images=ALL),
                             workers=1)
    assert again.annotated == [] and again.skipped == ["scene_000", "scene_001"]
    width, height = sc.RAW_SIZE
    for kind in ALL:
        sample = StereoDataset(root / "ds", images=kind)[1]
        np.testing.assert_array_equal(sample["left"][0], read_image(
            root / "ds" / "scenes" / "scene_001" / {"rectified": "", "undistorted": "undistorted/",
                                                   "raw": "raw/"}[kind] / "im0_00.png"))
    assert StereoDataset(root / "ds", images="raw")[0]["left"].shape == (1, height, width)


def test_raw_only_data_set(annotated, tmp_path):
    _, capture, rig_path, _ = annotated
    annotate_capture(capture, rig_path, tmp_path / "ds", AnnotateParams(images=("raw",)),
                     workers=1)
    folder = tmp_path / "ds" / "scenes" / "scene_000"
    assert not list(folder.glob("im0_*.png")) and not (folder / "undistorted").exists()
    assert sorted(p.name for p in (folder / "raw").iterdir()) == [
        "im0_00.png", "im0_01.png", "im1_00.png", "im1_01.png"]
    assert (folder / "calib_opencv.yml").is_file() and (folder / "disp0GT.pfm").is_file()
    assert len(StereoDataset(tmp_path / "ds", images="raw")) == 2
    with pytest.raises(InputError, match="scene 'scene_000' holds no rectified images"):
        StereoDataset(tmp_path / "ds")


def test_raw_grey_pngs_are_copied_and_colour_ones_stored_grey(annotated, tmp_path):
    _, capture, rig_path, _ = annotated
    copy = tmp_path / "capture"
    shutil.copytree(capture, copy)
    images = copy / "scenes" / "scene_000" / "sensor2"
    left, right = (images / sensor2_image_name(side, 0) for side in ("left", "right"))
    grey = read_image(left)
    assert grey.dtype == np.uint8 and grey.ndim == 2
    bgr = np.stack([grey, grey // 2, 255 - grey], axis=-1)  # to_grey8's weights apply
    assert cv2.imwrite(str(left), bgr)
    annotate_capture(copy, rig_path, tmp_path / "ds", AnnotateParams(images=("raw",)),
                     workers=1)
    raw = tmp_path / "ds" / "scenes" / "scene_000" / "raw"
    assert (raw / "im1_00.png").read_bytes() == right.read_bytes()
    np.testing.assert_array_equal(read_image(raw / "im0_00.png"), read_grey(left))
    assert read_image(raw / "im0_00.png").ndim == 2


def test_bad_image_kinds_are_refused(tmp_path, capsys):
    assert AnnotateParams().images == ("rectified",)
    with pytest.raises(ParameterError, match="images: expected one or more of rectified, "
                                             "undistorted, raw, got"):
        AnnotateParams(images=("rectified", "jpeg"))
    code = main(["annotate", str(tmp_path / "capture"), "--rig", str(tmp_path / "rig.yaml"),
                 "-o", str(tmp_path / "ds"), "--images", "rectified,jpeg"])
    err = capsys.readouterr().err
    assert code == 2 and "--images: expected one or more of" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "ds").exists()


def test_export_and_evaluate_need_rectified_images_and_say_so(annotated, tmp_path):
    from transpec3d.pipeline.evaluate import EvaluateParams, evaluate_dataset
    from transpec3d.pipeline.export import export_dataset

    root, capture, rig_path, _ = annotated
    export_dataset(root / "ds", tmp_path / "mb", "middlebury")  # all kinds: rectified copied
    assert (tmp_path / "mb" / "scene_000_01" / "im1.png").read_bytes() == (
        root / "ds" / "scenes" / "scene_000" / "im1_01.png").read_bytes()
    annotate_capture(capture, rig_path, tmp_path / "raw", AnnotateParams(images=("raw",)),
                     workers=1)
    message = "scene 'scene_000' holds no rectified images (it holds raw; annotate --images)"
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        export_dataset(tmp_path / "raw", tmp_path / "kitti", "kitti")
    with pytest.raises(InputError, match="holds no rectified images"):
        evaluate_dataset(tmp_path / "raw", EvaluateParams(method="sgbm"), out=tmp_path / "ev")
