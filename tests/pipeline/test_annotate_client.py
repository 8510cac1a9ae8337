"""What ``annotate``'s own process (the client) does beside its workers: each scene.yaml is
read once, by the capture check, whose scenes annotate goes on with; the pool's fork server
starts before the check and a refused capture still leaves nothing written."""

import multiprocessing.forkserver

import pytest

import transpec3d.capture._check_scenes
import transpec3d.capture.scenes
from transpec3d.capture.check import CaptureProblems
from transpec3d.capture.scenes import scene_jobs
from transpec3d.dataset.layout import read_manifest
from transpec3d.pipeline.annotate import annotate_capture

import synthetic_capture as sc


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("client")
    rig = sc.make_rig()
    return sc.make_capture(root / "capture", rig, 2, 1), sc.save_test_rig(root / "rig.yaml", rig)


def test_each_scene_yaml_is_read_once(capture, tmp_path, monkeypatch):
    root, rig_path = capture
    ids = [job.scene_id for job in scene_jobs(root)]
    read = []
    for module in (transpec3d.capture._check_scenes, transpec3d.capture.scenes):
        original = module.load_yaml

        def counting(path, original=original):
            read.append(path.name if path.name != "scene.yaml" else path.parent.name)
            return original(path)

        monkeypatch.setattr(module, "load_yaml", counting)
    result = annotate_capture(root, rig_path, tmp_path / "out", workers=1)
    assert sorted(name for name in read if name in ids) == ids == result.annotated
    assert [scene.id for scene in read_manifest(tmp_path / "out").scenes] == ids


def test_a_refused_capture_leaves_nothing_though_the_fork_server_started(capture, tmp_path,
                                                                         monkeypatch):
    root, rig_path = capture
    started = []
    monkeypatch.setattr(multiprocessing.forkserver, "ensure_running",
                        lambda: started.append(True))
    (tmp_path / "capture").mkdir()
    (tmp_path / "capture" / "capture.yaml").write_text("format_version: 1\n")
    out = tmp_path / "out"
    with pytest.raises(CaptureProblems, match="no scenes folder"):
        annotate_capture(tmp_path / "capture", rig_path, out, workers=2)
    assert started and not out.exists()
