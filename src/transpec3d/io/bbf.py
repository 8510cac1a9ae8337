"""BBF, the raw image format of the reference program ply2image.

A 24-byte header, then the pixels row-major, channels interleaved:

====== =====================================================================
bytes  meaning
====== =====================================================================
0-3    ``bbf!``
4      version, 0
5      bytes per channel value
6      channel count
7      flags: 0x02 floating point, 0x10 little endian (others unused)
8-15   width, big-endian uint64
16-23  height, big-endian uint64
====== =====================================================================

Integer channels are unsigned (the format has no signedness flag).
"""

from __future__ import annotations

import os
import struct

import numpy as np

from transpec3d.errors import InputError
from transpec3d.io._reading import check_image_payload, read_whole_file
from transpec3d.io.atomic import atomic_path

__all__ = ["BbfError", "read_bbf", "write_bbf"]

MAGIC = b"bbf!"
FLAG_FLOAT = 0x02
FLAG_LITTLE_ENDIAN = 0x10
_HEADER = struct.Struct(">4sBBBBQQ")
_FLOAT_SIZES = (4, 8)
_INT_SIZES = (1, 2, 4, 8)


class BbfError(InputError):
    """A BBF file that cannot be read."""


def read_bbf(path: str | os.PathLike) -> np.ndarray:
    """Read a BBF image.

    Parameters
    ----------
    path : str or os.PathLike
        BBF file.

    Returns
    -------
    numpy.ndarray
        Shape (H, W) for one channel, else (H, W, C); the file's value type (float32,
        float64 or an unsigned integer) in native byte order. NaN stays NaN.

    Raises
    ------
    BbfError
        Missing file, bad header, unknown version, type or flags, or data that is not
        exactly ``W * H * C`` values.
    """
    path = os.fspath(path)
    data = read_whole_file(path, BbfError, "BBF")
    if not data:
        raise BbfError(path, "empty file, expected a BBF header")
    if data[:4] != MAGIC:
        raise BbfError(path, "not a BBF file (it does not start with 'bbf!')")
    if len(data) < _HEADER.size:
        raise BbfError(path, f"truncated BBF header: {len(data)} of {_HEADER.size} bytes")
    _, version, size, channels, flags, width, height = _HEADER.unpack_from(data)
    if version != 0:
        raise BbfError(path, f"unsupported BBF version {version} (only 0 is known)")
    if flags & ~(FLAG_FLOAT | FLAG_LITTLE_ENDIAN):
        raise BbfError(path, f"unknown BBF flags 0x{flags:02x}")
    is_float = bool(flags & FLAG_FLOAT)
    if size not in (_FLOAT_SIZES if is_float else _INT_SIZES) or channels == 0:
        kind = "float" if is_float else "integer"
        raise BbfError(
            path, f"unsupported BBF value type: {channels} {kind} channel(s) of {size} bytes"
        )
    check_image_payload(path, BbfError, "BBF", width, height, channels,
                        width * height * channels * size, len(data) - _HEADER.size)
    order = "<" if flags & FLAG_LITTLE_ENDIAN else ">"
    dtype = np.dtype(f"{order}{'f' if is_float else 'u'}{size}")
    pixels = np.frombuffer(data, dtype, width * height * channels, _HEADER.size)
    shape = (height, width) if channels == 1 else (height, width, channels)
    return pixels.reshape(shape).astype(dtype.newbyteorder("="))


def write_bbf(path: str | os.PathLike, image) -> None:
    """Write an image as little-endian BBF, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    image : array_like
        Shape (H, W) or (H, W, C) with 1 <= C <= 255; float32, float64 or unsigned integer.
    """
    image = np.asarray(image)
    if image.ndim not in (2, 3) or (image.ndim == 3 and not 1 <= image.shape[2] <= 255):
        raise ValueError(f"a BBF image has shape (H, W) or (H, W, C), C <= 255, got {image.shape}")
    if image.dtype.kind == "f" and image.dtype.itemsize in _FLOAT_SIZES:
        flags = FLAG_FLOAT | FLAG_LITTLE_ENDIAN
    elif image.dtype.kind == "u":
        flags = FLAG_LITTLE_ENDIAN
    else:
        raise ValueError(f"BBF stores float32, float64 or unsigned integers, not {image.dtype}")
    height, width = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    header = _HEADER.pack(MAGIC, 0, image.dtype.itemsize, channels, flags, width, height)
    pixels = np.ascontiguousarray(image, dtype=image.dtype.newbyteorder("<"))
    with atomic_path(path) as tmp, open(tmp, "wb") as file:
        file.write(header)
        pixels.tofile(file)
