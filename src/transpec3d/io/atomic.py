"""Atomic file writing: a temporary file in the target's folder, renamed when complete."""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path


# What atomic_path names its temporaries: ".<name>.<mkstemp's 8 characters>.tmp<suffix>".
_TEMPORARY_NAME = re.compile(r"\..+\.[a-z0-9_]{8}\.tmp(\.[^.]*)?")


def current_umask() -> int:
    """The process's file-creation mask, read without changing it where the OS allows.

    Returns
    -------
    int
        The umask bits, e.g. ``0o022``.

    Examples
    --------
    >>> 0 <= current_umask() <= 0o777
    True
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    # Elsewhere the only portable query sets the mask and restores it at once.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it onto `path`.

    The temporary name keeps the suffix of `path`, so writers that choose the format by
    extension (OpenCV's ``imwrite``) still work. If the body raises, the temporary file is
    removed and `path` is left untouched, so a reader never sees a half-written file.

    Parameters
    ----------
    path : str or os.PathLike
        Final destination. Its folder must exist.

    Yields
    ------
    pathlib.Path
        Where the body should write.
    """
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent or "."
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp creates 0600; a finished file gets what open(path, "w") would give.
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def is_atomic_temporary(path: str | os.PathLike) -> bool:
    """Whether `path` is named as :func:`atomic_path`'s temporary files are: the leftover of
    a writer killed (SIGKILL, power loss) before its rename.

    Examples
    --------
    >>> with atomic_path("/tmp/figure.png") as tmp:
    ...     is_atomic_temporary(tmp), is_atomic_temporary("/tmp/figure.png")
    (True, False)
    """
    return _TEMPORARY_NAME.fullmatch(Path(path).name) is not None


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
