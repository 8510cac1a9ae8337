"""Reading given stereo calibrations: OpenCV FileStorage YAML/XML and plain YAML."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from transpec3d.errors import InputError
from transpec3d.geometry.transform import rotation_about_axis
from transpec3d.io.yamlio import save_yaml
from transpec3d.stereo.opencv_storage import read_stereo_parameters


@pytest.fixture()
def truth(sensor2_parameters):
    return sensor2_parameters(1.0)


def _write_storage(path, values: dict) -> None:
    """Write with OpenCV itself, so the file is what OpenCV tools produce."""
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in values.items():
        if isinstance(value, (int, float)):
            storage.write(key, value)
        elif isinstance(value, np.ndarray):
            storage.write(key, value)
        else:  # a sequence such as the image size
            storage.startWriteStruct(key, cv2.FileNode_SEQ)
            for item in value:
                storage.write("", item)
            storage.endWriteStruct()
    storage.release()


def _check(params, truth, rect_size=None, flags=None, alpha=None):
    for key in ("K1", "K2", "R", "T"):
        np.testing.assert_allclose(getattr(params, key), truth[key], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(params.D1, truth["D1"])
    np.testing.assert_array_equal(params.D2, truth["D2"])
    assert params.image_size == tuple(truth["raw_size"])
    assert (params.rect_size, params.flags, params.alpha) == (rect_size, flags, alpha)


@pytest.mark.parametrize("suffix", [".yaml", ".xml"])
def test_filestorage_yaml_and_xml(tmp_path, truth, suffix):
    path = tmp_path / f"sensor2{suffix}"
    _write_storage(path, {"K1": truth["K1"], "D1": truth["D1"].reshape(1, -1), "K2": truth["K2"],
                          "D2": truth["D2"].reshape(-1, 1), "R": truth["R"],
                          "T": truth["T"].reshape(3, 1), "image_size": list(truth["raw_size"]),
                          "rect_size": [1680, 1304], "flags": 1024, "alpha": 0.25})
    head = path.read_text()[:40]
    assert head.startswith("%YAML:1.0" if suffix == ".yaml" else "<?xml")
    _check(read_stereo_parameters(path), truth, (1680, 1304), 1024, 0.25)


def test_filestorage_with_opencv_sample_names(tmp_path, truth):
    """M1/M2, distCoeffs, image_width/image_height as OpenCV's stereo samples write them."""
    path = tmp_path / "sensor2.yml"
    _write_storage(path, {"M1": truth["K1"], "distCoeffs1": truth["D1"], "M2": truth["K2"],
                          "distCoeffs2": truth["D2"], "R": truth["R"], "T": truth["T"],
                          "image_width": truth["raw_size"][0], "image_height": truth["raw_size"][1]})
    _check(read_stereo_parameters(path), truth)


def test_plain_yaml_layouts(tmp_path, truth):
    path = tmp_path / "sensor2.yaml"
    save_yaml(path, {"cameraMatrix1": truth["K1"],                       # nested lists
                     "D1": truth["D1"],
                     "K2": truth["K2"].ravel(),                           # flat, row major
                     "dist2": {"rows": 1, "cols": 5, "dt": "d", "data": truth["D2"]},
                     "R": {"rows": 3, "cols": 3, "data": truth["R"].ravel()},
                     "T": truth["T"], "imageSize": list(truth["raw_size"]), "alpha": 1})
    _check(read_stereo_parameters(path), truth, alpha=1.0)


def test_standard_yaml_directive_is_plain_yaml(tmp_path, truth):
    path = tmp_path / "sensor2.yaml"
    save_yaml(path, {key: truth[key] for key in ("K1", "D1", "K2", "D2", "R", "T")}
              | {"image_size": list(truth["raw_size"])})
    path.write_text("%YAML 1.1\n---\n" + path.read_text())
    _check(read_stereo_parameters(path), truth)


def test_rotation_printed_with_few_digits_is_made_orthonormal(tmp_path, truth):
    path = tmp_path / "sensor2.yaml"
    values = {key: truth[key] for key in ("K1", "D1", "K2", "D2", "T")}
    values.update(R=np.round(truth["R"], 6), image_size=list(truth["raw_size"]))
    save_yaml(path, values)
    R = read_stereo_parameters(path).R
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R, truth["R"], atol=2e-6)


@settings(max_examples=25, deadline=None)
@given(fx=st.floats(100, 5000), cx=st.floats(0, 2000), k1=st.floats(-1, 1),
       angle=st.floats(-0.5, 0.5), base=st.floats(10, 500), xml=st.booleans())
def test_filestorage_round_trip(tmp_path_factory, fx, cx, k1, angle, base, xml):
    K = np.array([[fx, 0.0, cx], [0.0, fx * 1.01, cx * 0.7], [0.0, 0.0, 1.0]])
    D = np.array([k1, -k1 / 3, 1e-4, -2e-4, k1 / 10])
    R = rotation_about_axis(np.array([0.1, 1.0, 0.05]) / np.linalg.norm([0.1, 1.0, 0.05]), angle)
    T = np.array([-base, 0.3, 1.2])
    path = tmp_path_factory.mktemp("fs") / ("c.xml" if xml else "c.yaml")
    _write_storage(path, {"K1": K, "D1": D, "K2": K, "D2": D, "R": R, "T": T,
                          "imageSize": [1616, 1240]})
    params = read_stereo_parameters(path)
    np.testing.assert_array_equal(params.K1, K)
    np.testing.assert_array_equal(params.D2, D)
    np.testing.assert_allclose(params.R, R, atol=1e-12)
    np.testing.assert_array_equal(params.T, T)


# --- files that cannot be used ----------------------------------------------------------

def _plain(tmp_path, truth, **changes):
    values = {"K1": truth["K1"], "D1": truth["D1"], "K2": truth["K2"], "D2": truth["D2"],
              "R": truth["R"], "T": truth["T"], "image_size": list(truth["raw_size"])}
    values.update(changes)
    path = tmp_path / "sensor2.yaml"
    save_yaml(path, {k: v for k, v in values.items() if v is not None})
    return path


@pytest.mark.parametrize(("changes", "message"), [
    ({"K2": None}, r"missing K2 \(names looked for: K2: K2, M2, cameraMatrix2"),
    ({"image_size": None}, "missing image_size"),
    ({"K1": [[1.0, 0.0], [0.0, 1.0]]}, "K1: expected 3x3 numbers, got 2x2"),
    ({"K1": [[2400.0, 0, 800], [0, 2400.0, 600], [0, 0, 2.0]]}, "K1: expected a camera matrix"),
    ({"D1": [0.1, 0.2, 0.3]}, "D1: expected 4, 5, 8, 12, 14 distortion coefficients"),
    ({"R": np.diag([1.0, 1.0, 1.1])}, "R: rotation is not orthonormal"),
    ({"R": np.diag([1.0, 1.0, -1.0])}, "R: rotation has determinant -1"),
    ({"T": [0.0, 0.0, 0.0]}, "T: the baseline is zero"),
    ({"T": [1.0, "x", 2.0]}, "T: expected numbers"),
    ({"image_size": [1616.5, 1240]}, "image_size: expected"),
    ({"flags": 1.5}, "flags: expected an integer"),
    ({"M1": np.eye(3)}, "K1 and M1 both give K1 with different values"),
])
def test_bad_values_name_the_file_and_the_key(tmp_path, truth, changes, message):
    path = _plain(tmp_path, truth, **changes)
    with pytest.raises(InputError, match=message) as error:
        read_stereo_parameters(path)
    assert error.value.path == str(path)


def test_missing_and_unreadable_files(tmp_path, truth):
    with pytest.raises(InputError, match="no such file"):
        read_stereo_parameters(tmp_path / "absent.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("%YAML:1.0\nK1: !!opencv-matrix\n   rows: [3\n")
    with pytest.raises(InputError, match="FileStorage"):
        read_stereo_parameters(broken)
    wrong_yaml = tmp_path / "wrong.yaml"
    wrong_yaml.write_text("K1: [1, 2\n")
    with pytest.raises(InputError, match="YAML syntax error"):
        read_stereo_parameters(wrong_yaml)
