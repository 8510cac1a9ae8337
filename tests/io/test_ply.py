import struct

import numpy as np
import plyfile
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from transpec3d.io.ply import FORMATS, PlyError, read_ply, write_ply

SCALAR_TYPES = ["i1", "u1", "i2", "u2", "i4", "u4", "f4", "f8"]
ALIASES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def extremes(code: str) -> np.ndarray:
    dtype = np.dtype(code)
    if dtype.kind == "f":
        info = np.finfo(dtype)
        values = [0.0, -0.0, 1 / 3, -2.5, info.max, info.min, info.tiny, info.smallest_subnormal,
                  np.inf, -np.inf, np.nan, info.eps]  # fmt: skip
    else:
        info = np.iinfo(dtype)
        values = [0, 1, info.min, info.max, info.max // 3]
    return np.array(values, dtype)


def assert_same(actual: np.ndarray, expected: np.ndarray, bitwise: bool = False) -> None:
    """Equal values, -0.0 kept; binary files also keep NaN payloads (ascii writes 'nan')."""
    expected = expected.astype(expected.dtype.newbyteorder("="))
    assert actual.dtype == expected.dtype
    np.testing.assert_array_equal(actual, expected)
    if bitwise:
        assert actual.tobytes() == expected.tobytes()
    elif expected.dtype.kind == "f":
        numbers = ~np.isnan(expected)
        assert np.array_equal(np.signbit(actual[numbers]), np.signbit(expected[numbers]))


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("code", SCALAR_TYPES)
def test_round_trip_every_format_and_type(tmp_path, fmt, code):
    values = extremes(code)
    path = tmp_path / "c.ply"
    write_ply(path, {"v": values, "i": np.arange(values.size, dtype=np.int32)}, fmt=fmt)
    columns = read_ply(path)
    assert list(columns) == ["v", "i"]
    assert_same(columns["v"], values, bitwise=fmt != "ascii")
    # an independent reader agrees
    assert_same(plyfile.PlyData.read(str(path))["vertex"]["v"].astype(values.dtype), values)


column_dtypes = st.sampled_from(SCALAR_TYPES).map(np.dtype)
names = st.text("abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=8)


@st.composite
def clouds(draw):
    length = draw(st.integers(0, 30))
    keys = draw(st.lists(names, min_size=1, max_size=5, unique=True))
    return {
        k: draw(hnp.arrays(draw(column_dtypes), length, elements={"allow_subnormal": True}))
        for k in keys
    }


@SETTINGS
@given(cloud=clouds(), fmt=st.sampled_from(FORMATS), element=names)
def test_random_columns_round_trip(tmp_path, cloud, fmt, element):
    path = tmp_path / "r.ply"
    write_ply(path, cloud, fmt=fmt, element=element, comments=["made by a test"])
    columns = read_ply(path, element)
    assert list(columns) == list(cloud)
    for name, values in cloud.items():
        assert_same(columns[name], values, bitwise=fmt != "ascii")


def test_hand_written_ascii_file_with_aliases_comments_and_faces(tmp_path):
    text = (
        "ply\r\n"
        "format ascii 1.0\r\n"
        "comment typed by hand\r\n"
        "obj_info nothing\r\n"
        "element vertex 3\r\n"
        "property float32 x\r\n"
        "property double y\r\n"
        "property uchar red\r\n"
        "property int16 label\r\n"
        "element face 2\r\n"
        "property list uint8 int vertex_indices\r\n"
        "element camera 1\r\n"
        "property float focal\r\n"
        "end_header\r\n"
        "0.5 -1.25 255 -7\r\n"
        "1e3 3.0 0 32767\r\n"
        "-0 0.1 17 0\r\n"
        "3 0 1 2\r\n"
        "4 0 1 2 0\r\n"
        "12.5\r\n"
    )
    path = tmp_path / "hand.ply"
    path.write_bytes(text.encode())
    v = read_ply(path)
    assert v["x"].dtype == np.float32 and v["y"].dtype == np.float64
    assert v["red"].dtype == np.uint8 and v["label"].dtype == np.int16
    np.testing.assert_array_equal(v["x"], np.float32([0.5, 1000, 0]))
    np.testing.assert_array_equal(v["y"], [-1.25, 3.0, 0.1])
    np.testing.assert_array_equal(v["red"], [255, 0, 17])
    np.testing.assert_array_equal(v["label"], [-7, 32767, 0])
    faces = read_ply(path, "face")["vertex_indices"]
    assert [f.tolist() for f in faces] == [[0, 1, 2], [0, 1, 2, 0]]
    assert faces[0].dtype == np.int32
    assert read_ply(path, "camera") == {"focal": pytest.approx(np.float32([12.5]))}


def test_hand_built_big_endian_binary_file(tmp_path):
    header = (
        b"ply\nformat binary_big_endian 1.0\nelement face 2\nproperty list uchar uint idx\n"
        b"element vertex 2\nproperty ushort a\nproperty double b\nend_header\n"
    )
    faces = struct.pack(">BIII", 3, 0, 1, 1) + struct.pack(">BII", 2, 1, 0)  # varying lengths
    vertices = struct.pack(">Hd", 513, -2.5) + struct.pack(">Hd", 65535, 1e-300)
    path = tmp_path / "be.ply"
    path.write_bytes(header + faces + vertices)
    v = read_ply(path)
    assert v["a"].dtype == np.uint16 and v["a"].dtype.isnative
    np.testing.assert_array_equal(v["a"], [513, 65535])
    np.testing.assert_array_equal(v["b"], [-2.5, 1e-300])
    assert [f.tolist() for f in read_ply(path, "face")["idx"]] == [[0, 1, 1], [1, 0]]


@pytest.mark.parametrize("text", [False, True])
@pytest.mark.parametrize("byte_order", ["<", ">"])
@pytest.mark.parametrize("lengths", [[3, 3, 3], [3, 4, 0]])
def test_mesh_faces_before_vertices_are_skipped(tmp_path, text, byte_order, lengths):
    vertex = np.array([(0.0, 1.0), (2.0, 3.0)], dtype=[("x", "f4"), ("y", "f8")])
    face = np.empty(len(lengths), dtype=[("vertex_indices", "O"), ("flag", "u1")])
    for i, n in enumerate(lengths):
        face[i] = (np.arange(n, dtype=np.int32), i)
    elements = [
        plyfile.PlyElement.describe(face, "face"), plyfile.PlyElement.describe(vertex, "vertex")
    ]
    path = tmp_path / "mesh.ply"
    plyfile.PlyData(elements, text=text, byte_order=byte_order).write(str(path))
    v = read_ply(path, properties=["y", "x"])
    assert list(v) == ["y", "x"]
    np.testing.assert_array_equal(v["x"], [0.0, 2.0])
    np.testing.assert_array_equal(v["y"], [1.0, 3.0])
    f = read_ply(path, "face")
    assert [row.tolist() for row in f["vertex_indices"]] == [list(range(n)) for n in lengths]
    np.testing.assert_array_equal(f["flag"], np.arange(len(lengths)))


def test_conformance_cloud(tmrp_dir):
    cloud = read_ply(tmrp_dir / "cloud.ply", properties=("x", "y", "z", "raster_x", "raster_y"))
    assert {k: (v.dtype, v.shape) for k, v in cloud.items()} == {
        "x": (np.float64, (2685,)), "y": (np.float64, (2685,)), "z": (np.float64, (2685,)),
        "raster_x": (np.int32, (2685,)), "raster_y": (np.int32, (2685,)),
    }  # fmt: skip
    reference = plyfile.PlyData.read(str(tmrp_dir / "cloud.ply"))["vertex"]
    for name, values in cloud.items():
        np.testing.assert_array_equal(values, reference[name])
    pairs = cloud["raster_x"].astype(np.int64) * 100_000 + cloud["raster_y"]
    assert np.unique(pairs).size == pairs.size
    # positions inside the 150 x 120 target image
    assert cloud["x"].min() > -1 and cloud["x"].max() < 150
    assert cloud["y"].min() > -1 and cloud["y"].max() < 120


def test_missing_property_names_file_property_and_the_ones_present(tmp_path):
    path = tmp_path / "c.ply"
    write_ply(path, {"x": np.zeros(2), "y": np.zeros(2)})
    with pytest.raises(PlyError) as error:
        read_ply(path, properties=["x", "raster_x"])
    message = str(error.value)
    assert str(path) in message and "'raster_x'" in message and "'x', 'y'" in message
    with pytest.raises(PlyError, match="no element 'face'.*'vertex'"):
        read_ply(path, "face")
    assert list(read_ply(path, properties="y")) == ["y"]


def good_header(fmt="binary_little_endian", count=2):
    return (
        f"ply\nformat {fmt} 1.0\nelement vertex {count}\nproperty double x\nproperty int n\n"
        "end_header\n"
    ).encode()


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        (b"", "empty file"),
        (b"PK\x03\x04 zip", "not a PLY file"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\n", "no 'end_header'"),
        (b"ply\nelement vertex 0\nend_header\n", "no 'format' line"),
        (b"ply\nformat utf8 1.0\nend_header\n", "line 2"),
        (b"ply\nformat ascii 2.0\nend_header\n", "version"),
        (b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", "non-negative integer"),
        (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "before any 'element'"),
        (b"ply\nformat ascii 1.0\nelement v 0\nproperty int64 x\nend_header\n", "type 'int64'"),
        (b"ply\nformat ascii 1.0\nelement v 0\nproperty float x\nproperty float x\nend_header\n",
         "twice"),
        (b"ply\nformat ascii 1.0\nelement v 0\nproperty list float int x\nend_header\n",
         "integer type"),
        (b"ply\nformat ascii 1.0\nvertices 3\nend_header\n", "unknown keyword 'vertices'"),
        (b"ply\nformat ascii 1.0\ncomment \xff\nend_header\n", "non-ASCII"),
        (good_header() + b"\0" * 23, "truncated"),
        (b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty list uint int i\n"
         b"end_header\n\xff\xff\xff\xff\0\0\0\0", "ends inside element 'vertex'"),
        (good_header() + b"\0" * 25, "counts in the PLY header do not match"),
        (good_header("ascii", 3) + b"1.5 2\n2.5 3\n", "truncated"),
        (good_header("ascii", 2) + b"1.5 2\n2.5 3\n4 4\n", "do not match"),
        (good_header("ascii", 2) + b"1.5 2\n2.5\n", "requires 2 columns"),
        (good_header("ascii", 2) + b"1.5 2\n2.5 3.5\n", "could not convert"),
        (good_header("ascii", 2) + b"1.5 2\nabc 3\n", "could not convert"),
        (good_header("ascii", 2) + b"1.5 2\n\n", "declares 2 rows"),
    ],
)
def test_bad_files_raise_ply_error_naming_the_file(tmp_path, content, phrase):
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(PlyError, match=phrase) as error:
        read_ply(path, element="v" if b"element v " in content else "vertex")
    assert str(error.value).startswith(str(path) + ": ")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(PlyError, match="no such file"):
        read_ply(tmp_path / "nope.ply")
    with pytest.raises(PlyError, match="directory"):
        read_ply(tmp_path)


def sample_file(fmt: str) -> bytes:
    vertex = np.array([(0.5, -3, 7), (1e10, 4, 255), (-2.0, 0, 1)],
                      dtype=[("x", "f8"), ("n", "i4"), ("c", "u1")])  # fmt: skip
    face = np.array([([0, 1, 2],), ([2, 1, 0, 1],)], dtype=[("vertex_indices", "O")])
    elements = [
        plyfile.PlyElement.describe(vertex, "vertex"), plyfile.PlyElement.describe(face, "face")
    ]
    data = plyfile.PlyData(elements, text=fmt == "ascii", byte_order=">" if "big" in fmt else "<")
    import io

    buffer = io.BytesIO()
    data.write(buffer)
    return buffer.getvalue()


SAMPLES = {fmt: sample_file(fmt) for fmt in FORMATS}


def read_either_way(path):
    """Reading a damaged file either works or raises PlyError - never anything else."""
    for element in ("vertex", "face"):
        try:
            read_ply(path, element)
        except PlyError as error:
            assert str(path) in str(error)


@SETTINGS
@given(
    fmt=st.sampled_from(FORMATS),
    edits=st.lists(
        st.tuples(st.sampled_from(["replace", "insert", "delete"]),
                  st.floats(0, 1, exclude_max=True), st.integers(0, 255)),
        min_size=1, max_size=4,
    ),
    header_only=st.booleans(),
)  # fmt: skip
def test_random_corruption_raises_only_ply_error(tmp_path, fmt, edits, header_only):
    data = bytearray(SAMPLES[fmt])
    for operation, where, value in edits:
        span = data.find(b"end_header") + 11 if header_only and b"end_header" in data else len(data)
        position = int(where * span)
        if operation == "replace":
            data[position] = value
        elif operation == "insert":
            data.insert(position, value)
        else:
            del data[position]
    path = tmp_path / "corrupt.ply"
    path.write_bytes(bytes(data))
    read_either_way(path)


@SETTINGS
@given(fmt=st.sampled_from(FORMATS), keep=st.floats(0, 1, exclude_max=True))
def test_truncation_raises_ply_error(tmp_path, fmt, keep):
    data = SAMPLES[fmt]
    path = tmp_path / "short.ply"
    path.write_bytes(data[: int(keep * len(data))])
    if fmt == "ascii":  # cutting a number short can leave a valid file
        read_either_way(path)
    else:
        with pytest.raises(PlyError):
            read_ply(path, "face")


def test_write_converts_bool_and_narrows_int64(tmp_path):
    path = tmp_path / "c.ply"
    write_ply(path, {"ok": np.array([True, False]), "n": np.array([-5, 2**31 - 1]),
                     "u": np.array([0, 2**32 - 1], np.uint64)})  # fmt: skip
    columns = read_ply(path)
    assert columns["ok"].dtype == np.uint8 and columns["ok"].tolist() == [1, 0]
    assert columns["n"].dtype == np.int32 and columns["n"].tolist() == [-5, 2**31 - 1]
    assert columns["u"].dtype == np.uint32 and columns["u"].tolist() == [0, 2**32 - 1]
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "property uchar ok\nproperty int n\nproperty uint u\n" in header


@pytest.mark.parametrize(
    ("columns", "kwargs", "phrase"),
    [
        ({"x": np.zeros(2), "y": np.zeros(3)}, {}, "same length"),
        ({"x": np.zeros((2, 2))}, {}, "1-D"),
        ({"x": np.array([2**40])}, {}, "outside"),
        ({"x": np.zeros(2, np.complex128)}, {}, "cannot store"),
        ({"a b": np.zeros(2)}, {}, "without spaces"),
        ({}, {}, "at least one column"),
        ({"x": np.zeros(2)}, {"fmt": "binary"}, "fmt must be"),
        ({"x": np.zeros(2)}, {"comments": ["two\nlines"]}, "one line of ASCII"),
        ({"x": np.zeros(2)}, {"comments": ["Würfel"]}, "one line of ASCII"),
    ],
)
def test_write_rejects_what_ply_cannot_hold_and_leaves_no_file(tmp_path, columns, kwargs, phrase):
    with pytest.raises(ValueError, match=phrase):
        write_ply(tmp_path / "out.ply", columns, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_big_endian_header_and_bytes(tmp_path):
    path = tmp_path / "be.ply"
    write_ply(path, {"v": np.array([1], np.uint16)}, fmt="binary_big_endian", element="pt",
              comments=["hi"])  # fmt: skip
    assert path.read_bytes() == (
        b"ply\nformat binary_big_endian 1.0\ncomment hi\nelement pt 1\nproperty ushort v\n"
        b"end_header\n\x00\x01"
    )
