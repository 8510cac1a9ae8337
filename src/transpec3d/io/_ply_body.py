"""The PLY data after the header: binary rows (fixed size read in one go, rows with lists
walked) and ascii rows, for the one element that :func:`~transpec3d.io.ply.read_ply` reads.
"""

from __future__ import annotations

import os
import struct

import numpy as np

from transpec3d.io._ply_format import ENDIAN, Element, Header, PlyError

# --- binary data --------------------------------------------------------------------------


def read_binary(path: str, file, header: Header, target: Element) -> dict[str, np.ndarray]:
    endian = ENDIAN[header.fmt]
    offset = fixed_rows_offset(path, file, header, target)
    if offset is not None:
        file.seek(offset)
        record = np.fromfile(file, target.record_dtype(endian), target.count)
        # Views of the rows just read (fresh and writable), not copies: the callers stack
        # the columns they use, which would otherwise copy them twice.
        return _native_columns(record, copy=False)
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


def fixed_rows_offset(path: str, file, header: Header, target: Element) -> int | None:
    """Where `target`'s rows start in a binary PLY `file` whose rows all have a fixed size,
    the file's size checked against the header's counts (PlyError when the data is truncated
    or longer); None when some element has list properties (only walking the data tells)."""
    if any(e.has_lists for e in header.elements):
        return None
    # The hot path: every row has a fixed size, so offsets are known without reading.
    endian = ENDIAN[header.fmt]
    offset = header.data_offset
    for element in header.elements:
        if element is target:
            break
        offset += element.count * element.record_dtype(endian).itemsize
    expected = header.data_offset + sum(
        e.count * e.record_dtype(endian).itemsize for e in header.elements
    )
    _check_size(path, os.fstat(file.fileno()).st_size, expected)
    return offset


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


def _native_columns(record: np.ndarray, copy: bool = True) -> dict[str, np.ndarray]:
    """The columns of `record` in native byte order; without `copy`, those already in it
    are views of `record`."""
    return {
        name: record[name].astype(record.dtype[name].newbyteorder("="), copy=copy)
        for name in record.dtype.names
    }


def _walk_binary_element(
    path: str, buffer: bytes, offset: int, element: Element, endian: str, keep: bool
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


def _fixed_length_dtype(element: Element, endian: str, lengths: dict[str, int]) -> np.dtype:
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


def _need(path: str, buffer: bytes, end: int, element: Element) -> None:
    if end > len(buffer):
        raise PlyError(path, f"truncated PLY data: the file ends inside element {element.name!r}")


def _object_rows(rows) -> np.ndarray:
    out = np.empty(len(rows), dtype=object)
    for i, row in enumerate(rows):
        out[i] = np.asarray(row)
    return out


def _empty_columns(element: Element) -> dict[str, np.ndarray]:
    return {
        p.name: np.empty(0, dtype=object if p.is_list else p.dtype) for p in element.properties
    }


# --- ascii data ---------------------------------------------------------------------------


def read_ascii(path: str, data: bytes, header: Header, target: Element) -> dict[str, np.ndarray]:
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


def _parse_ascii_rows(path: str, lines: list[str], element: Element, first_line: int):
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


def _parse_ascii_list_rows(path: str, lines: list[str], element: Element):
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
