"""NumPy ``.npy`` arrays, with this package's errors and atomic writes (no pickles)."""

from __future__ import annotations

import os

import numpy as np

from transpec3d.errors import InputError
from transpec3d.io._reading import open_errors
from transpec3d.io.atomic import atomic_path

__all__ = ["read_npy", "write_npy"]


def write_npy(path: str | os.PathLike, array) -> None:
    """Write an array as ``.npy``, atomically (exactly at `path`: no suffix is added).

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    array : array_like
        Any non-object array.
    """
    array = np.asanyarray(array)
    if array.dtype.hasobject:
        raise ValueError("write_npy stores plain arrays, not object arrays")
    with atomic_path(path) as tmp, open(tmp, "wb") as file:
        np.save(file, array, allow_pickle=False)


def read_npy(path: str | os.PathLike) -> np.ndarray:
    """Read a ``.npy`` array.

    Raises
    ------
    InputError
        Missing file, not a ``.npy`` file (an ``.npz`` archive included), pickled objects,
        or truncated data.
    """
    path = os.fspath(path)
    try:
        # open_errors inside: its InputError is no OSError, so the clause below lets it pass.
        with open_errors(path, InputError, ".npy"), open(path, "rb") as file:
            if file.read(6) != b"\x93NUMPY":
                raise InputError(path, "not a NumPy .npy file (bad magic bytes)")
            file.seek(0)
            return np.load(file, allow_pickle=False)
    except (ValueError, EOFError, OSError) as error:
        problem = f"cannot read the .npy array (damaged or truncated?): {error}"
        raise InputError(path, problem) from None
