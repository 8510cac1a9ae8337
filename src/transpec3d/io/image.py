"""Ordinary 8- and 16-bit images through OpenCV, with this package's errors and atomic writes.

Colour images are in OpenCV's channel order (BGR, BGRA).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from transpec3d.errors import InputError
from transpec3d.io.atomic import write_bytes_atomic

__all__ = ["read_image", "write_image"]


def read_image(path: str | os.PathLike, *, unchanged: bool = True) -> np.ndarray:
    """Read an image file.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenCV decodes (PNG, JPEG, TIFF, ...).
    unchanged : bool, optional
        Keep bit depth and channels as stored (``IMREAD_UNCHANGED``); otherwise decode to
        8-bit BGR (``IMREAD_COLOR``).

    Returns
    -------
    numpy.ndarray
        (H, W) or (H, W, C), uint8 or uint16 (or the stored type).

    Raises
    ------
    InputError
        Missing file or not an image OpenCV can decode.
    """
    path = os.fspath(path)
    try:
        data = np.fromfile(path, np.uint8)
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except (IsADirectoryError, PermissionError, OSError) as error:
        raise InputError(path, f"cannot read the file: {error.strerror or error}") from None
    if data.size == 0:
        raise InputError(path, "empty file, expected an image")
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED if unchanged else cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(path, "not an image OpenCV can decode (damaged or unknown format)")
    return image


def write_image(path: str | os.PathLike, image) -> None:
    """Write an 8- or 16-bit image, atomically, in the format of the path's suffix (PNG).

    Parameters
    ----------
    path : str or os.PathLike
        Destination, e.g. ``left.png``.
    image : array_like
        (H, W), (H, W, 3) BGR or (H, W, 4) BGRA; uint8 or uint16.
    """
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"write_image stores uint8 or uint16 images, not {image.dtype}")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3, 4))):
        raise ValueError(f"an image has shape (H, W) or (H, W, 1|3|4), got {image.shape}")
    suffix = Path(path).suffix or ".png"
    try:
        ok, encoded = cv2.imencode(suffix, image)
    except cv2.error:
        ok = False
    if not ok:
        raise ValueError(f"OpenCV cannot encode a {image.dtype} {image.shape} image as {suffix}")
    write_bytes_atomic(path, encoded.tobytes())
