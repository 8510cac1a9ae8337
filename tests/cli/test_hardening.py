"""Issue 20: hostile inputs end in exit 2 and one line, never write outside or leave parts.

Every case checks: exit status 2, one stderr line naming the file or key, no traceback,
inputs unchanged (checksums before and after), and no partial output. The size bombs run
in a child process whose time and peak RSS are compared with the same command on a valid
tiny input.

Issue 20's cases and their tests (here unless named):
- annotate -o CAP / inside CAP: test_annotate_refuses_an_output_inside_the_capture;
  calibrate -o CAP/capture.yaml, -o in a missing folder: test_calibrate_checks_its_output_...;
  simulate -o holding its --rig-config/--scene: test_simulate_refuses_an_output_holding_...
- scene id ../../../x/s (report, evaluate): test_a_scene_id_that_escapes_is_refused;
  scene.yaml paths escaping: tests/capture/test_check.py (captures[].images ../../x),
  tests/io/test_outdir.py::test_checked_relative_path, test_plain_names
- scenes/scene_000 a link: test_annotate_refuses_a_scene_folder_that_is_a_link,
  tests/io/test_outdir.py::test_a_target_that_is_a_symbolic_link_is_refused_and_left_alone
- YAML alias bombs: test_yaml_alias_bombs, tests/io/test_yamlio.py::test_aliases_are_refused...
- PNG 24 000² bomb: test_png_bomb_as_a_prediction, test_png_bomb_as_a_sensor2_image;
  PNG/NPY headers of 100 000²: test_headers_declaring_100000_squared
- project -W/-H 10⁶: test_project_size_bomb; simulate raw_size 10⁷: test_simulate_raw_size_bomb
- JSON 100 000 deep: test_json_nested_100000_deep
- read-only / full output: test_project_into_an_unwritable_folder,
  test_project_on_a_really_full_disk, test_annotate_on_a_really_full_disk,
  tests/io/test_outdir.py::test_an_unwritable_folder_is_found_on_entry, test_a_real_full_disk;
  split where splits is a file: test_split_where_splits_is_a_file
- evaluate's bad second scene: test_evaluate_leaves_no_previews_after_a_bad_second_scene;
  report on damaged results: test_report_leaves_no_images_on_damaged_results
- left/right of different sizes, not the rig's raw_size:
  test_annotate_names_both_images_and_the_scene_of_a_wrong_size; camera3's image:
  test_annotate_checks_the_camera3_image_against_camera3
- random mutations of capture, rig file and data set: tests/cli/test_mutations.py (what it
  found: test_report_refuses_a_ground_truth_beyond_the_image,
  test_an_object_key_of_another_type_is_refused, test_annotate_on_a_really_full_disk)
"""

import errno
import hashlib
import json
import shutil
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from transpec3d.cli import main
from transpec3d.dataset import layout
from transpec3d.sim.randomdot import write_random_dot_dataset
from transpec3d.io import outdir
from transpec3d.io.pfm import write_pfm

import synthetic_capture as sc
from full_disk import tiny_tmpfs

BOMB_SECONDS = 2.0  # CPU seconds a refused bomb may cost beyond the valid input's run
BOMB_EXTRA_MB = 200


def checksums(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(capsys, *needles) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def png_of_zeros(width: int, height: int, bit_depth: int = 8, colour: int = 0) -> bytes:
    """A valid PNG of zeros, compressed without touching its decompressed size.

    Deflate blocks ended by a full flush do not depend on what came before, so the block of
    one chunk of zeros is repeated; the zlib checksum of n zeros is ``(n mod 65521) << 16 | 1``.
    """
    channels = {0: 1, 4: 2, 2: 3, 6: 4}[colour]
    total = height * (1 + width * channels * bit_depth // 8)
    chunk = 1 << 22
    compressor = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = compressor.compress(bytes(chunk)) + compressor.flush(zlib.Z_FULL_FLUSH)
    repeated = compressor.compress(bytes(chunk)) + compressor.flush(zlib.Z_FULL_FLUSH)
    count, rest = divmod(total, chunk)
    tail = compressor.compress(bytes(rest)) + compressor.flush(zlib.Z_FINISH)
    body = first + repeated * (count - 1) if count else b""
    idat = b"\x78\x01" + body + tail + struct.pack(">I", ((total % 65521) << 16) | 1)

    def png_chunk(kind, payload):
        return (struct.pack(">I", len(payload)) + kind + payload
                + struct.pack(">I", zlib.crc32(kind + payload)))

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", header) + png_chunk(b"IDAT", idat)
            + png_chunk(b"IEND", b""))


def with_declared_size(png: bytes, width: int, height: int) -> bytes:
    """`png` with its IHDR declaring another size (the data stays that of the original)."""
    header = struct.pack(">II", width, height) + png[24:29]
    ihdr = png[8:16] + header + struct.pack(">I", zlib.crc32(b"IHDR" + header))
    return png[:8] + ihdr + png[33:]


def npy_header_only(shape) -> bytes:
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {tuple(shape)}, }}"
    header += " " * (-(len(header) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode()


def run_measured(args: list[str]) -> tuple[int, str, float, float]:
    """Run the CLI in a child; exit status, stderr, the child's CPU seconds and peak RSS (MB).

    CPU seconds rather than wall-clock ones: a bomb's cost is the work it makes us do, and the
    other processes of a loaded machine (the test suite's own workers) do not add to it.
    """
    wrapper = textwrap.dedent("""
        import json, resource, subprocess, sys
        done = subprocess.run([sys.executable, "-c",
                               "from transpec3d.cli import entry_point; entry_point()",
                               *sys.argv[1:]], capture_output=True, text=True)
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        print(json.dumps([done.returncode, done.stderr, usage.ru_utime + usage.ru_stime,
                          usage.ru_maxrss / 1024]))
    """)
    done = subprocess.run([sys.executable, "-c", wrapper, *args], capture_output=True,
                          text=True, check=True)
    return tuple(json.loads(done.stdout))


def assert_fails_fast(bomb_args, baseline_args, needle):
    base_status, base_err, base_seconds, base_mb = run_measured(baseline_args)
    status, err, seconds, peak_mb = run_measured(bomb_args)
    print(f"{bomb_args[0]} bomb: {seconds:.2f} CPU-s, {peak_mb:.0f} MB peak; "
          f"baseline {base_seconds:.2f} CPU-s, {base_mb:.0f} MB (exit {base_status})")
    assert status == 2 and "Traceback" not in err and needle in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert seconds <= max(BOMB_SECONDS, base_seconds + BOMB_SECONDS)
    assert peak_mb <= base_mb + BOMB_EXTRA_MB


@pytest.fixture()
def dataset(tmp_path):
    root = tmp_path / "ds"
    write_random_dot_dataset(root, n_scenes=2, size=(64, 48), lightings=1, seed=3)
    return root


@pytest.fixture()
def capture(tmp_path):
    rig = sc.make_rig()
    root = sc.make_capture(tmp_path / "capture", rig, 1, 1)
    return root, sc.save_test_rig(tmp_path / "rig.yaml", rig)


# --- data loss and writes outside ----------------------------------------------------------


@pytest.mark.parametrize("output", ["", "sub"])
def test_annotate_refuses_an_output_inside_the_capture(capture, capsys, output):
    root, rig = capture
    before = checksums(root)
    out = root / output if output else root
    assert main(["annotate", str(root), "--rig", str(rig), "-o", str(out), "--workers", "1"]) == 2
    one_error_line(capsys, str(out), "the input", str(root))
    assert checksums(root) == before and not (root / "sub").exists()


def test_annotate_refuses_a_scene_folder_that_is_a_link(capture, tmp_path, capsys):
    root, rig = capture
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("keep")
    out = tmp_path / "set"
    (out / "scenes").mkdir(parents=True)
    (out / "scenes" / "scene_000").symlink_to(outside)
    assert main(["annotate", str(root), "--rig", str(rig), "-o", str(out), "--workers", "1"]) == 2
    one_error_line(capsys, "scene_000", "symbolic link")
    assert checksums(outside) == {"precious.txt": hashlib.sha256(b"keep").hexdigest()}
    assert sorted(p.name for p in (out / "scenes").iterdir()) == ["scene_000"]


@pytest.mark.parametrize("target", ["capture.yaml", "scenes/x.yaml", "missing/rig.yaml"])
def test_calibrate_checks_its_output_before_calibrating(capture, capsys, target, monkeypatch):
    root, _ = capture
    before = checksums(root)

    def calibration_started(*args, **kwargs):
        raise AssertionError("the capture was read before the output was checked")

    monkeypatch.setattr("transpec3d.pipeline.calibrate.refuse_unsound_capture",
                        calibration_started)
    assert main(["calibrate", str(root), "-o", str(root / target)]) == 2
    one_error_line(capsys, str(root / target))
    assert checksums(root) == before


@pytest.mark.parametrize("command", ["report", "evaluate"])
def test_a_scene_id_that_escapes_is_refused(dataset, tmp_path, capsys, command):
    manifest = json.loads((dataset / "dataset.json").read_text())
    manifest["scenes"][0]["id"] = "../../../x/s"
    (dataset / "dataset.json").write_text(json.dumps(manifest))
    before = checksums(tmp_path)
    args = {"report": ["report", str(dataset), "-o", str(tmp_path / "out")],
            "evaluate": ["evaluate", str(dataset), "--method", "bm", "-o", str(tmp_path / "out")]}
    assert main(args[command]) == 2
    one_error_line(capsys, "dataset.json", "scenes[0].id", "not a plain name")
    assert checksums(tmp_path) == before and not (tmp_path / "out").exists()


def test_simulate_refuses_an_output_holding_its_rig_or_scene_file(tmp_path, capsys):
    out = tmp_path / "sim"
    out.mkdir()
    config = out / "rig.yaml"
    config.write_text("sensor2:\n  raw_size: [320, 240]\n")
    scene = out / "sub" / "scene.yaml"
    scene.parent.mkdir()
    scene.write_text("objects: []\n")
    before = checksums(out)
    for args in (["--rig-config", str(config)], ["--scene", str(scene)]):
        assert main(["simulate", str(out), "--scenes", "1", "--scale", "0.1", *args]) == 2
        one_error_line(capsys, str(out), "contains the input", str(args[1]))
        assert checksums(out) == before and sorted(p.name for p in out.iterdir()) == [
            "rig.yaml", "sub"]


# --- nothing half-written ------------------------------------------------------------------


def test_evaluate_leaves_no_previews_after_a_bad_second_scene(dataset, tmp_path, capsys):
    predictions = tmp_path / "pred"
    for index, entry in enumerate(layout.read_manifest(dataset).scenes):
        folder = predictions / "scenes" / entry.id
        folder.mkdir(parents=True)
        shape = (48, 64) if index == 0 else (5, 5)
        write_pfm(folder / "disp0_00.pfm", np.ones(shape, np.float32))
    before = checksums(tmp_path)
    out = tmp_path / "out"
    assert main(["evaluate", str(dataset), "--predictions", str(predictions), "-o", str(out)]) == 2
    one_error_line(capsys, "scene_001", "disp0_00.pfm")
    assert not out.exists() and checksums(tmp_path) == before


def test_report_leaves_no_images_on_damaged_results(dataset, tmp_path, capsys):
    results = dataset / "evaluation" / "bm_full"
    results.mkdir(parents=True)
    (results / "results.json").write_text("{ damaged")
    before = checksums(dataset)
    assert main(["report", str(dataset)]) == 2
    one_error_line(capsys, "results.json")
    assert not (dataset / "report").exists() and checksums(dataset) == before


def test_report_refuses_a_ground_truth_beyond_the_image(dataset, tmp_path, capsys):
    # found by tests/cli/test_mutations.py: a PFM whose scale's sign was flipped is read
    # big-endian, and its 1e30 px disparities made the histogram's bincount fail
    gt = dataset / "scenes" / "scene_000" / "disp0GT.pfm"
    write_pfm(gt, np.full((48, 64), 1e30, np.float32))
    before = checksums(dataset)
    assert main(["report", str(dataset), "-o", str(tmp_path / "out")]) == 2
    one_error_line(capsys, str(gt), "1e+30 px", "image width of 64 px")
    assert not (tmp_path / "out").exists() and checksums(dataset) == before


@pytest.mark.parametrize("key, value", [("id", []), ("material", None)])
def test_an_object_key_of_another_type_is_refused(dataset, tmp_path, capsys, key, value):
    # found by tests/cli/test_mutations.py: report failed on a list id, a None material
    manifest = json.loads((dataset / "dataset.json").read_text())
    manifest["scenes"][1]["objects"][0][key] = value
    (dataset / "dataset.json").write_text(json.dumps(manifest))
    assert main(["report", str(dataset), "-o", str(tmp_path / "out")]) == 2
    one_error_line(capsys, "dataset.json", f"objects[0].{key} must be a string")
    assert not (tmp_path / "out").exists()


def test_split_where_splits_is_a_file(dataset, capsys):
    shutil.rmtree(dataset / "splits")
    (dataset / "splits").write_text("not a folder")
    before, names = checksums(dataset), sorted(p.name for p in dataset.iterdir())
    assert main(["split", str(dataset)]) == 2
    one_error_line(capsys, "splits", "exists as a file where a folder is needed")
    assert checksums(dataset) == before
    assert sorted(p.name for p in dataset.iterdir()) == names


@pytest.mark.parametrize("sizes", [((160, 120), (160, 100)), ((80, 60), (80, 60))])
def test_annotate_names_both_images_and_the_scene_of_a_wrong_size(capture, tmp_path, capsys,
                                                                  sizes):
    root, rig = capture
    images = root / "scenes" / "scene_000" / "sensor2"
    for side, (width, height) in zip(("left", "right"), sizes):
        (images / f"{side}_00.png").write_bytes(png_of_zeros(width, height))
    before = checksums(root)
    out = tmp_path / "set"
    assert main(["annotate", str(root), "--rig", str(rig), "-o", str(out), "--workers", "1"]) == 2
    line = one_error_line(capsys, str(images / "left_00.png"), "right_00.png", "scene_000")
    assert ("must have one size" if sizes[0] != sizes[1] else "raw size is 160x120") in line
    assert checksums(root) == before and not out.exists()


def test_annotate_checks_the_camera3_image_against_camera3(tmp_path, capsys):
    rig = sc.make_rig(camera3=True)
    root = sc.make_capture(tmp_path / "capture", rig, 1, 1, camera3=True)
    rig_file = sc.save_test_rig(tmp_path / "rig.yaml", rig)
    camera3 = root / "scenes" / "scene_000" / "camera3.png"
    camera3.write_bytes(png_of_zeros(100, 120))  # transposed: 120 x 100 expected
    out = tmp_path / "set"
    assert main(["annotate", str(root), "--rig", str(rig_file), "-o", str(out),
                 "--workers", "1"]) == 2
    one_error_line(capsys, str(camera3), "100x120", "expected 120x100")
    assert list((out / "scenes").iterdir()) == []  # annotate's resumable start, no scene


# --- operating-system errors ---------------------------------------------------------------


@pytest.fixture()
def cloud(tmp_path):
    from transpec3d.io.ply import write_ply

    points = {"x": np.array([0.0, 1.0, 0.0]), "y": np.array([0.0, 0.0, 1.0]),
              "z": np.array([1.0, 2.0, 3.0])}
    write_ply(tmp_path / "in.ply", points)
    return tmp_path / "in.ply"


@pytest.mark.parametrize("code, cause", [(errno.EACCES, "permission denied"),
                                         (errno.ENOSPC, "no space left on device")])
def test_project_into_an_unwritable_folder(cloud, tmp_path, capsys, monkeypatch, code, cause):
    # Tests run as root (chmod 0555 does not stop writes): the OS refuses through the stub.
    def refuse(*args, **kwargs):
        raise OSError(code, "refused")

    monkeypatch.setattr(outdir.tempfile, "mkdtemp", refuse)
    out = tmp_path / "o"
    out.mkdir()
    assert main(["project", str(cloud), "-W", "4", "-H", "4", "--method", "simple",
                 "-o", str(out / "img.pfm")]) == 2
    one_error_line(capsys, str(out), cause)
    assert list(out.iterdir()) == []


def test_project_on_a_really_full_disk(cloud, tmp_path, capsys):
    with tiny_tmpfs(tmp_path / "small", "16k") as small:
        assert main(["project", str(cloud), "-W", "400", "-H", "400", "--method", "simple",
                     "-o", str(small / "img.pfm")]) == 2
        one_error_line(capsys, str(small), "no space left on device")
        assert list(small.iterdir()) == []


def test_annotate_on_a_really_full_disk(capture, tmp_path, capsys):
    root, rig = capture
    before = checksums(root)
    with tiny_tmpfs(tmp_path / "small") as small:
        assert main(["annotate", str(root), "--rig", str(rig), "-o", str(small / "set"),
                     "--workers", "1"]) == 2
        one_error_line(capsys, str(small / "set"), "cannot write", "no space left on device")
        left = [p.relative_to(small).as_posix() for p in small.rglob("*")]
        assert not [name for name in left if ".partial-" in name], left
    assert checksums(root) == before


# --- size bombs ----------------------------------------------------------------------------


def test_png_bomb_as_a_prediction(dataset, tmp_path):
    predictions = tmp_path / "pred"
    bomb = png_of_zeros(24_000, 24_000, 16, 0)  # KITTI grey, 1.15 GB decoded
    assert len(bomb) < 2_500_000
    for entry in layout.read_manifest(dataset).scenes:
        (predictions / "scenes" / entry.id).mkdir(parents=True)
        (predictions / "scenes" / entry.id / "disp0_00.png").write_bytes(bomb)
    valid = tmp_path / "valid"
    for entry in layout.read_manifest(dataset).scenes:
        (valid / "scenes" / entry.id).mkdir(parents=True)
        write_pfm(valid / "scenes" / entry.id / "disp0_00.pfm", np.ones((48, 64), np.float32))
    assert_fails_fast(
        ["evaluate", str(dataset), "--predictions", str(predictions), "-o", str(tmp_path / "o")],
        ["evaluate", str(dataset), "--predictions", str(valid), "-o", str(tmp_path / "v")],
        "24000x24000")
    assert not (tmp_path / "o").exists()


def test_png_bomb_as_a_sensor2_image(capture, tmp_path):
    root, rig = capture
    valid = tmp_path / "valid"
    shutil.copytree(root, valid)
    bomb = png_of_zeros(24_000, 24_000)  # 8-bit grey, 576 MB decoded
    assert len(bomb) < 2_500_000
    (root / "scenes" / "scene_000" / "sensor2" / "right_00.png").write_bytes(bomb)
    before = checksums(root)
    assert_fails_fast(
        ["annotate", str(root), "--rig", str(rig), "-o", str(tmp_path / "o"), "--workers", "1"],
        ["annotate", str(valid), "--rig", str(rig), "-o", str(tmp_path / "v"), "--workers", "1"],
        "24000x24000")
    assert checksums(root) == before and not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["png", "npy"])
def test_headers_declaring_100000_squared(dataset, tmp_path, kind):
    gt, pred = tmp_path / "gt.pfm", tmp_path / f"pred.{kind}"
    write_pfm(gt, np.ones((48, 64), np.float32))
    if kind == "png":
        pred.write_bytes(with_declared_size(png_of_zeros(64, 48, 16, 0), 100_000, 100_000))
    else:
        pred.write_bytes(npy_header_only((100_000, 100_000)))
    assert_fails_fast(["evaluate", "--gt", str(gt), "--pred", str(pred)],
                      ["evaluate", "--gt", str(gt), "--pred", str(gt)], "100000")


def alias_bomb(levels: int = 9) -> str:
    """A few hundred bytes of YAML whose aliases expand to 10**levels items."""
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, levels)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("command", ["annotate"])  # simulate's baseline alone takes 20 s
def test_yaml_alias_bombs(capture, tmp_path, command):
    """The bomb as the rig file (every YAML file is read by the one io.yamlio.load_yaml)."""
    root, rig = capture
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(alias_bomb())
    assert bomb.stat().st_size < 3000
    config = tmp_path / "sim.yaml"
    config.write_text("{}\n")

    def args(capture_dir, yaml_file, out):
        return {"annotate": ["annotate", str(capture_dir), "--rig", str(yaml_file), "-o",
                             str(out), "--workers", "1"],
                "simulate": ["simulate", str(out), "--rig-config", str(yaml_file),
                             "--scenes", "0", "--scale", "0.1"]}[command]

    valid = rig if command == "annotate" else config
    assert_fails_fast(args(root, bomb, tmp_path / "o"), args(root, valid, tmp_path / "v"),
                      "aliases")
    assert not (tmp_path / "o").exists()


def test_project_size_bomb(cloud, tmp_path):
    assert_fails_fast(
        ["project", str(cloud), "-W", "1000000", "-H", "1000000", "--method", "simple",
         "-o", str(tmp_path / "big.pfm")],
        ["project", str(cloud), "-W", "4", "-H", "4", "--method", "simple",
         "-o", str(tmp_path / "small.pfm")], "67108864")
    assert not (tmp_path / "big.pfm").exists()


def test_simulate_raw_size_bomb(tmp_path):
    config = tmp_path / "sim.yaml"
    config.write_text("sensor2:\n  raw_size: [10000000, 1240]\n")
    # The baseline is refused at the same check for a size that is merely wrong: the bomb
    # must cost no more than reading the file does.
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("sensor2:\n  raw_size: [-5, 1240]\n")
    assert_fails_fast(["simulate", str(tmp_path / "out"), "--rig", str(config)],
                      ["simulate", str(tmp_path / "wrong"), "--rig", str(wrong)],
                      "sensor2.raw_size")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["evaluate", "split", "report"])
def test_json_nested_100000_deep(dataset, tmp_path, command):
    valid = tmp_path / "valid"
    write_random_dot_dataset(valid, n_scenes=1, size=(32, 24), lightings=1, seed=1)
    (dataset / "dataset.json").write_text("[" * 100_000 + "]" * 100_000)
    before = checksums(dataset)
    def args(root, out):
        extra = {"evaluate": ["--method", "bm", "-o", str(out)], "split": [],
                 "report": ["-o", str(out)]}[command]
        return [command, str(root), *extra]

    assert_fails_fast(args(dataset, tmp_path / "o"), args(valid, tmp_path / "v"),
                      "nested deeper than 64")
    assert checksums(dataset) == before and not (tmp_path / "o").exists()
