"""The one output-folder writer: overlap refusal, writability, staging, path rules, OS errors."""

import errno
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from transpec3d.errors import InputError, OutputError
from transpec3d.io import outdir
from transpec3d.io.outdir import STAGING_PREFIX, OutputFolder, refuse_overlap
from transpec3d.io.paths import check_plain_name, checked_relative_path

from full_disk import tiny_tmpfs


def tree(folder: Path) -> dict[str, bytes | None]:
    """Relative path -> bytes (None for folders) of everything below `folder`."""
    return {p.relative_to(folder).as_posix(): (None if p.is_dir() else p.read_bytes())
            for p in sorted(folder.rglob("*"))}


def test_files_appear_only_on_success(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out) as folder:
        folder.path("a.txt").write_text("a")
        folder.path("sub/b.txt").write_text("b")
        assert not (out / "a.txt").exists()
    assert tree(out) == {"a.txt": b"a", "sub": None, "sub/b.txt": b"b"}


def test_a_failed_run_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    before = tree(out)
    with pytest.raises(ValueError), OutputFolder(out) as folder:
        folder.path("keep.txt").write_text("new")
        folder.path("previews/x.png").write_text("x")
        raise ValueError("bad second scene")
    assert tree(out) == before


def test_a_failed_run_removes_the_folders_it_created(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(KeyboardInterrupt), OutputFolder(out, parents=True) as folder:
        folder.path("x.txt").write_text("x")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_rerun_replaces_files_and_whole_entries(tmp_path):
    out = tmp_path / "out"
    (out / "scenes" / "scene_009").mkdir(parents=True)
    (out / "other.txt").write_text("other")
    with OutputFolder(out, replace=["scenes"]) as folder:
        folder.path("scenes/scene_000/a.txt").write_text("new")
        folder.path("other.txt").write_text("other 2")
    assert tree(out) == {"other.txt": b"other 2", "scenes": None, "scenes/scene_000": None,
                         "scenes/scene_000/a.txt": b"new"}


def test_a_failing_commit_puts_back_what_was_there(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old a")
    (out / "b.txt").write_text("old b")
    before = tree(out)
    _disk_full_on_moving(monkeypatch, lambda source, target: Path(target).name == "b.txt")
    with pytest.raises(OutputError, match="no space left on device"):
        with OutputFolder(out) as folder:
            folder.path("a.txt").write_text("new a")
            folder.path("b.txt").write_text("new b")
    assert tree(out) == before


def test_one_file_replaces_the_old_one_in_one_rename_without_a_backup(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "image.pfm").write_text("old")
    folders = []
    real_mkdtemp = outdir.tempfile.mkdtemp
    monkeypatch.setattr(outdir.tempfile, "mkdtemp",
                        lambda **options: folders.append(options["prefix"])
                        or real_mkdtemp(**options))
    with OutputFolder(out) as folder:
        folder.path("image.pfm").write_text("new")
    assert tree(out) == {"image.pfm": b"new"}
    assert [prefix.startswith(STAGING_PREFIX) for prefix in folders] == [True]


def test_one_file_whose_rename_fails_leaves_the_old_one(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "image.pfm").write_text("old")
    _disk_full_on_moving(monkeypatch, lambda source, target: Path(target).parent == out)
    with pytest.raises(OutputError, match="no space left on device"):
        with OutputFolder(out) as folder:
            folder.path("image.pfm").write_text("new")
    assert tree(out) == {"image.pfm": b"old"}


@pytest.mark.parametrize("output, relation", [("cap", "is"), ("cap/set", "lies inside"),
                                              (".", "contains")])
def test_an_output_overlapping_an_input_is_refused_before_writing(tmp_path, output, relation):
    capture = tmp_path / "cap"
    capture.mkdir()
    (capture / "capture.yaml").write_text("format_version: 1\n")
    before = tree(tmp_path)
    with pytest.raises(OutputError, match=f"the output {relation} the input .*cap"):
        with OutputFolder(tmp_path / output, inputs=[capture]):
            pytest.fail("the body must not run")
    assert tree(tmp_path) == before


def test_overlap_is_seen_through_symbolic_links(tmp_path):
    capture = tmp_path / "cap"
    capture.mkdir()
    (tmp_path / "link").symlink_to(capture)
    with pytest.raises(OutputError, match="is the input"):
        refuse_overlap(tmp_path / "link", [capture])
    refuse_overlap(tmp_path / "elsewhere", [capture])


def test_missing_parent_and_files_in_the_way(tmp_path):
    with pytest.raises(OutputError, match="missing.* does not exist"):
        OutputFolder(tmp_path / "missing" / "out").__enter__()
    assert not (tmp_path / "missing").exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="file: exists and is not a folder"):
        OutputFolder(tmp_path / "file").__enter__()
    out = tmp_path / "ds"
    out.mkdir()
    (out / "splits").write_text("not a folder")
    with pytest.raises(OutputError, match="splits: exists as a file where a folder is needed"):
        with OutputFolder(out) as folder:
            folder.path("splits/train.txt")
    assert sorted(p.name for p in out.iterdir()) == ["splits"]


@pytest.mark.parametrize("name", ["../x", "a/../../x", ".hidden", "a//b", "a\0b", "", "a\\b"])
def test_unsafe_output_names_are_refused(tmp_path, name):
    with OutputFolder(tmp_path / "out") as folder:
        with pytest.raises(InputError, match="not a plain name"):
            folder.path(name)


def test_a_target_that_is_a_symbolic_link_is_refused_and_left_alone(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("precious")
    out = tmp_path / "out"
    (out / "scenes").mkdir(parents=True)
    (out / "scenes" / "scene_000").symlink_to(outside)
    with pytest.raises(OutputError, match="scene_000: is a symbolic link"):
        with OutputFolder(out, replace=["scenes"]) as folder:
            folder.path("scenes/scene_000/a.txt")
    assert (out / "scenes" / "scene_000").is_symlink()
    assert tree(outside) == {"precious.txt": b"precious"}
    assert sorted(p.name for p in out.iterdir()) == ["scenes"]


@pytest.mark.parametrize("code, cause", [(errno.EACCES, "permission denied"),
                                         (errno.EROFS, "read-only file system"),
                                         (errno.ENOSPC, "no space left on device")])
def test_an_unwritable_folder_is_found_on_entry(tmp_path, monkeypatch, code, cause):
    # Tests run as root, where chmod 0555 does not stop writes: the OS error is injected.
    def refuse(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(outdir.tempfile, "mkdtemp", refuse)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(OutputError, match=f"out: cannot write: {cause}"):
        OutputFolder(out).__enter__()


def test_an_os_error_in_the_body_names_the_final_path(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(OutputError) as caught:
        with OutputFolder(out) as folder:
            staged = folder.path("previews/x.png")
            raise PermissionError(errno.EACCES, "Permission denied", str(staged))
    assert str(caught.value) == f"{out / 'previews' / 'x.png'}: permission denied"
    assert not out.exists()


def test_stagings_of_killed_writers_are_removed(tmp_path):
    out = tmp_path / "out"
    child = subprocess.Popen(["true"])  # once waited for, its pid names no running process
    child.wait()
    leftover = out / f"{STAGING_PREFIX}{child.pid}-abc"
    (leftover / "scenes").mkdir(parents=True)
    with OutputFolder(out):
        assert not leftover.exists()
    assert list(out.iterdir()) == []


def test_temporaries_of_writers_killed_before_their_rename_are_not_committed(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out) as folder:
        previews = folder.path("previews/scene.png").parent
        (previews / "scene.png").write_bytes(b"whole")
        # named as atomic_path names them: what a killed worker leaves
        (previews / ".scene.png.k3j_x9a2.tmp.png").write_bytes(b"half")
        scenes = folder.path("scenes/calib.txt").parent
        (scenes / ".calib.txt.abcdefgh.tmp.txt").write_bytes(b"half")
        (scenes / ".hidden.txt").write_bytes(b"kept")
    assert tree(out) == {"previews": None, "previews/scene.png": b"whole", "scenes": None,
                         "scenes/.hidden.txt": b"kept"}


def test_a_real_full_disk(tmp_path):
    with tiny_tmpfs(tmp_path / "small") as mount:
        (mount / "out").mkdir()
        with pytest.raises(OutputError, match="no space left on device"):
            with OutputFolder(mount / "out") as folder:
                folder.path("big.bin").write_bytes(bytes(1 << 20))
        assert list((mount / "out").iterdir()) == []


def test_plain_names():
    assert check_plain_name("scene_000", "f.json", "id") == "scene_000"
    for bad in ["..", ".", "a/b", "", None, 3, "x\0"]:
        with pytest.raises(InputError, match=r"f.json: scenes\[0\].id .* not a plain name"):
            check_plain_name(bad, "f.json", "scenes[0].id")


def test_checked_relative_path(tmp_path):
    scene = tmp_path / "scene"
    (scene / "sensor2").mkdir(parents=True)
    (tmp_path / "secret.png").write_bytes(b"x")
    (scene / "sensor2" / "link.png").symlink_to(tmp_path / "secret.png")
    assert checked_relative_path(scene, "sensor2/left_00.png", "scene.yaml", "k") == \
        scene / "sensor2" / "left_00.png"
    cases = {"../secret.png": "leads outside", "/etc/passwd": "is an absolute path",
             "sensor2/link.png": "leads outside", "": "must be a relative path"}
    for value, problem in cases.items():
        with pytest.raises(InputError, match=f"scene.yaml: captures\\[0\\].images.left .*{problem}"):
            checked_relative_path(scene, value, "scene.yaml", "captures[0].images.left")
    with pytest.raises(InputError, match="must be a relative path"):
        checked_relative_path(scene, ["a"], "scene.yaml", "camera3")


def _disk_full_on_moving(monkeypatch, fails):
    """Make moving a staged file onto ``target`` raise ENOSPC where ``fails(source, target)``."""
    real_replace = os.replace

    def replace(source, target):
        if STAGING_PREFIX in str(source) and fails(source, target):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_replace(source, target)

    monkeypatch.setattr(outdir.os, "replace", replace)
