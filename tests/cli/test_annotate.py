"""`transpec3d annotate` on a tiny analytic capture: exit codes, summary, resume."""

import importlib.util
from pathlib import Path

from transpec3d.cli import main
from transpec3d.dataset.layout import read_manifest


def _helper():
    path = Path(__file__).resolve().parents[1] / "pipeline" / "synthetic_capture.py"
    spec = importlib.util.spec_from_file_location("synthetic_capture", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_annotate_command_then_resume(tmp_path, capsys):
    sc = _helper()
    rig = sc.make_rig()
    capture = sc.make_capture(tmp_path / "capture", rig, 2, 1)
    rig_path = sc.save_test_rig(tmp_path / "rig.yaml", rig)
    args = ["annotate", str(capture), "--rig", str(rig_path), "-o", str(tmp_path / "ds"),
            "--workers", "1", "--quiet"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "annotated 2 scene(s), kept 0" in out and "tmrp_left" in out
    assert [e.id for e in read_manifest(tmp_path / "ds").scenes] == ["scene_000", "scene_001"]
    assert main(args) == 0
    assert "annotated 0 scene(s), kept 2" in capsys.readouterr().out


def test_annotate_command_user_errors(tmp_path, capsys):
    assert main(["annotate", str(tmp_path / "missing"), "--rig", str(tmp_path / "rig.yaml"),
                 "-o", str(tmp_path / "ds")]) == 2
    assert "capture directory not found" in capsys.readouterr().err
    assert main(["annotate", str(tmp_path)]) == 2
