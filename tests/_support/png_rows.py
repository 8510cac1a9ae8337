"""The scanlines of a PNG file as stored, for tests of how images are written."""

import zlib

import numpy as np


def png_scanlines(path) -> tuple[int, np.ndarray]:
    """(bytes of the compressed image data, scanlines (rows, 1 + row bytes) uint8) of a
    non-interlaced 8-bit grey PNG; column 0 holds each row's filter type."""
    data = path.read_bytes()
    width = int.from_bytes(data[16:20], "big")
    position, idat = 8, b""
    while position < len(data):
        length = int.from_bytes(data[position:position + 4], "big")
        kind = data[position + 4:position + 8]
        idat += data[position + 8:position + 8 + length] if kind == b"IDAT" else b""
        position += 12 + length
    return len(idat), np.frombuffer(zlib.decompress(idat), np.uint8).reshape(-1, width + 1)
