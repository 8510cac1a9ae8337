"""The one writer of output folders, and the path rules of docs/design.md §9.

:class:`OutputFolder` is how every command writes: it refuses an output that is, contains or
lies inside one of the command's inputs, checks that the folder can be written before any
work is done, stages every file in a hidden folder inside the output and moves the files in
only when the command succeeds. A command that fails (a bad input, a full disk, Ctrl-C)
leaves the output folder as it found it. Operating-system errors become one-line
:class:`~transpec3d.errors.OutputError` messages naming the path and the cause.

The rules for names and paths read from files (scene ids, ``scene.yaml`` image paths) are in
:mod:`transpec3d.io.paths`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from transpec3d.errors import OutputError
from transpec3d.io.atomic import is_atomic_temporary
from transpec3d.io.paths import check_plain_name, is_within

__all__ = ["OutputFolder", "check_output_file", "output_errors", "refuse_overlap",
           "os_error_cause", "STAGING_PREFIX"]

#: Name prefix of the staging folder inside an output (with the writer's process id).
STAGING_PREFIX = ".transpec3d-staging-"
_BACKUP_PREFIX = ".transpec3d-replaced-"

_CAUSES = {
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EEXIST: "already exists",
    errno.ENOTDIR: "a file is where a folder is needed",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOENT: "no such file or folder",
}


def os_error_cause(error: OSError) -> str:
    """A short, stable phrase for an operating-system error (``"no space left on device"``).

    Examples
    --------
    >>> import errno
    >>> os_error_cause(OSError(errno.ENOSPC, "No space left on device"))
    'no space left on device'
    """
    if error.errno is None:  # numpy's short writes carry no errno
        return f"the write stopped short ({error}); is the disk full?"
    return _CAUSES.get(error.errno, error.strerror or str(error))


def refuse_overlap(output: str | os.PathLike, inputs: Iterable[str | os.PathLike]) -> None:
    """Raise ``OutputError`` when `output` is, contains or lies inside one of `inputs`.

    Paths are compared resolved (symbolic links followed), so a link does not hide an
    overlap.

    Examples
    --------
    >>> refuse_overlap("/data/set", ["/data/capture"])
    >>> refuse_overlap("/data/capture/set", ["/data/capture"])
    Traceback (most recent call last):
    ...
    transpec3d.errors.OutputError: /data/capture/set: the output lies inside the input \
/data/capture; choose an output outside it
    """
    target = Path(output).resolve()
    for source in inputs:
        resolved = Path(source).resolve()
        if target == resolved:
            relation = "is"
        elif is_within(target, resolved):
            relation = "lies inside"
        elif is_within(resolved, target):
            relation = "contains"
        else:
            continue
        raise OutputError(output, f"the output {relation} the input {os.fspath(source)}; "
                                  "choose an output outside it")


def check_output_file(path: str | os.PathLike,
                      inputs: Iterable[str | os.PathLike] = ()) -> None:
    """Check, before a long computation, that the single output file `path` can be written.

    Parameters
    ----------
    path : str or os.PathLike
        The file a command writes at its end (atomically), e.g. ``rig.yaml``.
    inputs : iterable of path, optional
        Files and folders the command reads (:func:`refuse_overlap`).

    Raises
    ------
    OutputError
        An overlap with an input; a missing folder; a folder or a symbolic link at `path`;
        a folder that cannot be written (probed by making and removing a staging folder).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> capture = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_file(capture / "rig.yaml", [capture / "capture.yaml"])
    >>> check_output_file(capture / "capture.yaml", [capture / "capture.yaml"])
    Traceback (most recent call last):
    ...
    transpec3d.errors.OutputError: ...capture.yaml: the output is the input ...
    """
    path = Path(path)
    refuse_overlap(path, inputs)
    if not path.parent.is_dir():
        raise OutputError(path, f"the folder {os.fspath(path.parent)} does not exist")
    if path.is_symlink() or path.is_dir():
        raise OutputError(path, "is a folder or a symbolic link, not a file to write")
    with OutputFolder(path.parent):
        pass


class OutputFolder:
    """An output folder written all at once: staged, then moved in, or left as it was.

    Use it as a context manager. On entry the folder is checked (see Raises) and a staging
    folder ``.transpec3d-staging-<pid>-*`` is made inside it (creating the folder if need
    be); :meth:`path` gives where to write each output file. When the body finishes the
    staged files are moved to their places (replacing files of the same name; a move that
    fails puts back what was there). When the body raises, everything the run added is
    removed, the folder itself too if the run created it; an ``OSError`` is then re-raised
    as :class:`~transpec3d.errors.OutputError` naming the path and cause. Staging folders
    of writers that died (kill -9) are removed on the next entry.

    Parameters
    ----------
    path : str or os.PathLike
        The output folder.
    inputs : iterable of path, optional
        Files and folders the command reads: the output may not be, contain or lie inside
        any of them (:func:`refuse_overlap`).
    parents : bool, optional
        Create missing parent folders; by default the parent must exist.
    replace : iterable of str, optional
        Top-level entries (files or folders) that the run replaces as a whole: the old
        entry is removed when the new one is moved in, even where the run wrote no file of
        the same name (a simulation's ``scenes/`` folder).

    Raises
    ------
    OutputError
        On entry: an overlap with an input; a missing parent (without `parents`); a file
        where the folder or one of its parents should be; a folder that cannot be written
        (read-only, full). From :meth:`path`: an unsafe relative name or a target that is a
        symbolic link or lies below a file. On exit: the body's ``OSError``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "results"
    >>> with OutputFolder(out) as folder:
    ...     _ = folder.path("previews/a.txt").write_text("a")
    >>> sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    ['previews', 'previews/a.txt']
    >>> try:
    ...     with OutputFolder(out) as folder:
    ...         _ = folder.path("b.txt").write_text("b")
    ...         raise ValueError("a bad second scene")
    ... except ValueError:
    ...     pass
    >>> (out / "b.txt").exists()
    False
    """

    def __init__(self, path: str | os.PathLike, inputs: Iterable[str | os.PathLike] = (), *,
                 parents: bool = False, replace: Iterable[str] = ()):
        self.root = Path(path)
        self.inputs = [Path(p) for p in inputs]
        self.parents = parents
        self.replace = frozenset(replace)
        self.staging: Path | None = None
        self._created: list[Path] = []

    # --- entering --------------------------------------------------------------------------

    def __enter__(self) -> OutputFolder:
        refuse_overlap(self.root, self.inputs)
        with output_errors(self.root):
            self._create_root()
            _remove_dead_stagings(self.root)
            self.staging = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-",
                                                 dir=self.root))
        return self

    def _create_root(self) -> None:
        missing = []
        folder = self.root
        while not folder.is_dir():
            if folder.exists() or folder.is_symlink():
                raise OutputError(folder, "exists and is not a folder; choose another with -o")
            missing.append(folder)
            if folder.parent == folder:
                break
            folder = folder.parent
        if len(missing) > 1 and not self.parents:
            raise OutputError(self.root, f"the folder {os.fspath(missing[-1])} does not "
                                         "exist; choose another with -o")
        for folder in reversed(missing):
            folder.mkdir()
            self._created.append(folder)

    # --- writing ---------------------------------------------------------------------------

    def path(self, relative: str) -> Path:
        """Where to write the output `relative` (``"previews/x.png"``), its folder made.

        Parameters
        ----------
        relative : str
            ``/``-separated plain names (:func:`~transpec3d.io.paths.check_plain_name`).

        Returns
        -------
        pathlib.Path
            A path in the staging folder; the file appears at :meth:`final` on success.
        """
        return self._staged(relative, directory=False)

    def _staged(self, relative: str, directory: bool) -> Path:
        if self.staging is None:
            raise RuntimeError("OutputFolder writes only inside its with block")
        parts = relative.split("/")
        for part in parts:
            check_plain_name(part, self.root, "output name")
        self._check_target(parts, directory)
        staged = self.staging.joinpath(*parts)
        with output_errors(self.final(relative)):
            (staged if directory else staged.parent).mkdir(parents=True, exist_ok=True)
        return staged

    def folder(self, relative: str) -> Path:
        """Where to write the output folder `relative` (``"img"``), made in the staging folder.

        Its files are merged into an existing folder of that name on success, as with
        :meth:`path`.
        """
        return self._staged(relative, directory=True)

    def final(self, relative: str) -> Path:
        """Where the output `relative` ends up: ``path / relative``."""
        return self.root.joinpath(*relative.split("/"))

    def _check_target(self, parts: list[str], directory: bool) -> None:
        """Refuse a target (or a folder on its way) that is a link or a file in the way."""
        current = self.root
        for index, part in enumerate(parts):
            current = current / part
            if current.is_symlink():
                raise OutputError(current, "is a symbolic link; the writer never writes "
                                           "through or removes links: remove it first")
            needs_folder = directory or index < len(parts) - 1
            if needs_folder and current.exists() and not current.is_dir():
                raise OutputError(current, "exists as a file where a folder is needed")
            if not needs_folder and current.is_dir():
                raise OutputError(current, "exists as a folder where a file is written")

    # --- leaving ---------------------------------------------------------------------------

    def __exit__(self, kind, error, traceback) -> bool:
        if error is None:
            try:
                self._commit()
            except BaseException:
                self._discard()
                raise
            return False
        name = self._final_name(getattr(error, "filename", None))
        self._discard()
        if isinstance(error, OSError):
            raise OutputError(name, os_error_cause(error)) from None
        return False

    def _commit(self) -> None:
        # Files whose writers were killed before their rename (a cluster worker, whose task
        # ran again and wrote the file under its name) are never part of the result.
        for leftover in filter(is_atomic_temporary, list(self.staging.rglob(".*"))):
            if leftover.is_file():
                leftover.unlink()
        entries = sorted(self.staging.iterdir())
        single = self.root / entries[0].name if len(entries) == 1 else None
        if single is not None and entries[0].is_file() and not single.is_dir():
            # One file: one rename puts it in place or fails leaving the old one, so there is
            # nothing to put back and no backup folder to make and remove (removing a folder
            # waits ~4 ms for this project's disk, as long as a quick command's writing).
            self._refuse_link(single)
            with output_errors(self.root):
                os.replace(entries[0], single)
        elif entries:
            self._move_all_in(entries)
        shutil.rmtree(self.staging, ignore_errors=True)
        self.staging = None

    def _move_all_in(self, entries: list[Path]) -> None:
        """Move the staged `entries` to their places, the replaced ones kept in a backup
        folder until every move succeeded (and put back if one fails)."""
        moved: list[tuple[Path, Path | None]] = []
        backups = Path(tempfile.mkdtemp(prefix=_BACKUP_PREFIX, dir=self.root))
        try:
            with output_errors(self.root):
                for entry in entries:
                    self._move_in(entry, self.root / entry.name, backups, moved,
                                  whole=entry.name in self.replace)
        except BaseException:
            for target, backup in reversed(moved):
                _remove(target)
                if backup is not None:
                    os.replace(backup, target)
            shutil.rmtree(backups, ignore_errors=True)
            raise
        shutil.rmtree(backups, ignore_errors=True)

    @staticmethod
    def _refuse_link(target: Path) -> None:
        if target.is_symlink():
            raise OutputError(target, "is a symbolic link; the writer never writes through "
                                      "or removes links: remove it first")

    def _move_in(self, staged: Path, target: Path, backups: Path,
                 moved: list[tuple[Path, Path | None]], whole: bool) -> None:
        self._refuse_link(target)
        if staged.is_dir() and target.is_dir() and not whole:
            for entry in sorted(staged.iterdir()):
                self._move_in(entry, target / entry.name, backups, moved, whole=False)
            return
        backup = None
        if target.exists():
            backup = Path(tempfile.mkdtemp(dir=backups)) / target.name
            os.replace(target, backup)
        moved.append((target, backup))
        os.replace(staged, target)

    def _discard(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        for folder in reversed(self._created):
            try:
                folder.rmdir()
            except OSError:
                break

    def _final_name(self, filename) -> Path:
        """The output path an error's staged file name stands for."""
        if not filename:
            return self.root
        path = Path(os.fsdecode(filename))
        if self.staging is not None and is_within(path, self.staging):
            return self.root / path.relative_to(self.staging)
        return path


# --- helpers -----------------------------------------------------------------------------


@contextlib.contextmanager
def output_errors(path: str | os.PathLike) -> Iterator[None]:
    """An ``OSError`` in the body becomes ``OutputError(path, "cannot write: <cause>")``.

    Examples
    --------
    >>> import errno
    >>> with output_errors("rig.yaml"):
    ...     raise OSError(errno.ENOSPC, "No space left on device")
    Traceback (most recent call last):
    ...
    transpec3d.errors.OutputError: rig.yaml: cannot write: no space left on device
    """
    try:
        yield
    except OSError as error:
        raise OutputError(path, f"cannot write: {os_error_cause(error)}") from None


def _remove_dead_stagings(root: Path) -> None:
    """Remove staging folders whose writer process no longer runs (killed runs)."""
    for entry in root.glob(f"{STAGING_PREFIX}*"):
        pid = entry.name[len(STAGING_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not _process_runs(int(pid)) and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)


def _process_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
