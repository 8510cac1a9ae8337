"""The manifest a run writes as its scenes finish (pipeline._resume.SceneRecorder)."""

import os

import pytest

from transpec3d.dataset.layout import Manifest, SceneEntry, read_manifest, scene_dir
from transpec3d.pipeline import _resume


def _entry(scene_id: str) -> SceneEntry:
    return SceneEntry(id=scene_id, split=None, category={"top": "glass", "sub": "cup"},
                      objects=[], lightings=[0], table_angle_deg=None, image_size=(4, 3),
                      density=0.5, files={"disp0GT.pfm": "0" * 64})


def _finished(out, scene_id):
    folder = out / "scenes" / f".partial-{scene_id}-1"
    folder.mkdir(parents=True)
    return folder


@pytest.fixture
def moves(tmp_path):
    """The scene ids moved into place, each checked to be in the manifest on disk first."""
    moved = []

    def move(folder, target):
        assert target.name in [entry.id for entry in read_manifest(tmp_path).scenes]
        os.replace(folder, target)
        moved.append(target.name)

    return moved, move


def test_every_scene_of_a_small_manifest_is_recorded_at_once(tmp_path, moves):
    moved, move = moves
    recorder = _resume.SceneRecorder(tmp_path, Manifest(), {"b": _entry("b")}, move)
    assert [entry.id for entry in read_manifest(tmp_path).scenes] == ["b"]
    for scene_id in ("c", "a"):
        recorder.add(_entry(scene_id), _finished(tmp_path, scene_id))
        assert moved[-1] == scene_id and scene_dir(tmp_path, scene_id).is_dir()
    assert [entry.id for entry in read_manifest(tmp_path).scenes] == ["a", "b", "c"]


def test_a_rewrite_waits_for_a_twentieth_of_the_listed_scenes(tmp_path, moves, monkeypatch):
    moved, move = moves
    kept = {f"k{index:02d}": _entry(f"k{index:02d}") for index in range(60)}
    recorder = _resume.SceneRecorder(tmp_path, Manifest(), kept, move)
    writes, write = [], _resume.write_manifest
    monkeypatch.setattr(_resume, "write_manifest",
                        lambda out, manifest: writes.append(len(manifest.scenes))
                        or write(out, manifest))
    for scene_id in ("b", "a"):
        recorder.add(_entry(scene_id), _finished(tmp_path, scene_id))
    # a killed run leaves no scene folder in place without its entry: none is in place yet
    assert moved == [] and writes == [] and len(read_manifest(tmp_path).scenes) == 60
    recorder.add(_entry("c"), _finished(tmp_path, "c"))  # 3 = 60 / 20
    assert writes == [63] and sorted(moved) == ["a", "b", "c"]
    recorder.add(_entry("d"), _finished(tmp_path, "d"))
    assert writes == [63] and len(read_manifest(tmp_path).scenes) == 63
    recorder.flush()
    assert writes == [63, 64] and moved[-1] == "d"
    recorder.flush()  # nothing waits: no rewrite
    assert writes == [63, 64]
