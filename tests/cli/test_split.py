"""`transpec3d split` prints the achieved table and warns about impossible ratios."""

from transpec3d.cli import main
from transpec3d.dataset.layout import Manifest, SceneEntry, read_split, write_manifest


def _dataset(root, objects_per_scene):
    scenes = [SceneEntry(id=f"s{i:02d}", split=None, category={"top": "mixed", "sub": "several"},
                         objects=[{"id": o} for o in objects], lightings=[0], table_angle_deg=None,
                         image_size=(8, 6), density=0.5, files={})
              for i, objects in enumerate(objects_per_scene)]
    write_manifest(root, Manifest(scenes=scenes))


def test_split_command_prints_table(tmp_path, capsys):
    _dataset(tmp_path, [[f"o{i}"] for i in range(10)])
    assert main(["split", str(tmp_path), "--ratios", "0.6", "0.2", "0.2", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "mixed/several" in out and "60.0" in out
    assert len(read_split(tmp_path, "train")) == 6


def test_split_command_warns_on_giant_group(tmp_path, capsys):
    _dataset(tmp_path, [["same"]] * 9 + [["other"]])
    assert main(["split", str(tmp_path)]) == 0
    assert "cannot be met" in capsys.readouterr().err


def test_split_command_user_errors(tmp_path, capsys):
    assert main(["split", str(tmp_path)]) == 2
    assert "dataset.json" in capsys.readouterr().err
    _dataset(tmp_path, [["a"]])
    assert main(["split", str(tmp_path), "--ratios", "0.5", "0.2", "0.2"]) == 2
    assert "sum to 1" in capsys.readouterr().err
