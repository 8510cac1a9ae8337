"""PLY point clouds: ascii, binary little endian and binary big endian.

Only what a point cloud needs is materialised: one element (``vertex`` by default) comes
back as a dict of 1-D arrays, one per property, in the file's scalar types. Other elements,
including meshes' ``face`` lists, are skipped over correctly. Binary data is read with
:func:`numpy.fromfile` in one go and ascii data with :func:`numpy.loadtxt`, so large clouds
never go through per-line Python.

Every problem with a file raises :class:`PlyError`, whose message names the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping

import numpy as np

from transpec3d.io._ply_body import fixed_rows_offset, read_ascii, read_binary
from transpec3d.io._ply_format import (
    ENDIAN,
    FORMATS,
    TYPE_NAME,
    PlyError,
    find_element,
    read_header,
    select_properties,
)
from transpec3d.io._reading import open_errors
from transpec3d.io.atomic import atomic_path

__all__ = ["FORMATS", "PlyError", "check_ply", "read_ply", "write_ply"]

_ASCII_FORMAT = {"f4": "%.9g", "f8": "%.17g"}  # enough digits to round-trip exactly


def read_ply(
    path: str | os.PathLike, element: str = "vertex", properties: Iterable[str] | None = None
) -> dict[str, np.ndarray]:
    """Read the properties of one element of a PLY file.

    Parameters
    ----------
    path : str or os.PathLike
        PLY file, ascii or binary of either byte order.
    element : str, optional
        Element to read; other elements are skipped.
    properties : iterable of str, optional
        Names to read, in this order. Default: every property of the element, in file order.

    Returns
    -------
    dict of str to numpy.ndarray
        Property name to a 1-D array of length ``count`` in the file's scalar type (native
        byte order). A list property (as in a mesh's faces) comes back as a 1-D object array
        whose items are 1-D arrays of the list's item type. In a binary file of the
        machine's byte order without lists, the arrays are strided views of the rows read
        (no copy).

    Raises
    ------
    PlyError
        Missing or empty file, not PLY, bad header line, unknown type, missing element or
        property, truncated data or element counts that do not match the data.
    """
    return _read_ply(path, element, properties, data=True)


def check_ply(
    path: str | os.PathLike, element="vertex", properties: Iterable[str] | None = None
) -> None:
    """Raise the :class:`PlyError` that :func:`read_ply` would raise, reading no data whose
    size follows from the header (binary rows of fixed size); ascii data and rows with lists
    are read.

    For a file that a later step reads whole anyway: its header and size now, at a fraction
    of the cost.

    Examples
    --------
    >>> import tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "cloud.ply")
    >>> write_ply(path, {"x": np.zeros(3), "y": np.zeros(3), "z": np.ones(3)})
    >>> check_ply(path, properties=["x", "y", "z"])
    >>> with open(path, "r+b") as file:
    ...     _ = file.truncate(os.path.getsize(path) - 1)
    >>> check_ply(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    transpec3d.io._ply_format.PlyError: ...cloud.ply: truncated PLY data: ...
    """
    _read_ply(path, element, properties, data=False)


def _read_ply(path, element, properties, *, data: bool) -> dict[str, np.ndarray] | None:
    """:func:`read_ply`; with ``data=False`` None where :func:`check_ply` may stop early."""
    path = os.fspath(path)
    if isinstance(properties, str):
        properties = [properties]
    try:
        with open_errors(path, PlyError, "PLY"), open(path, "rb") as file:
            header = read_header(path, file)
            target = find_element(path, header, element)
            names = select_properties(path, target, properties)
            if header.fmt == "ascii":
                file.seek(header.data_offset)
                columns = read_ascii(path, file.read(), header, target)
            elif not data and fixed_rows_offset(path, file, header, target) is not None:
                return None
            else:
                columns = read_binary(path, file, header, target)
    except PermissionError:
        raise PlyError(path, "permission denied") from None
    return {name: columns[name] for name in names}


def write_ply(
    path: str | os.PathLike,
    columns: Mapping[str, np.ndarray],
    *,
    fmt: str = "binary_little_endian",
    element: str = "vertex",
    comments: Iterable[str] = (),
) -> None:
    """Write one element of equally long columns as a PLY file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    columns : mapping of str to array_like
        Property name to a 1-D array; all of the same length. Types map to PLY scalars
        (``uint8`` -> ``uchar``, ``float64`` -> ``double``, ...); ``bool`` is written as
        ``uchar``, ``int64``/``uint64`` as ``int``/``uint`` when every value fits.
    fmt : {"binary_little_endian", "binary_big_endian", "ascii"}, optional
        Encoding. Ascii floats are written with enough digits to read back bit-exactly.
    element : str, optional
        Element name.
    comments : iterable of str, optional
        Header comment lines (no line breaks).
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {', '.join(FORMATS)}, not {fmt!r}")
    _check_name("element", element)
    comments = list(comments)
    for comment in comments:
        if "\n" in comment or "\r" in comment or not comment.isascii():
            raise ValueError(f"a PLY comment is one line of ASCII text, not {comment!r}")
    arrays = {name: _ply_column(name, values) for name, values in columns.items()}
    if not arrays:
        raise ValueError("write_ply needs at least one column")
    lengths = {len(values) for values in arrays.values()}
    if len(lengths) != 1:
        sizes = ", ".join(f"{n}: {len(v)}" for n, v in arrays.items())
        raise ValueError(f"PLY columns must have the same length, got {sizes}")
    (count,) = lengths

    lines = ["ply", f"format {fmt} 1.0"]
    lines += [f"comment {c}".rstrip() for c in comments]
    lines.append(f"element {element} {count}")
    lines += [f"property {TYPE_NAME[v.dtype]} {n}" for n, v in arrays.items()]
    lines.append("end_header")
    header = ("\n".join(lines) + "\n").encode("ascii")

    endian = ENDIAN[fmt]
    record_dtype = np.dtype([(n, v.dtype.newbyteorder(endian)) for n, v in arrays.items()])
    record = np.empty(count, record_dtype)
    for name, values in arrays.items():
        record[name] = values
    with atomic_path(path) as tmp, open(tmp, "wb") as file:
        file.write(header)
        if fmt == "ascii":
            formats = [_ASCII_FORMAT.get(v.dtype.str[1:], "%d") for v in arrays.values()]
            np.savetxt(file, record, fmt=formats, delimiter=" ")
        else:
            record.tofile(file)


# --- writing ------------------------------------------------------------------------------


def _check_name(what: str, name: str) -> None:
    plain = isinstance(name, str) and name.isascii() and name and not any(map(str.isspace, name))
    if not plain:
        raise ValueError(f"a PLY {what} name must be non-empty ASCII without spaces: {name!r}")


def _ply_column(name: str, values) -> np.ndarray:
    _check_name("property", name)
    array = np.asarray(values)
    if array.ndim != 1:
        raise ValueError(f"PLY column {name!r} must be 1-D, got shape {array.shape}")
    if array.dtype == np.bool_:
        return array.astype(np.uint8)
    if array.dtype in (np.int64, np.uint64):
        narrow = np.dtype(np.int32 if array.dtype == np.int64 else np.uint32)
        info = np.iinfo(narrow)
        if array.size and (array.min() < info.min or array.max() > info.max):
            raise ValueError(
                f"PLY column {name!r} has values outside the {narrow} range PLY can store"
            )
        return array.astype(narrow)
    if array.dtype.newbyteorder("=") not in TYPE_NAME:
        raise ValueError(
            f"PLY column {name!r} has type {array.dtype}, which PLY cannot store "
            "(use int8/16/32, uint8/16/32, float32 or float64)"
        )
    return array.astype(array.dtype.newbyteorder("="), copy=False)
