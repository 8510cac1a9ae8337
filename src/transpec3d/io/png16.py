"""16-bit PNG depth and disparity maps.

Two layouts:

* **Grey + alpha** (ply2image's PNG output): grey is the fixed-point value
  ``round-half-up(clamp(scale * v, 0, 65535))``, alpha is 65535 where the pixel is valid and
  0 where it is NaN. The scale is stored in a ``tEXt`` chunk named :data:`SCALE_KEY`; files
  written by ply2image lack it, so reading them needs the scale as a parameter.
* **KITTI**: plain 16-bit grey, ``round(256 * d)``, 0 invalid.

The encoder is NumPy + zlib (OpenCV cannot write text chunks). Pixels are decoded by OpenCV
(imported only to read), the chunk structure (and the text chunk) by this module.
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from transpec3d.errors import InputError
from transpec3d.io._reading import read_whole_file
from transpec3d.io.atomic import write_bytes_atomic
from transpec3d.io.limits import MAX_IMAGE_PIXELS, check_image_size, png_header_size

__all__ = [
    "SCALE_KEY",
    "PngError",
    "read_kitti_png",
    "read_png16",
    "write_kitti_png",
    "write_png16",
]

SCALE_KEY = "transpec3d:scale"
KITTI_SCALE = 256.0
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOUR_GREY, _COLOUR_GREY_ALPHA = 0, 4
# Adam7 passes: first column, first row, column step, row step.
_ADAM7 = (
    (0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2)
)
_FILTER_UP = 2
#: zlib level and strategy of the encoder, chosen by benchmarks/bench_png.py (the least CPU
#: plus bytes at 100 MB/s): level 6 is 0.05 MB (30 %) smaller but costs twice the CPU, 50 ms
#: more per map; RLE is as small on sparse ground truth, five times larger on dense maps.
ZLIB_LEVEL = 1
ZLIB_STRATEGY = zlib.Z_DEFAULT_STRATEGY
_MAX_UINT16 = 65535


class PngError(InputError):
    """A PNG file that cannot be read as a 16-bit depth or disparity map."""


def write_png16(path: str | os.PathLike, values, scale: float, *, interlace: bool = False) -> None:
    """Write a float map as 16-bit grey + alpha PNG with its fixed-point scale, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    values : array_like, shape (H, W)
        Values (e.g. disparity in pixels); NaN marks invalid pixels.
    scale : float
        Fixed-point factor, > 0: grey = round-half-up(clamp(scale * value, 0, 65535)). The
        step between representable values is ``1 / scale``.
    interlace : bool, optional
        Adam7 interlacing, as ply2image writes.
    """
    values = _as_map(values)
    scale = _check_scale(scale)
    valid = ~np.isnan(values)
    pixels = np.empty((*values.shape, 2), ">u2")  # PNG's byte order, written as it is
    pixels[:, :, 0] = _fixed_point(values, valid, scale)
    pixels[:, :, 1] = valid
    pixels[:, :, 1] *= _MAX_UINT16
    write_bytes_atomic(path, _encode_png(pixels, {SCALE_KEY: repr(scale)}, interlace))


def read_png16(path: str | os.PathLike, scale: float | None = None, *,
               max_pixels: int = MAX_IMAGE_PIXELS) -> tuple[np.ndarray, float]:
    """Read a 16-bit grey + alpha PNG as float values.

    Parameters
    ----------
    path : str or os.PathLike
        PNG file, interlaced or not.
    scale : float, optional
        Fixed-point factor to use when the file has no :data:`SCALE_KEY` text chunk (files
        written by ply2image). The chunk, when present, takes precedence.
    max_pixels : int, optional
        Largest accepted image (px), checked on the header before decoding.

    Returns
    -------
    values : numpy.ndarray
        float64, shape (H, W): grey / scale, NaN where alpha is 0.
    scale : float
        The scale used.

    Raises
    ------
    PngError
        Missing or damaged file, not 16-bit grey + alpha, bad scale chunk, no scale at all,
        or more than `max_pixels` pixels.
    """
    path = os.fspath(path)
    data = read_whole_file(path, PngError, "PNG")
    info = _parse_chunks(path, data)
    if (info.bit_depth, info.colour_type) != (16, _COLOUR_GREY_ALPHA):
        hint = " (a KITTI map? use read_kitti_png)" if info.colour_type == _COLOUR_GREY else ""
        raise PngError(
            path,
            f"expected a 16-bit grey + alpha PNG, found bit depth {info.bit_depth}, colour type "
            f"{info.colour_type}{hint}",
        )
    if SCALE_KEY in info.text:
        try:
            scale = _check_scale(float(info.text[SCALE_KEY]))
        except ValueError:
            raise PngError(path, f"bad {SCALE_KEY} text chunk {info.text[SCALE_KEY]!r}") from None
    elif scale is None:
        raise PngError(
            path,
            f"the PNG has no {SCALE_KEY} text chunk (written by ply2image?): give the value "
            "scale it was written with",
        )
    else:
        scale = _check_scale(scale)
    pixels = _decode_pixels(path, data, max_pixels)  # OpenCV expands grey + alpha to BGRA
    if pixels.dtype != np.uint16 or pixels.ndim != 3 or pixels.shape[2] != 4:
        raise PngError(path, f"OpenCV decoded an unexpected layout {pixels.dtype} {pixels.shape}")
    values = pixels[:, :, 0] / scale
    values[pixels[:, :, 3] == 0] = np.nan
    return values, scale


def write_kitti_png(path: str | os.PathLike, disparity) -> None:
    """Write a disparity map as a KITTI-style 16-bit grey PNG, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    disparity : array_like, shape (H, W)
        Disparity in pixels, NaN invalid. Stored as round-half-up(256 d) clamped to
        [0, 65535]; 0 means invalid, so values below 1/512 px read back as invalid.
    """
    disparity = _as_map(disparity)
    grey = _fixed_point(disparity, ~np.isnan(disparity), KITTI_SCALE).astype(">u2")
    write_bytes_atomic(path, _encode_png(grey[:, :, None], {}, False))


def read_kitti_png(path: str | os.PathLike, *, max_pixels: int = MAX_IMAGE_PIXELS) -> np.ndarray:
    """Read a KITTI-style 16-bit grey disparity PNG (at most `max_pixels` px, checked first).

    Returns
    -------
    numpy.ndarray
        float64, shape (H, W): grey / 256, NaN where grey is 0.
    """
    path = os.fspath(path)
    data = read_whole_file(path, PngError, "PNG")
    info = _parse_chunks(path, data)
    if (info.bit_depth, info.colour_type) != (16, _COLOUR_GREY):
        raise PngError(
            path,
            f"expected a 16-bit grey PNG (KITTI), found bit depth {info.bit_depth}, colour type "
            f"{info.colour_type}",
        )
    pixels = _decode_pixels(path, data, max_pixels)
    disparity = pixels / KITTI_SCALE
    disparity[pixels == 0] = np.nan
    return disparity


# --- helpers ------------------------------------------------------------------------------


def _as_map(values) -> np.ndarray:
    """An (H, W) map of floats: float maps as they are (not copied), others as float64."""
    values = np.asarray(values)
    if values.dtype.kind != "f":
        values = values.astype(np.float64)
    if values.ndim != 2 or 0 in values.shape:
        raise ValueError(f"a 16-bit PNG map has shape (H, W) with H, W > 0, got {values.shape}")
    return values


def _fixed_point(values: np.ndarray, valid: np.ndarray, scale: float) -> np.ndarray:
    """round-half-up(clamp(scale * value, 0, 65535)) of the valid pixels, 0 elsewhere:
    uint16 (H, W), computed in float64 on the valid pixels alone (ground truth covers a few
    per cent of a data-set map)."""
    fixed = values[valid].astype(np.float64)
    fixed *= scale
    np.clip(fixed, 0, _MAX_UINT16, out=fixed)
    fixed += 0.5
    grey = np.zeros(values.shape, np.uint16)
    grey[valid] = np.floor(fixed, out=fixed)
    return grey


def _check_scale(scale) -> float:
    scale = float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"the PNG value scale must be a positive number, got {scale}")
    return scale


def _chunk(kind: bytes, payload: bytes) -> bytes:
    crc = zlib.crc32(kind + payload)
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", crc)


def _encode_png(pixels: np.ndarray, text: dict[str, str], interlace: bool) -> bytes:
    """Encode (H, W, C) uint16 pixels, C = 1 (grey) or 2 (grey + alpha)."""
    height, width, channels = pixels.shape
    colour = _COLOUR_GREY if channels == 1 else _COLOUR_GREY_ALPHA
    big_endian = pixels.astype(">u2", copy=False)
    passes = (
        [big_endian[y0::dy, x0::dx] for x0, y0, dx, dy in _ADAM7] if interlace else [big_endian]
    )
    filtered = [_filter_up(p) for p in passes if p.size]
    scanlines = filtered[0] if len(filtered) == 1 else b"".join(f.data for f in filtered)
    header = struct.pack(">IIBBBBB", width, height, 16, colour, 0, 0, int(interlace))
    chunks = [_chunk(b"IHDR", header)]
    chunks += [
        _chunk(b"tEXt", key.encode("latin-1") + b"\0" + value.encode("latin-1"))
        for key, value in text.items()
    ]
    chunks += [_chunk(b"IDAT", _deflate(scanlines)), _chunk(b"IEND", b"")]
    return _SIGNATURE + b"".join(chunks)


def _deflate(data) -> bytes:
    compressor = zlib.compressobj(ZLIB_LEVEL, zlib.DEFLATED, 15, 8, ZLIB_STRATEGY)
    return compressor.compress(data) + compressor.flush()


def _filter_up(image: np.ndarray) -> np.ndarray:
    """Scanlines of one (sub-)image with the PNG 'Up' filter, each byte minus the one above:
    uint8 (rows, 1 + row bytes), C-contiguous (zlib reads it without a copy)."""
    rows = image.view(np.uint8).reshape(image.shape[0], -1)
    filtered = np.empty((rows.shape[0], rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = _FILTER_UP
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # wraps modulo 256, as PNG wants
    return filtered


class _PngInfo:
    def __init__(self, bit_depth: int, colour_type: int, text: dict[str, str]):
        self.bit_depth = bit_depth
        self.colour_type = colour_type
        self.text = text


def _parse_chunks(path: str, data: bytes) -> _PngInfo:
    """Walk the chunks, checking structure and CRCs; return IHDR fields and tEXt entries."""
    if not data:
        raise PngError(path, "empty file, expected a PNG")
    if data[:8] != _SIGNATURE:
        raise PngError(path, "not a PNG file (bad signature)")
    position, ihdr, text, seen_iend, seen_idat = 8, None, {}, False, False
    while not seen_iend:
        if position + 8 > len(data):
            raise PngError(path, "truncated PNG: the file ends before the IEND chunk")
        length, kind = struct.unpack_from(">I4s", data, position)
        end = position + 12 + length
        if end > len(data):
            raise PngError(path, f"truncated PNG: chunk {kind!r} runs past the end of the file")
        payload = data[position + 8 : end - 4]
        (crc,) = struct.unpack_from(">I", data, end - 4)
        if zlib.crc32(kind + payload) != crc:
            raise PngError(path, f"damaged PNG: CRC mismatch in chunk {kind!r}")
        if position == 8 and kind != b"IHDR":
            raise PngError(path, "damaged PNG: the first chunk is not IHDR")
        if kind == b"IHDR":
            if length != 13:
                raise PngError(path, "damaged PNG: IHDR has the wrong length")
            ihdr = struct.unpack(">IIBBBBB", payload)
        elif kind == b"tEXt" and b"\0" in payload:
            key, value = payload.split(b"\0", 1)
            text[key.decode("latin-1")] = value.decode("latin-1")
        elif kind == b"IDAT":
            seen_idat = True
        seen_iend = kind == b"IEND"
        position = end
    if not seen_idat:
        raise PngError(path, "damaged PNG: no image data (IDAT)")
    return _PngInfo(ihdr[2], ihdr[3], text)


def _decode_pixels(path: str, data: bytes, max_pixels: int) -> np.ndarray:
    import cv2  # reading only: a writer (project's PNG output) need not load OpenCV

    check_image_size(path, *png_header_size(data), max_pixels=max_pixels, error=PngError)
    pixels = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise PngError(path, "damaged PNG: the image data cannot be decoded")
    return pixels
