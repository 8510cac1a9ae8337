import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from transpec3d.io.bbf import BbfError, read_bbf, write_bbf

SETTINGS = settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def header(size, channels, flags, width, height):
    return b"bbf!" + bytes([0, size, channels, flags]) + struct.pack(">QQ", width, height)


def test_hand_built_big_endian_float32_file(tmp_path):
    path = tmp_path / "h.bbf"
    path.write_bytes(header(4, 1, 0x02, 3, 2) + struct.pack(">6f", 1, 2, 3, 4, 5, float("nan")))
    image = read_bbf(path)
    assert image.dtype == np.float32 and image.dtype.isnative and image.shape == (2, 3)
    np.testing.assert_array_equal(image, [[1, 2, 3], [4, 5, np.nan]])


def test_hand_built_two_channel_uint16_file(tmp_path):
    path = tmp_path / "h.bbf"
    path.write_bytes(header(2, 2, 0x10, 1, 2) + struct.pack("<4H", 1, 2, 3, 65535))
    image = read_bbf(path)
    assert image.dtype == np.uint16 and image.shape == (2, 1, 2)
    np.testing.assert_array_equal(image, [[[1, 2]], [[3, 65535]]])


def test_conformance_file_reads_and_writes_back_byte_identical(tmp_path, tmrp_dir):
    reference = tmrp_dir / "tmrp_max.bbf"
    image = read_bbf(reference)
    assert image.shape == (120, 150) and image.dtype == np.float64
    assert 0 < np.isnan(image).mean() < 0.5
    write_bbf(tmp_path / "again.bbf", image)
    assert (tmp_path / "again.bbf").read_bytes() == reference.read_bytes()


images = hnp.arrays(
    st.sampled_from([np.float64, np.float32, np.uint8, np.uint16, np.uint32, np.uint64]),
    hnp.array_shapes(min_dims=2, max_dims=3, max_side=6),
)


@SETTINGS
@given(image=images)
def test_round_trip_is_bit_exact(tmp_path, image):
    path = tmp_path / "r.bbf"
    write_bbf(path, image)
    back = read_bbf(path)
    one_channel = image.ndim == 3 and image.shape[2] == 1
    assert back.dtype == image.dtype
    assert back.shape == (image.shape[:2] if one_channel else image.shape)
    assert back.tobytes() == image.tobytes()


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        (b"", "empty"),
        (b"PK\x03\x04", "not a BBF"),
        (b"bbf!\0\x08\x01", "truncated BBF header"),
        (header(8, 1, 0x12, 2, 2)[:4] + b"\x01" + header(8, 1, 0x12, 2, 2)[5:], "version"),
        (header(8, 1, 0x13, 2, 2), "flags"),
        (header(2, 1, 0x12, 2, 2), "value type"),
        (header(8, 0, 0x12, 2, 2), "value type"),
        (header(8, 1, 0x12, 2, 2) + bytes(31), "truncated BBF data"),
        (header(8, 1, 0x12, 2, 2) + bytes(33), "extra bytes"),
    ],
)
def test_bad_files(tmp_path, content, phrase):
    path = tmp_path / "bad.bbf"
    path.write_bytes(content)
    with pytest.raises(BbfError, match=phrase) as error:
        read_bbf(path)
    assert str(error.value).startswith(str(path))


def test_missing_file(tmp_path):
    with pytest.raises(BbfError, match="no such file"):
        read_bbf(tmp_path / "none.bbf")


@pytest.mark.parametrize(
    "image", [np.zeros(3), np.zeros((2, 2), np.int16), np.zeros((2, 2), np.float16)]
)
def test_write_rejects_what_bbf_cannot_hold(tmp_path, image):
    with pytest.raises(ValueError):
        write_bbf(tmp_path / "x.bbf", image)
    assert list(tmp_path.iterdir()) == []


SAMPLE = header(8, 2, 0x12, 3, 2) + np.arange(12, dtype="<f8").tobytes()


@SETTINGS
@given(
    where=st.lists(st.integers(0, len(SAMPLE) - 1), min_size=1, max_size=3),
    value=st.integers(0, 255),
    keep=st.integers(0, len(SAMPLE) - 1),
)
def test_random_corruption_and_truncation(tmp_path, where, value, keep):
    data = bytearray(SAMPLE)
    for position in where:
        data[position] = value
    path = tmp_path / "c.bbf"
    path.write_bytes(bytes(data))
    try:
        read_bbf(path)
    except BbfError:
        pass
    path.write_bytes(SAMPLE[:keep])
    with pytest.raises(BbfError):
        read_bbf(path)
