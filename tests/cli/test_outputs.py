"""What the commands leave on disk and on stdout: modes the umask gives, one JSON document."""

import json
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from transpec3d.io.pfm import write_pfm
from transpec3d.io.ply import write_ply

import synthetic_capture as sc

TRANSPEC3D = [sys.executable, "-c", "import sys; from transpec3d.cli import main; "
              "sys.exit(main(sys.argv[1:]))"]


def _run(args: list, umask: int = 0o022) -> dict:
    """Run one command in a child process under `umask`; return its JSON summary."""
    done = subprocess.run([*TRANSPEC3D, *map(str, args), "--json"], capture_output=True,
                          text=True, timeout=300, preexec_fn=lambda: os.umask(umask))
    assert done.returncode == 0, done.stderr

    def refuse(constant):
        raise AssertionError(f"{constant} in the JSON summary of {args[0]}")

    summary = json.loads(done.stdout, parse_constant=refuse)  # one document, nothing else
    assert not re.search(r'"-?(inf|infinity|nan)"', done.stdout, re.IGNORECASE)
    return summary


def _modes(root: Path) -> tuple[set, set]:
    """The permission bits of every file and of every folder below `root` (itself included)."""
    files, folders = set(), {stat.S_IMODE(root.stat().st_mode)}
    for path in root.rglob("*"):
        (folders if path.is_dir() else files).add(stat.S_IMODE(path.stat().st_mode))
    return files, folders


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("outputs")
    rig = sc.make_rig()
    return sc.make_capture(root / "capture", rig, 2, 1), sc.save_test_rig(root / "rig.yaml", rig)


def test_annotate_evaluate_split_report_write_what_the_umask_allows(capture, tmp_path):
    # 027 gives modes (640, 750) that neither the usual default umask (022) nor a
    # hard-coded private mode (600, 700) would give.
    umask, file_mode, folder_mode = 0o027, 0o640, 0o750
    capture_dir, rig_path = capture
    dataset = tmp_path / "ds"
    annotated = _run(["annotate", capture_dir, "--rig", rig_path, "-o", dataset,
                      "--workers", "1"], umask)
    assert annotated["annotated"] == 2
    split = _run(["split", dataset, "--ratios", "0.5", "0.5", "0"], umask)
    assert sum(len(ids) for ids in split["splits"].values()) == 2
    evaluated = _run(["evaluate", dataset, "--method", "bm"], umask)
    assert evaluated  # the data-set form of evaluate has a JSON summary too
    _run(["report", dataset], umask)
    files, folders = _modes(dataset)
    assert files == {file_mode} and folders == {folder_mode}
    assert (dataset / "report" / "index.html").is_file()


def test_simulate_writes_what_a_strict_umask_allows(tmp_path):
    out = tmp_path / "sim"
    summary = _run(["simulate", out, "--scenes", "1", "--lightings", "1", "--scale", "0.1"],
                   0o077)
    assert summary["lightings"] == 1 and "scene_000" in summary["scenes"]
    assert _modes(out) == ({0o600}, {0o700})


def test_project_writes_json_and_the_umask_mode(tmp_path):
    rows, cols = np.mgrid[0:8, 0:10]
    cloud = {"x": cols.ravel() * 2.0, "y": rows.ravel() * 2.0,
             "z": np.full(80, 5.0), "raster_x": cols.ravel().astype(np.int32),
             "raster_y": rows.ravel().astype(np.int32)}
    write_ply(tmp_path / "cloud.ply", cloud)
    out = tmp_path / "out.pfm"
    summary = _run(["project", tmp_path / "cloud.ply", "-W", "20", "-H", "16", "-o", out],
                   0o022)
    assert summary
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


def test_json_of_a_pair_evaluation_is_strict(tmp_path):
    truth = np.full((10, 12), 20.0, dtype=np.float32)
    write_pfm(tmp_path / "gt.pfm", truth)
    write_pfm(tmp_path / "pred.pfm", truth + 1.0)
    summary = _run(["evaluate", "--gt", tmp_path / "gt.pfm", "--pred", tmp_path / "pred.pfm"])
    assert summary["metrics"]["mae"] == pytest.approx(1.0)
