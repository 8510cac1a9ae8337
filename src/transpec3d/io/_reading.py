"""What the file readers share: the user errors for a file that cannot be opened, and the
size check of a raw image payload."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from transpec3d.errors import InputError


@contextlib.contextmanager
def open_errors(path: str, error: type[InputError], kind: str) -> Iterator[None]:
    """Turn a missing file or a directory met in the body into ``error(path, ...)``.

    Parameters
    ----------
    path : str
        The file being read, for the message.
    error : type
        :class:`~transpec3d.errors.InputError` or the format's subclass of it.
    kind : str
        Format name for the message (``"PLY"`` gives "is a directory, not a PLY file").
    """
    try:
        yield
    except FileNotFoundError:
        raise error(path, "no such file") from None
    except IsADirectoryError:
        raise error(path, f"is a directory, not a {kind} file") from None


def read_whole_file(path: str, error: type[InputError], kind: str) -> bytes:
    """The bytes of `path`, with the errors of :func:`open_errors`."""
    with open_errors(path, error, kind), open(path, "rb") as file:
        return file.read()


def check_image_payload(path: str, error: type[InputError], kind: str, width: int,
                        height: int, channels: int, expected: int, available: int) -> None:
    """Raise ``error(path, ...)`` unless the data after the header is exactly `expected` bytes.

    Parameters
    ----------
    width, height, channels : int
        Image size from the header (px), for the message.
    expected, available : int
        Bytes the header calls for and bytes the file holds after the header.
    """
    if available != expected:
        problem = f"truncated {kind} data" if available < expected else "extra bytes after the data"
        size_text = f"a {width}x{height}x{channels} image needs {expected} bytes"
        raise error(path, f"{problem}: {size_text}, found {available}")
