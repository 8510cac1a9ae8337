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
import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from transpec3d.errors import InputError
from transpec3d.io._reading import open_errors
from transpec3d.io.atomic import atomic_path

__all__ = ["PlyError", "read_ply", "write_ply"]

FORMATS = ("ascii", "binary_little_endian", "binary_big_endian")

_SCALAR_TYPES = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}  # fmt: skip
# The original names: every PLY reader understands them, not all know the sized aliases.
_TYPE_NAME = {
    np.dtype(code): name
    for name, code in _SCALAR_TYPES.items()
    if name in ("char", "uchar", "short", "ushort", "int", "uint", "float", "double")
}
_ENDIAN = {"ascii": "<", "binary_little_endian": "<", "binary_big_endian": ">"}
_END_HEADER = re.compile(rb"(?:^|\n)end_header[ \t]*\r?\n")
_ASCII_FORMAT = {"f4": "%.9g", "f8": "%.17g"}  # enough digits to round-trip exactly
_HEADER_READ_LIMIT = 1 << 24


class PlyError(InputError):
    """A PLY file that cannot be read: not PLY, bad header, truncated or inconsistent data."""


@dataclass(frozen=True)
class _Property:
    name: str
    dtype: np.dtype  # scalar type, or the item type of a list
    count_dtype: np.dtype | None = None  # None for a scalar property

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None


@dataclass
class _Element:
    name: str
    count: int
    properties: list[_Property] = field(default_factory=list)

    @property
    def has_lists(self) -> bool:
        return any(p.is_list for p in self.properties)

    def record_dtype(self, endian: str) -> np.dtype:
        """Structured dtype of one row (scalar properties only)."""
        return np.dtype([(p.name, p.dtype.newbyteorder(endian)) for p in self.properties])


@dataclass
class _Header:
    fmt: str
    elements: list[_Element]
    data_offset: int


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
        whose items are 1-D arrays of the list's item type.

    Raises
    ------
    PlyError
        Missing or empty file, not PLY, bad header line, unknown type, missing element or
        property, truncated data or element counts that do not match the data.
    """
    path = os.fspath(path)
    if isinstance(properties, str):
        properties = [properties]
    try:
        with open_errors(path, PlyError, "PLY"), open(path, "rb") as file:
            header = _read_header(path, file)
            target = _find_element(path, header, element)
            names = _select(path, target, properties)
            if header.fmt == "ascii":
                file.seek(header.data_offset)
                columns = _read_ascii(path, file.read(), header, target)
            else:
                columns = _read_binary(path, file, header, target)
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
    lines += [f"property {_TYPE_NAME[v.dtype]} {n}" for n, v in arrays.items()]
    lines.append("end_header")
    header = ("\n".join(lines) + "\n").encode("ascii")

    endian = _ENDIAN[fmt]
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


# --- header -------------------------------------------------------------------------------


def _read_header(path: str, file) -> _Header:
    """Parse the header; leave the data offset in the result."""
    raw = file.read(1 << 16)
    if not raw:
        raise PlyError(path, "empty file, expected a PLY header")
    if not re.match(rb"ply[ \t]*\r?\n", raw[:8]):
        raise PlyError(path, "not a PLY file (it does not start with the line 'ply')")
    match = _END_HEADER.search(raw)
    while match is None and len(raw) < _HEADER_READ_LIMIT:
        more = file.read(1 << 16)
        if not more:
            break
        raw += more
        match = _END_HEADER.search(raw)
    if match is None:
        raise PlyError(path, "PLY header has no 'end_header' line (file truncated or damaged)")
    try:
        text = raw[: match.start()].decode("ascii")
    except UnicodeDecodeError:
        raise PlyError(path, "PLY header contains non-ASCII bytes") from None
    return _parse_header_lines(path, text.splitlines(), match.end())


def _parse_header_lines(path: str, lines: list[str], data_offset: int) -> _Header:
    fmt = None
    elements: list[_Element] = []
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()

        def bad(problem: str, number=number, line=line) -> PlyError:
            return PlyError(path, f"bad PLY header line {number} ({line.strip()!r}): {problem}")

        if not words or words[0] in ("comment", "obj_info"):
            continue
        keyword = words[0]
        if keyword == "format":
            if fmt is not None:
                raise bad("a second 'format' line")
            if len(words) != 3 or words[1] not in FORMATS:
                raise bad(f"expected 'format <{'|'.join(FORMATS)}> 1.0'")
            if words[2] not in ("1.0", "1"):
                raise bad(f"unsupported PLY version {words[2]!r} (only 1.0 exists)")
            fmt = words[1]
        elif keyword == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise bad("expected 'element <name> <count>' with a non-negative integer count")
            if any(e.name == words[1] for e in elements):
                raise bad(f"element {words[1]!r} is declared twice")
            elements.append(_Element(words[1], int(words[2])))
        elif keyword == "property":
            if not elements:
                raise bad("a property before any 'element' line")
            prop = _parse_property(words, bad)
            if any(p.name == prop.name for p in elements[-1].properties):
                raise bad(f"property {prop.name!r} is declared twice")
            elements[-1].properties.append(prop)
        else:
            raise bad(f"unknown keyword {keyword!r}")
    if fmt is None:
        raise PlyError(path, "PLY header has no 'format' line")
    return _Header(fmt, elements, data_offset)


def _parse_property(words: list[str], bad) -> _Property:
    def scalar(type_name: str) -> np.dtype:
        if type_name not in _SCALAR_TYPES:
            raise bad(f"unknown type {type_name!r}; PLY types are {', '.join(_SCALAR_TYPES)}")
        return np.dtype(_SCALAR_TYPES[type_name])

    if len(words) >= 2 and words[1] == "list":
        if len(words) != 5:
            raise bad("expected 'property list <count type> <item type> <name>'")
        count_dtype = scalar(words[2])
        if count_dtype.kind == "f":
            raise bad(f"a list count must have an integer type, not {words[2]!r}")
        return _Property(words[4], scalar(words[3]), count_dtype)
    if len(words) != 3:
        raise bad("expected 'property <type> <name>'")
    return _Property(words[2], scalar(words[1]))


def _find_element(path: str, header: _Header, name: str) -> _Element:
    for element in header.elements:
        if element.name == name:
            return element
    present = ", ".join(repr(e.name) for e in header.elements) or "none"
    raise PlyError(path, f"no element {name!r} in the PLY header (elements: {present})")


def _select(path: str, element: _Element, properties: Iterable[str] | None) -> list[str]:
    present = [p.name for p in element.properties]
    if properties is None:
        return present
    names = list(properties)
    missing = [n for n in names if n not in present]
    if missing:
        raise PlyError(
            path,
            f"element {element.name!r} has no propert{'y' if len(missing) == 1 else 'ies'} "
            f"{', '.join(map(repr, missing))} (it has {', '.join(map(repr, present)) or 'none'})",
        )
    return names


# --- binary data --------------------------------------------------------------------------


def _read_binary(path: str, file, header: _Header, target: _Element) -> dict[str, np.ndarray]:
    endian = _ENDIAN[header.fmt]
    size = os.fstat(file.fileno()).st_size
    if not any(e.has_lists for e in header.elements):
        # The hot path: every row has a fixed size, so offsets are known without reading.
        offset = header.data_offset
        for element in header.elements:
            if element is target:
                break
            offset += element.count * element.record_dtype(endian).itemsize
        expected = header.data_offset + sum(
            e.count * e.record_dtype(endian).itemsize for e in header.elements
        )
        _check_size(path, size, expected)
        file.seek(offset)
        record = np.fromfile(file, target.record_dtype(endian), target.count)
        return _native_columns(record)
    file.seek(header.data_offset)
    buffer = file.read()
    offset = 0
    columns = None
    for element in header.elements:
        keep = element is target
        offset, read = _walk_binary_element(path, buffer, offset, element, endian, keep)
        if keep:
            columns = read
    _check_size(path, len(buffer), offset)
    return columns


def _check_size(path: str, size: int, expected: int) -> None:
    if size < expected:
        raise PlyError(
            path, f"truncated PLY data: the header needs {expected} bytes, the file has {size}"
        )
    if size > expected:
        raise PlyError(
            path,
            f"{size - expected} bytes after the last element: the element counts in the PLY "
            "header do not match the data",
        )


def _native_columns(record: np.ndarray) -> dict[str, np.ndarray]:
    return {
        name: record[name].astype(record.dtype[name].newbyteorder("="))
        for name in record.dtype.names
    }


def _walk_binary_element(
    path: str, buffer: bytes, offset: int, element: _Element, endian: str, keep: bool
) -> tuple[int, dict[str, np.ndarray] | None]:
    """Step over (and, if `keep`, decode) an element; return the offset after it."""
    if element.count == 0:
        return offset, _empty_columns(element)
    if not element.has_lists:
        record_dtype = element.record_dtype(endian)
        end = offset + element.count * record_dtype.itemsize
        _need(path, buffer, end, element)
        if not keep:
            return end, None
        return end, _native_columns(np.frombuffer(buffer, record_dtype, element.count, offset))
    # Meshes nearly always have the same list length in every row (triangles): take the lengths
    # of the first row, decode all rows at once and confirm; fall back to row by row otherwise.
    _, first_row = _read_row(path, buffer, offset, element, endian)
    lengths = {p.name: len(first_row[p.name]) for p in element.properties if p.is_list}
    fixed = _fixed_length_dtype(element, endian, lengths)
    end = offset + element.count * fixed.itemsize
    if end <= len(buffer):
        rows = np.frombuffer(buffer, fixed, element.count, offset)
        if all(np.all(rows[f"{name} count"] == n) for name, n in lengths.items()):
            if not keep:
                return end, None
            return end, {
                p.name: _object_rows(rows[p.name].astype(p.dtype))
                if p.is_list
                else rows[p.name].astype(p.dtype)
                for p in element.properties
            }
    values: dict[str, list] = {p.name: [] for p in element.properties}
    for _ in range(element.count):
        offset, row = _read_row(path, buffer, offset, element, endian)
        if keep:
            for name, value in row.items():
                values[name].append(value)
    if not keep:
        return offset, None
    return offset, {
        p.name: _object_rows(values[p.name]) if p.is_list else np.array(values[p.name], p.dtype)
        for p in element.properties
    }


def _fixed_length_dtype(element: _Element, endian: str, lengths: dict[str, int]) -> np.dtype:
    """Row dtype when every list of `element` has the given length."""
    fields = []
    for p in element.properties:
        if p.is_list:
            fields.append((f"{p.name} count", p.count_dtype.newbyteorder(endian)))
            fields.append((p.name, p.dtype.newbyteorder(endian), (lengths[p.name],)))
        else:
            fields.append((p.name, p.dtype.newbyteorder(endian)))
    return np.dtype(fields)


def _read_row(path, buffer, offset, element, endian) -> tuple[int, dict]:
    """Decode one row: scalars as Python numbers, lists as arrays; return the next offset."""
    row = {}
    for p in element.properties:
        if p.is_list:
            _need(path, buffer, offset + p.count_dtype.itemsize, element)
            (count,) = struct.unpack_from(endian + p.count_dtype.char, buffer, offset)
            if count < 0:
                raise PlyError(path, f"negative list length {count} in element {element.name!r}")
            offset += p.count_dtype.itemsize
            end = offset + count * p.dtype.itemsize
            _need(path, buffer, end, element)
            items = np.frombuffer(buffer, p.dtype.newbyteorder(endian), count, offset)
            row[p.name] = items.astype(p.dtype)
        else:
            end = offset + p.dtype.itemsize
            _need(path, buffer, end, element)
            (row[p.name],) = struct.unpack_from(endian + p.dtype.char, buffer, offset)
        offset = end
    return offset, row


def _need(path: str, buffer: bytes, end: int, element: _Element) -> None:
    if end > len(buffer):
        raise PlyError(path, f"truncated PLY data: the file ends inside element {element.name!r}")


def _object_rows(rows) -> np.ndarray:
    out = np.empty(len(rows), dtype=object)
    for i, row in enumerate(rows):
        out[i] = np.asarray(row)
    return out


def _empty_columns(element: _Element) -> dict[str, np.ndarray]:
    return {
        p.name: np.empty(0, dtype=object if p.is_list else p.dtype) for p in element.properties
    }


# --- ascii data ---------------------------------------------------------------------------


def _read_ascii(path: str, data: bytes, header: _Header, target: _Element) -> dict[str, np.ndarray]:
    try:
        lines = data.decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise PlyError(path, "non-ASCII bytes in the data of an ascii PLY file") from None
    start = 0
    columns = None
    for element in header.elements:  # one row per line, whatever the element
        end = start + element.count
        if end > len(lines):
            raise PlyError(
                path, f"truncated PLY data: the file ends inside element {element.name!r}"
            )
        if element is target:
            columns = _parse_ascii_rows(path, lines[start:end], element, start)
        start = end
    if any(line.strip() for line in lines[start:]):
        raise PlyError(
            path,
            "lines after the last element: the element counts in the PLY header do not match "
            "the data",
        )
    return columns


def _parse_ascii_rows(path: str, lines: list[str], element: _Element, first_line: int):
    if element.count == 0:
        return _empty_columns(element)
    if element.has_lists:
        return _parse_ascii_list_rows(path, lines, element)
    try:
        record = np.loadtxt(
            lines, dtype=element.record_dtype("="), comments=None, ndmin=1, encoding=None
        )
    except ValueError as error:
        raise PlyError(path, f"bad ascii data in element {element.name!r}: {error}") from None
    if len(record) != element.count:
        raise PlyError(
            path,
            f"element {element.name!r}: the header declares {element.count} rows, the data has "
            f"{len(record)} non-empty lines where they should be",
        )
    return _native_columns(record)


def _parse_ascii_list_rows(path: str, lines: list[str], element: _Element):
    values: dict[str, list] = {p.name: [] for p in element.properties}
    for number, line in enumerate(lines, start=1):
        words = line.split()
        position = 0
        try:
            for p in element.properties:
                if p.is_list:
                    count = int(words[position])
                    if count < 0:
                        raise ValueError(f"negative list length {count}")
                    items = words[position + 1 : position + 1 + count]
                    if len(items) != count:
                        raise ValueError("row ends inside a list")
                    values[p.name].append(np.array(items).astype(p.dtype))
                    position += 1 + count
                else:
                    values[p.name].append(np.array(words[position]).astype(p.dtype)[()])
                    position += 1
        except (ValueError, IndexError, OverflowError) as error:
            raise PlyError(
                path, f"bad ascii data in row {number} of element {element.name!r}: {error}"
            ) from None
        if position != len(words):
            extra = len(words) - position
            where = f"row {number} of element {element.name!r}"
            raise PlyError(path, f"{where} has {extra} extra values")
    return {
        p.name: _object_rows(values[p.name]) if p.is_list else np.array(values[p.name], p.dtype)
        for p in element.properties
    }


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
    if array.dtype.newbyteorder("=") not in _TYPE_NAME:
        raise ValueError(
            f"PLY column {name!r} has type {array.dtype}, which PLY cannot store "
            "(use int8/16/32, uint8/16/32, float32 or float64)"
        )
    return array.astype(array.dtype.newbyteorder("="), copy=False)
