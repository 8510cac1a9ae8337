import importlib.util
import sys
from pathlib import Path

import numpy as np

from transpec3d.cli import main
from transpec3d.rig.rigfile import load_rig


def _synthetic():
    """tests/rig/synthetic_rig.py, loaded by path (importlib mode has no test packages)."""
    if "synthetic_rig" not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "rig" / "synthetic_rig.py"
        spec = importlib.util.spec_from_file_location("synthetic_rig", path)
        sys.modules["synthetic_rig"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["synthetic_rig"])
    return sys.modules["synthetic_rig"]


def test_calibrate_command_writes_the_rig_and_prints_the_tables(tmp_path, capsys):
    synthetic = _synthetic()
    capture = tmp_path / "capture"
    rig = synthetic.TrueRig()
    synthetic.write_capture(capture, rig, np.random.default_rng(1), ball_angles=(0, 120, 240),
                            bar_poses=())
    assert main(["calibrate", str(capture)]) == 0
    printed = capsys.readouterr().out
    for text in ("Δα (deg)", "Fits (µm)", "Hemisphere centre distances", "rig written to"):
        assert text in printed
    loaded = load_rig(capture / "rig.yaml")
    assert abs(loaded.delta_alpha_deg - rig.delta_alpha_deg) < 0.01
    assert loaded.scale_factor == 1.0  # no sphere-bar scans
    out = tmp_path / "elsewhere.yaml"
    assert main(["calibrate", str(capture), "-o", str(out)]) == 0 and out.is_file()


def test_calibrate_command_user_error(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "nothing")]) == 2
    assert "capture.yaml: no such file" in capsys.readouterr().err
