"""Ordinary 8- and 16-bit images through OpenCV, with this package's errors and atomic writes.

Colour images are in OpenCV's channel order (BGR, BGRA). :func:`to_grey8` is the one grey
conversion of the package (the matchers, the checkerboard detection and the annotation's
sensor2 images all use it).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from transpec3d.errors import InputError
from transpec3d.io.atomic import write_bytes_atomic
from transpec3d.io.limits import MAX_IMAGE_PIXELS, check_image_size, png_header_size

__all__ = ["read_image", "image_size", "write_image", "png_parameters", "to_grey8", "read_grey"]

#: OpenCV's PNG zlib level, strategy and row filter per sample type (lossless at every
#: setting) of :func:`write_image`'s compressed files (masks, labels, the simulator's camera
#: images), chosen by benchmarks/bench_png.py: run-length matching makes 8-bit images smaller
#: and faster to encode, 16-bit ones five times larger; the 'Average' filter on every row
#: instead of libpng's choice per row (its default, which tries all five) takes 37 % less CPU
#: for camera images 6 % larger, and 70 % less for masks (no filter would halve a mask's
#: 9 ms again, but make camera images 40 % larger; ``IMWRITE_PNG_ALL_FILTERS`` is libpng's
#: choice per row, OpenCV's default).
PNG_COMPRESSION = 1
PNG_STRATEGY = {np.dtype(np.uint8): cv2.IMWRITE_PNG_STRATEGY_RLE,
                np.dtype(np.uint16): cv2.IMWRITE_PNG_STRATEGY_DEFAULT}
PNG_FILTER = {np.dtype(np.uint8): cv2.IMWRITE_PNG_FILTER_AVG,
              np.dtype(np.uint16): cv2.IMWRITE_PNG_ALL_FILTERS}
#: zlib level, strategy and row filter of :func:`write_image`'s ``compress=False``: stored
#: deflate blocks, rows as they are. Camera images are noise that deflate shrinks by only a
#: third (2.20 -> 1.40 MB for a rectified 1680 x 1304 image) at 8x the CPU (4 -> 33 ms), and
#: uncompressed ones decode 6x faster (3 ms); benchmarks/bench_png.py weighs the two.
UNCOMPRESSED_PNG = (0, cv2.IMWRITE_PNG_STRATEGY_DEFAULT, cv2.IMWRITE_PNG_FILTER_NONE)


def read_image(path: str | os.PathLike, *, unchanged: bool = True,
               expected_size: tuple[int, int] | None = None,
               max_pixels: int = MAX_IMAGE_PIXELS) -> np.ndarray:
    """Read an image file.

    A PNG's size is read from its header before anything is decoded, so that a small file
    that would decompress to a huge image is refused at once.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenCV decodes (PNG, JPEG, TIFF, ...).
    unchanged : bool, optional
        Keep bit depth and channels as stored (``IMREAD_UNCHANGED``); otherwise decode to
        8-bit BGR (``IMREAD_COLOR``).
    expected_size : (int, int), optional
        The only size (W, H) accepted, e.g. the rig's ``raw_size``.
    max_pixels : int, optional
        Largest accepted image (px); :data:`~transpec3d.io.limits.MAX_IMAGE_PIXELS`.

    Returns
    -------
    numpy.ndarray
        (H, W) or (H, W, C), uint8 or uint16 (or the stored type).

    Raises
    ------
    InputError
        Missing file, not an image OpenCV can decode, or of another size than expected
        or allowed.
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
    declared = png_header_size(data[:24].tobytes())
    if declared is not None:
        check_image_size(path, *declared, expected_size=expected_size, max_pixels=max_pixels)
    try:
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED if unchanged else cv2.IMREAD_COLOR)
    except cv2.error:
        image = None
    if image is None:
        raise InputError(path, "not an image OpenCV can decode (damaged or unknown format)")
    if expected_size is not None and declared is None:
        check_image_size(path, image.shape[1], image.shape[0], expected_size=expected_size)
    return image


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """Size (W, H) of an image file, from a PNG's header without decoding it.

    Other formats are decoded (OpenCV reads no header alone). Used to compare the sizes of
    several images, naming all of them, before any is decoded.

    Parameters
    ----------
    path : str or os.PathLike
        An image file.

    Returns
    -------
    (int, int)
        Width and height (px).

    Raises
    ------
    InputError
        As :func:`read_image`, for a file that cannot be read or decoded.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "a.png"
    >>> write_image(path, np.zeros((4, 6), np.uint8))
    >>> image_size(path)
    (6, 4)
    """
    try:
        with open(path, "rb") as file:
            declared = png_header_size(file.read(24))
    except OSError:
        declared = None  # read_image names the cause
    if declared is not None:
        return declared
    image = read_image(path)
    return image.shape[1], image.shape[0]


def to_grey8(image) -> np.ndarray:
    """8-bit single-channel version of an image.

    Colour (BGR, BGRA) is converted with OpenCV's luma weights; 16-bit values are divided
    by 257 (65535 -> 255), independent of the image's content; other types are rounded and
    clipped to [0, 255]. An 8-bit grey image is returned as it is.

    Parameters
    ----------
    image : array_like
        (H, W), (H, W, 1), (H, W, 3) BGR or (H, W, 4) BGRA.

    Returns
    -------
    numpy.ndarray
        (H, W) uint8.

    Examples
    --------
    >>> import numpy as np
    >>> to_grey8(np.array([[0, 257, 65535]], dtype=np.uint16)).tolist()
    [[0, 1, 255]]
    >>> red = np.zeros((1, 2, 3), np.uint8)
    >>> red[..., 2] = 255
    >>> to_grey8(red).tolist()
    [[76, 76]]
    """
    image = np.asarray(image)
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = image[:, :, 0] if image.shape[2] == 1 else cv2.cvtColor(image, code)
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        return np.round(image / 257.0).astype(np.uint8)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def is_grey8_png(path: str | os.PathLike) -> bool:
    """Whether a file is a PNG of 8-bit grey pixels (IHDR bit depth 8, colour type 0): one
    that :func:`read_grey` returns unchanged, so that a copy of its bytes holds its pixels.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> write_image(folder / "grey.png", np.zeros((4, 6), np.uint8))
    >>> write_image(folder / "colour.png", np.zeros((4, 6, 3), np.uint8))
    >>> is_grey8_png(folder / "grey.png"), is_grey8_png(folder / "colour.png")
    (True, False)
    """
    try:
        with open(path, "rb") as file:
            head = file.read(26)
    except OSError:
        return False
    return png_header_size(head) is not None and head[24:26] == b"\x08\x00"


def read_grey(path: str | os.PathLike, *,
              expected_size: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8- or 16-bit image file as 8-bit grey (:func:`to_grey8`).

    Parameters
    ----------
    path : str or os.PathLike
        The image file.
    expected_size : (int, int), optional
        The only size (W, H) accepted, checked before decoding (:func:`read_image`).

    Raises
    ------
    InputError
        As :func:`read_image`, and for an image that is neither 8- nor 16-bit.
    """
    image = read_image(path, expected_size=expected_size)
    if image.dtype not in (np.uint8, np.uint16):
        raise InputError(os.fspath(path), f"expected an 8- or 16-bit image, got {image.dtype}")
    return to_grey8(image)


def write_image(path: str | os.PathLike, image, *, compress: bool = True) -> None:
    """Write an 8- or 16-bit image, atomically, in the format of the path's suffix (PNG).

    Parameters
    ----------
    path : str or os.PathLike
        Destination, e.g. ``left.png``.
    image : array_like
        (H, W), (H, W, 3) BGR or (H, W, 4) BGRA; uint8 or uint16.
    compress : bool, optional
        False writes a PNG without compression (:data:`UNCOMPRESSED_PNG`): for camera
        images, which compression hardly shrinks; masks and labels, which it shrinks
        hundreds of times, keep the default. Lossless either way.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> noise = np.random.default_rng(0).integers(0, 256, (100, 100), np.uint8)
    >>> write_image(folder / "fast.png", noise, compress=False)
    >>> bool(np.array_equal(read_image(folder / "fast.png"), noise))
    True
    """
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"write_image stores uint8 or uint16 images, not {image.dtype}")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3, 4))):
        raise ValueError(f"an image has shape (H, W) or (H, W, 1|3|4), got {image.shape}")
    suffix = Path(path).suffix or ".png"
    try:
        ok, encoded = cv2.imencode(suffix, image, _png_setting(image.dtype, compress)
                                   if suffix.lower() == ".png" else [])
    except cv2.error:
        ok = False
    if not ok:
        raise ValueError(f"OpenCV cannot encode a {image.dtype} {image.shape} image as {suffix}")
    write_bytes_atomic(path, encoded.tobytes())


def _png_setting(dtype, compress: bool) -> list[int]:
    return png_parameters(dtype) if compress else png_parameters(dtype, *UNCOMPRESSED_PNG)


def png_parameters(dtype, level: int = PNG_COMPRESSION, strategy: int | None = None,
                   row_filter: int | None = None) -> list[int]:
    """``cv2.imencode`` parameters of a PNG: zlib `level`, `strategy` and `row_filter`,
    by default :func:`write_image`'s for images of `dtype`.

    Parameters
    ----------
    dtype : numpy dtype
        uint8 or uint16.
    level : int, optional
        zlib level 0-9.
    strategy, row_filter : int, optional
        ``cv2.IMWRITE_PNG_STRATEGY_*`` and ``cv2.IMWRITE_PNG_FILTER_*``; default those of
        :data:`PNG_STRATEGY` and :data:`PNG_FILTER`.

    Returns
    -------
    list of int

    Examples
    --------
    >>> png_parameters(np.uint8, 0, row_filter=cv2.IMWRITE_PNG_FILTER_NONE) == [
    ...     cv2.IMWRITE_PNG_COMPRESSION, 0, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
    ...     cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
    True
    """
    dtype = np.dtype(dtype)
    strategy = PNG_STRATEGY[dtype] if strategy is None else strategy
    row_filter = PNG_FILTER[dtype] if row_filter is None else row_filter
    # OpenCV resets the strategy when it reads the level: the level comes first
    return [cv2.IMWRITE_PNG_COMPRESSION, level, cv2.IMWRITE_PNG_STRATEGY, strategy,
            cv2.IMWRITE_PNG_FILTER, row_filter]
