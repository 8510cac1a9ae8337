"""The command line as a Unix command: Ctrl-C and kill, --json on stdout alone."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from transpec3d.cli import cli, main
from transpec3d.io.pfm import write_pfm

import synthetic_capture as sc

TRANSPEC3D = [sys.executable, "-c", "import sys; from transpec3d.cli import main; "
              "sys.exit(main(sys.argv[1:]))"]


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """Eight small analytic scenes and their rig file."""
    root = tmp_path_factory.mktemp("unix")
    rig = sc.make_rig()
    return sc.make_capture(root / "capture", rig, 8, 2), sc.save_test_rig(root / "rig.yaml", rig)


def _scene_folders(dataset: Path, hidden: bool = False) -> list:
    """Names of the finished scene folders (or of the temporary ones, `hidden`)."""
    scenes = dataset / "scenes"
    names = sorted(p.name for p in scenes.iterdir()) if scenes.is_dir() else []
    return [name for name in names if name.startswith(".") == hidden]


@pytest.mark.parametrize("signum, status, whole_group", [(signal.SIGINT, 130, True),
                                                        (signal.SIGTERM, 143, False)])
def test_a_stopped_annotate_cleans_up_and_a_rerun_keeps_what_it_finished(
        capture, tmp_path, signum, status, whole_group):
    capture_dir, rig_path = capture
    dataset = tmp_path / "ds"
    args = ["annotate", str(capture_dir), "--rig", str(rig_path), "-o", str(dataset), "--json"]
    # A session of its own: Ctrl-C reaches the command's process group (workers included),
    # not pytest.
    run = subprocess.Popen([*TRANSPEC3D, *args, "--workers", "2"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not _scene_folders(dataset) and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.01)
    if whole_group:
        os.killpg(run.pid, signum)
    else:
        run.send_signal(signum)
    out, err = run.communicate(timeout=60)
    assert run.returncode == status, err
    assert out == "" and "Traceback" not in err
    assert err.splitlines()[0] == f"transpec3d: {'interrupted' if whole_group else 'terminated'}"
    finished = _scene_folders(dataset)
    assert _scene_folders(dataset, hidden=True) == []
    assert 1 <= len(finished) < 8
    rerun = subprocess.run([*TRANSPEC3D, *args, "--workers", "1"], capture_output=True,
                           text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    assert summary["kept"] == len(finished) and summary["kept_scenes"] == finished
    assert summary["kept"] + summary["annotated"] == 8


def _sibling(name: str):
    """A neighbouring test module (its fixtures' helpers), imported from its file."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _json_of(capsys, *args) -> dict:
    assert main([*map(str, args), "--json"]) == 0
    out = capsys.readouterr().out

    def refuse(constant):
        raise AssertionError(f"{constant} in the JSON summary")

    summary = json.loads(out, parse_constant=refuse)  # one document and nothing else
    assert not re.search(r'"-?(inf|infinity|nan)"', out, re.IGNORECASE)
    return summary


def test_json_of_a_pair_has_null_for_infinite_metrics(tmp_path, capsys):
    truth = np.full((20, 30), 10.0, dtype=np.float32)
    prediction = truth + 0.5
    prediction[:, :10] = np.nan  # a third missing: A95 is infinite
    write_pfm(tmp_path / "gt.pfm", truth)
    write_pfm(tmp_path / "pred.pfm", prediction)
    summary = _json_of(capsys, "evaluate", "--gt", tmp_path / "gt.pfm", "--pred",
                       tmp_path / "pred.pfm")
    assert summary["metrics"]["a95"] is None and summary["metrics"]["mae"] == pytest.approx(0.5)


def test_json_and_quiet_of_split(tmp_path, capsys):
    _sibling("test_split")._dataset(tmp_path, [[f"o{i}"] for i in range(10)])
    summary = _json_of(capsys, "split", tmp_path)
    assert sum(len(ids) for ids in summary["splits"].values()) == 10
    assert main(["split", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_json_of_demo_turns_nan_into_null(tmp_path, monkeypatch, capsys):
    import transpec3d.pipeline.demo as demo_pipeline
    result = _sibling("test_demo")._fake_result(tmp_path)
    result.materials["metal"] = demo_pipeline.MaterialRow(5)  # no ground truth: NaN median

    monkeypatch.setattr(demo_pipeline, "run_demo", lambda out_dir, params, progress: result)
    summary = _json_of(capsys, "demo", "--out", tmp_path)
    assert summary["materials"]["metal"]["gt_median_px"] is None
    assert summary["materials"]["transparent"]["pixels"] == 10


def test_the_group_has_every_command_and_every_option_explains_itself():
    assert cli.list_commands(None) == ["annotate", "calibrate", "check", "demo", "evaluate",
                                    "export", "import-cloud", "project", "report", "simulate",
                                    "split"]
    for command in [cli.get_command(None, name) for name in cli.list_commands(None)]:
        assert "Example: transpec3d " + command.name in command.help, command.name
        for parameter in command.params:
            if parameter.param_type_name == "option":
                assert parameter.help, f"{command.name} {parameter.opts}"
