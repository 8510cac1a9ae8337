"""``transpec3d check``: a sound capture passes; each of many broken copies of it (one fault
each, and one with six at once) gets every fault reported, one line each naming the file,
with exit status 2, no traceback and nothing written; ``annotate`` and ``calibrate`` refuse
the same captures before writing anything."""

import hashlib
import json
import shutil

import numpy as np
import pytest
import synthetic_capture as sc

from transpec3d.capture.check import check_capture, pinhole_residuals, refuse_errors
from transpec3d.capture.scenes import scene_jobs
from transpec3d.cli import main
from transpec3d.dataset.materials import MATERIAL_KINDS
from transpec3d.io.image import write_image
from transpec3d.io.ply import read_ply, write_ply
from transpec3d.io.yamlio import load_yaml, save_yaml

SCENE0, SCENE1, SCENE2 = (f"scenes/scene_{i:03d}" for i in range(3))


def make_sound_capture(root, rig):
    """The synthetic capture with everything ``calibrate`` reads (scans of random points:
    ``check`` reads them, it fits nothing)."""
    capture = sc.make_capture(root, rig, 3, 2, with_cloud=True)
    config = load_yaml(capture / "capture.yaml")
    config["specimens"] = {"ball_diameter_mm": 30.0, "hemisphere_diameter_mm": 40.0,
                           "hemisphere_centres_mm": [[-30, 31, 0], [31, 29.5, 0],
                                                     [-28.5, -29, 0], [30.5, -27.5, 0]]}
    save_yaml(capture / "capture.yaml", config)
    calib = rig.sensor2
    calibration = capture / "calibration"
    calibration.mkdir()
    save_yaml(calibration / "sensor2.yaml", {"K1": calib.K1, "D1": calib.D1, "K2": calib.K2,
                                             "D2": calib.D2, "R": calib.R, "T": calib.T,
                                             "image_size": list(calib.raw_size)})
    rng = np.random.default_rng(3)
    for name in ("axis/sphere_00.ply", "axis/sphere_01.ply", "axis/sphere_02.ply",
                 "angle/prism_0.ply", "angle/prism_1.ply", "wcs/sensor1.ply",
                 "wcs/sensor2.ply"):
        (calibration / name).parent.mkdir(exist_ok=True)
        points = rng.normal(size=(200, 3))
        write_ply(calibration / name, {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]})
    return capture


@pytest.fixture(scope="module")
def sound(tmp_path_factory):
    root = tmp_path_factory.mktemp("sound")
    rig = sc.make_rig()
    return make_sound_capture(root / "capture", rig), sc.save_test_rig(root / "rig.yaml", rig)


@pytest.fixture()
def broken(sound, tmp_path):
    """A fresh copy of the sound capture to break."""
    capture, rig_path = sound
    copy = tmp_path / "capture"
    shutil.copytree(capture, copy)
    return copy, rig_path


def _edit_yaml(path, change):
    data = load_yaml(path)
    change(data)
    save_yaml(path, data)


def _edit_ply(path, change):
    columns = read_ply(path)
    write_ply(path, change(columns))


def _set(key_path, value):
    def change(data):
        *parents, last = key_path
        for key in parents:
            data = data[key]
        data[last] = value
    return change


def _delete(key_path):
    def change(data):
        *parents, last = key_path
        for key in parents:
            data = data[key]
        del data[last]
    return change


def _column(name, function):
    def change(columns):
        columns[name] = function(columns[name])
        return columns
    return change


def _nan_points(columns):
    columns["z"] = columns["z"].copy()
    columns["z"][:7] = np.nan
    return columns


def _duplicate_cell(columns):
    columns["raster_x"] = columns["raster_x"].copy()
    columns["raster_y"] = columns["raster_y"].copy()
    columns["raster_x"][1], columns["raster_y"][1] = columns["raster_x"][0], columns["raster_y"][0]
    return columns


def _shuffled_raster(columns):
    order = np.random.default_rng(0).permutation(len(columns["x"]))
    for name in ("raster_x", "raster_y"):
        columns[name] = columns[name][order]
    return columns


def _truncate(path, count):
    """Cut the last `count` bytes off `path` (a negative count appends zero bytes)."""
    data = path.read_bytes()
    path.write_bytes(data[:-count] if count > 0 else data + bytes(-count))


def _image(height, width):
    return np.zeros((height, width), np.uint8)


# Each fault: (what it does to the capture, the file its line names, words of the line).
ERROR_FAULTS = {
    "capture.yaml missing": (lambda c: (c / "capture.yaml").unlink(),
                             "capture.yaml", "no such file"),
    "format_version 2": (lambda c: _edit_yaml(c / "capture.yaml", _set(["format_version"], 2)),
                         "capture.yaml", "format_version: this version reads 1"),
    "format_version missing": (lambda c: _edit_yaml(c / "capture.yaml",
                                                    _delete(["format_version"])),
                               "capture.yaml", "format_version: missing key"),
    "base_mm not a number": (lambda c: _edit_yaml(c / "capture.yaml",
                                                  _set(["sensor1"], {"base_mm": "wide"})),
                             "capture.yaml", "sensor1.base_mm: expected a number"),
    "volume of two numbers": (lambda c: _edit_yaml(c / "capture.yaml", _set(
        ["measuring_volume_wcs", "min"], [0, 0])), "capture.yaml", "measuring_volume_wcs.min"),
    "background word unknown": (lambda c: _edit_yaml(c / "capture.yaml",
                                                     _set(["background"], "sometimes")),
                                "capture.yaml", "background must be none, auto"),
    "ball diameter missing": (lambda c: _edit_yaml(c / "capture.yaml", _delete(
        ["specimens", "ball_diameter_mm"])), "capture.yaml", "specimens.ball_diameter_mm: "
                                                             "missing key"),
    "no scenes folder": (lambda c: shutil.rmtree(c / "scenes"), "scenes",
                         "no scenes folder"),
    "scene.yaml missing": (lambda c: (c / SCENE1 / "scene.yaml").unlink(),
                           f"{SCENE1}/scene.yaml", "no such file"),
    "scene.yaml not YAML": (lambda c: (c / SCENE1 / "scene.yaml").write_text("a: [1,\n"),
                            f"{SCENE1}/scene.yaml", "YAML"),
    "table angle missing": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml",
                                                 _delete(["table_angle_deg"])),
                            f"{SCENE0}/scene.yaml", "table_angle_deg: missing key"),
    "objects not mappings": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml",
                                                  _set(["objects"], ["ball"])),
                             f"{SCENE0}/scene.yaml", "objects: expected a list of mappings"),
    "lighting out of range": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml",
                                                   _set(["lightings"], [0, 200])),
                              f"{SCENE0}/scene.yaml", "lightings: expected a list of integers"),
    "images path leaves the scene": (lambda c: _edit_yaml(c / SCENE2 / "scene.yaml", _set(
        ["captures"], [{"table_angle_deg": 30.0, "images": "../../x"}])),
        f"{SCENE2}/scene.yaml", "must be a path inside the scene folder"),
    "sensor1.ply missing": (lambda c: (c / SCENE2 / "sensor1.ply").unlink(),
                            f"{SCENE2}/sensor1.ply", "missing"),
    "sensor1.ply not PLY": (lambda c: (c / SCENE2 / "sensor1.ply").write_bytes(b"hello"),
                            f"{SCENE2}/sensor1.ply", "PLY"),
    "raster_y missing": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", lambda cols: {
        k: v for k, v in cols.items() if k != "raster_y"}), f"{SCENE1}/sensor1.ply",
        "raster_y: property missing"),
    "raster_x float": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _column(
        "raster_x", lambda v: v.astype(np.float32))), f"{SCENE1}/sensor1.ply",
        "raster_x: is float32"),
    "x integer": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _column(
        "x", lambda v: np.round(v).astype(np.int32))), f"{SCENE1}/sensor1.ply", "x: is int32"),
    "NaN points": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _nan_points),
                   f"{SCENE1}/sensor1.ply", "7 points are NaN or inf"),
    "duplicate raster index": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply",
                                                   _duplicate_cell),
                               f"{SCENE1}/sensor1.ply", "2 points share 1 raster cells"),
    "negative raster index": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _column(
        "raster_x", lambda v: v - 3)), f"{SCENE1}/sensor1.ply", "raster indices are negative"),
    "raster beyond the rig's": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _column(
        "raster_y", lambda v: v + 10)), f"{SCENE1}/sensor1.ply",
        "beyond the rig's sensor1 raster 160x120"),
    "raster index far out": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply", _column(
        "raster_x", lambda v: v + (1 << 30))), f"{SCENE1}/sensor1.ply",
        "beyond the rig's sensor1 raster"),
    "raster not a pinhole view": (lambda c: _edit_ply(c / SCENE1 / "sensor1.ply",
                                                      _shuffled_raster),
                                  f"{SCENE1}/sensor1.ply", "not a pinhole view of the points"),
    # check reads the header and the size; annotate the data, with the same reader
    "sensor2 cloud truncated": (lambda c: _truncate(c / SCENE0 / "sensor2_cloud.ply", 5),
                                f"{SCENE0}/sensor2_cloud.ply", "truncated PLY data"),
    "sensor2 cloud too long": (lambda c: _truncate(c / SCENE0 / "sensor2_cloud.ply", -12),
                               f"{SCENE0}/sensor2_cloud.ply", "12 bytes after the last element"),
    "right image missing": (lambda c: (c / SCENE0 / "sensor2" / "right_01.png").unlink(),
                            f"{SCENE0}/sensor2/right_01.png", "sensor2 image missing"),
    "left and right sizes differ": (lambda c: write_image(
        c / SCENE0 / "sensor2" / "right_00.png", _image(120, 150)),
        f"{SCENE0}/sensor2/left_00.png", "is 160x120 but right_00.png is 150x120"),
    "lightings' sizes differ": (lambda c: [write_image(
        c / SCENE0 / "sensor2" / f"{side}_01.png", _image(120, 150)) for side in ("left",
                                                                                   "right")],
        f"{SCENE0}/sensor2", "the lightings' images differ in size"),
    "images not the rig's size": (lambda c: [write_image(
        c / SCENE2 / "sensor2" / f"{side}_{k:02d}.png", _image(60, 80)) for side in (
            "left", "right") for k in (0, 1)], f"{SCENE2}/sensor2/left_00.png",
        "the rig's sensor2 raw size is 160x120"),
    "table angle faces away": (lambda c: _edit_yaml(c / SCENE2 / "scene.yaml",
                                                    _set(["table_angle_deg"], 210.0)),
                               f"{SCENE2}/scene.yaml", "sensor2 looks at the side sensor1 did"),
    "prism scan missing": (lambda c: (c / "calibration" / "angle" / "prism_1.ply").unlink(),
                           "calibration/angle/prism_1.ply", "missing: save the prism scan"),
    "two ball scans": (lambda c: (c / "calibration" / "axis" / "sphere_02.ply").unlink(),
                       "calibration/axis", "found 2 ball scans"),
    "ball scan of 50 points": (lambda c: _edit_ply(
        c / "calibration" / "axis" / "sphere_01.ply", lambda cols: {
            k: v[:50] for k, v in cols.items()}), "calibration/axis/sphere_01.ply",
        "fewer than 100 valid points"),
    "sensor2.yaml without K1": (lambda c: _edit_yaml(c / "calibration" / "sensor2.yaml",
                                                     _delete(["K1"])),
                                "calibration/sensor2.yaml", "K1"),
}

WARNING_FAULTS = {
    "misspelt key": (lambda c: _edit_yaml(c / "capture.yaml", _set(["backgrund"], "none")),
                     "capture.yaml", "backgrund: unknown key (did you mean background?)"),
    "misspelt scene key": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml",
                                                _set(["lightnings"], [0])),
                           f"{SCENE0}/scene.yaml", "did you mean lightings?"),
    "material misspelt": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml", _set(
        ["objects"], [{"id": "ball", "material": "transparnt"}])), f"{SCENE0}/scene.yaml",
        "objects[0].material: 'transparnt' is not in the material table (did you mean "
        "transparent?)"),
    "material not given": (lambda c: _edit_yaml(c / SCENE0 / "scene.yaml", _set(
        ["objects"], [{"id": "ball"}])), f"{SCENE0}/scene.yaml", "objects[0].material: not given"),
    "extra file": (lambda c: (c / SCENE0 / "notes.txt").write_text("x"),
                   f"{SCENE0}/notes.txt", "not part of the capture layout"),
    "unused lighting": (lambda c: write_image(c / SCENE0 / "sensor2" / "left_05.png",
                                              _image(120, 160)),
                        f"{SCENE0}/sensor2/left_05.png", "not used: no listed lighting"),
}


def checksums(root):
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def run_check(capsys, capture, rig_path, *extra):
    status = main(["check", str(capture), "--rig", str(rig_path), *extra])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    return status, captured


def test_a_sound_capture_has_no_problem(sound, capsys):
    capture, rig_path = sound
    assert check_capture(capture, rig_path, known_materials=MATERIAL_KINDS) == []
    status, captured = run_check(capsys, capture, rig_path)
    assert status == 0 and "0 error(s), 0 warning(s)" in captured.out


def test_the_scenes_annotate_gets_from_the_check_are_the_capture_s(sound):
    capture, rig_path = sound
    sound_capture = refuse_errors(capture, rig_path, known_materials=MATERIAL_KINDS,
                                  purpose="annotate")
    assert sound_capture.warnings == []
    assert sound_capture.jobs == scene_jobs(capture) and len(sound_capture.jobs) == 3


def test_there_are_enough_broken_captures():
    assert len(ERROR_FAULTS) >= 25


@pytest.mark.parametrize("name", sorted(ERROR_FAULTS))
def test_each_error_is_reported_on_one_line_with_exit_2(broken, capsys, name):
    capture, rig_path = broken
    fault, file, words = ERROR_FAULTS[name]
    fault(capture)
    before = checksums(capture)
    status, captured = run_check(capsys, capture, rig_path)
    assert status == 2
    lines = [line for line in captured.out.splitlines() if line.startswith("error: ")]
    assert any(line.startswith(f"error: {file}: ") and words in line for line in lines), \
        captured.out
    assert "error(s)" in captured.err and checksums(capture) == before


@pytest.mark.parametrize("name", sorted(WARNING_FAULTS))
def test_each_warning_is_reported_and_passes(broken, capsys, name):
    capture, rig_path = broken
    fault, file, words = WARNING_FAULTS[name]
    fault(capture)
    status, captured = run_check(capsys, capture, rig_path)
    assert status == 0, captured.out
    assert [line for line in captured.out.splitlines() if line.startswith("warning: ")] == [
        line for line in captured.out.splitlines() if line.startswith(f"warning: {file}: ")
        and words in line], captured.out


SIX = ("base_mm not a number", "table angle missing", "NaN points", "right image missing",
       "prism scan missing")


def _six_faults(capture):
    for name in SIX:
        ERROR_FAULTS[name][0](capture)
    WARNING_FAULTS["misspelt key"][0](capture)


def test_six_faults_at_once_are_all_reported(broken, capsys):
    capture, rig_path = broken
    _six_faults(capture)
    before = checksums(capture)
    status, captured = run_check(capsys, capture, rig_path, "--json")
    assert status == 2
    summary = json.loads(captured.out)
    assert (summary["errors"], summary["warnings"]) == (5, 1)
    lines = [f"{p['severity']}: {p['file']}: {p['key'] + ': ' if p['key'] else ''}"
             f"{p['message']}" for p in summary["problems"]]
    for name in SIX:
        _, file, words = ERROR_FAULTS[name]
        assert sum(line.startswith(f"error: {file}: ") and words in line for line in lines) == 1
    assert any("backgrund" in line for line in lines if line.startswith("warning: "))
    assert all(p["hint"] for p in summary["problems"])
    assert checksums(capture) == before


def test_annotate_and_calibrate_refuse_before_writing(broken, capsys, tmp_path):
    capture, rig_path = broken
    _six_faults(capture)
    before = checksums(capture)
    out = tmp_path / "dataset"
    assert main(["annotate", str(capture), "--rig", str(rig_path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not out.exists()
    # annotate does not read the calibration inputs: the other four errors
    assert "4 errors, nothing was written" in err
    assert err.count("\n  error: ") == 4 and "prism_1.ply" not in err
    assert main(["calibrate", str(capture), "-o", str(tmp_path / "rig.yaml")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not (tmp_path / "rig.yaml").exists()
    assert "2 errors" in err and "prism_1.ply" in err and "sensor1.base_mm" in err
    assert checksums(capture) == before


def test_quiet_still_lists_the_problems_on_stderr(broken, capsys):
    capture, rig_path = broken
    ERROR_FAULTS["NaN points"][0](capture)
    status, captured = run_check(capsys, capture, rig_path, "--quiet")
    assert status == 2 and captured.out == ""
    assert "error: scenes/scene_001/sensor1.ply: 7 points are NaN" in captured.err


def test_without_calibration_inputs_their_absence_is_a_warning(broken, capsys):
    capture, rig_path = broken
    shutil.rmtree(capture / "calibration")
    status, captured = run_check(capsys, capture, rig_path)
    assert status == 0
    assert [line for line in captured.out.splitlines() if line.startswith("warning")] == [
        "warning: calibration: no calibration inputs (calibrate needs it; annotate with a given "
        "rig does not: capture.yaml's specimens, calibration/stereo/ or sensor2.yaml, axis/, "
        "angle/, wcs/)"]


def test_pinhole_residuals_of_a_raster_cloud_are_its_noise():
    rig = sc.make_rig()
    points, index = sc.sensor1_cloud(rig, 0)
    assert np.median(pinhole_residuals(points, index)) < 1e-6
    noisy = points + np.random.default_rng(1).normal(0, 0.02, points.shape)
    assert np.median(pinhole_residuals(noisy, index)) < 0.05


def test_sensor1_figures_of_a_kind_the_material_table_lacks_are_an_error(tmp_path):
    save_yaml(tmp_path / "capture.yaml", {
        "format_version": 1,
        "sensor1": {"base_mm": 100.0, "materials": {"glass": {"noise_factor": 2.0},
                                                    "translucent": {"noise_factor": 2.0}}}})
    problems = check_capture(tmp_path, known_materials=["translucent"], purpose="annotate")
    keyed = [(p.severity, p.key, p.message) for p in problems if p.key
             and p.key.startswith("sensor1")]
    assert keyed == [("error", "sensor1.materials.glass", "unknown material kind")]
