"""PFM images (Middlebury's float format): ``Pf`` grey or ``PF`` colour, float32.

The header is ``Pf``/``PF``, width and height, and a scale whose sign gives the byte order
(negative: little endian; its magnitude is not used). Rows are stored bottom to top. Invalid
pixels are +inf in the file and NaN in memory.
"""

from __future__ import annotations

import os
import re

import numpy as np

from transpec3d.errors import InputError
from transpec3d.io._reading import check_image_payload, read_whole_file
from transpec3d.io.atomic import atomic_path

__all__ = ["PfmError", "read_pfm", "write_pfm"]

# Three header fields after the magic; one whitespace byte separates the scale from the data.
_HEADER = re.compile(rb"(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eEinfINFaA]+)\s")
# Rows converted and written at a time: a block that stays in the cache, instead of a
# full-size float32 copy and NaN mask (a 1680 x 1304 image: 2.5 instead of 11 MB touched).
_ROWS_PER_BLOCK = 64


class PfmError(InputError):
    """A PFM file that cannot be read."""


def read_pfm(path: str | os.PathLike) -> np.ndarray:
    """Read a PFM image.

    Parameters
    ----------
    path : str or os.PathLike
        PFM file.

    Returns
    -------
    numpy.ndarray
        float32, shape (H, W) for ``Pf`` or (H, W, 3) for ``PF``, rows top to bottom, NaN
        where the file holds +inf.

    Raises
    ------
    PfmError
        Missing file, bad header, zero or non-finite scale, or data that is not exactly
        ``W * H * channels`` float32 values.
    """
    path = os.fspath(path)
    data = read_whole_file(path, PfmError, "PFM")
    if not data:
        raise PfmError(path, "empty file, expected a PFM header")
    if data[:2] not in (b"Pf", b"PF"):
        raise PfmError(path, "not a PFM file (it does not start with 'Pf' or 'PF')")
    match = _HEADER.match(data[:256])
    if match is None:
        raise PfmError(path, "bad PFM header: expected 'Pf|PF', width, height and scale")
    magic, width, height, scale_text = match.groups()
    width, height = int(width), int(height)
    try:
        scale = float(scale_text)
    except ValueError:
        raise PfmError(path, f"bad PFM scale {scale_text.decode()!r}") from None
    if scale == 0 or not np.isfinite(scale):
        problem = "the PFM scale must be a non-zero number (its sign gives the byte order)"
        raise PfmError(path, f"{problem}, got {scale}")
    channels = 3 if magic == b"PF" else 1
    check_image_payload(path, PfmError, "PFM", width, height, channels,
                        width * height * channels * 4, len(data) - match.end())
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    pixels = np.frombuffer(data, dtype, width * height * channels, match.end())
    shape = (height, width, 3) if channels == 3 else (height, width)
    image = pixels.reshape(shape)[::-1].astype(np.float32)
    image[image == np.inf] = np.nan
    return image


def write_pfm(path: str | os.PathLike, image, *, little_endian: bool = True) -> None:
    """Write a float image as PFM, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    image : array_like
        Shape (H, W) (written as ``Pf``) or (H, W, 3) (``PF``), rows top to bottom; cast to
        float32. NaN is written as +inf.
    little_endian : bool, optional
        Byte order of the data; the scale is written as -1.0 (little) or 1.0 (big).
    """
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"a PFM image has shape (H, W) or (H, W, 3), got {image.shape}")
    if image.dtype.kind not in "fiub":
        raise ValueError(f"a PFM image must be numeric, got {image.dtype}")
    height, width = image.shape[:2]
    magic = "PF" if image.ndim == 3 else "Pf"
    header = f"{magic}\n{width} {height}\n{-1.0 if little_endian else 1.0}\n".encode("ascii")
    with atomic_path(path) as tmp, open(tmp, "wb") as file:
        file.write(header)
        _write_rows_bottom_up(file, image, np.dtype("<f4" if little_endian else ">f4"))


def _write_rows_bottom_up(file, image: np.ndarray, dtype: np.dtype) -> None:
    """Write `image`'s rows last to first as `dtype`, NaN as +inf, a block of rows at a time."""
    rows = image[::-1]
    block = np.empty((_ROWS_PER_BLOCK,) + rows.shape[1:], dtype)
    for start in range(0, len(rows), _ROWS_PER_BLOCK):
        part = block[: len(rows) - start]
        np.copyto(part, rows[start:start + len(part)], casting="unsafe")
        np.copyto(part, np.inf, where=np.isnan(part))
        file.write(part)
