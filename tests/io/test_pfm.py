import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from transpec3d.io.pfm import PfmError, read_pfm, write_pfm

SETTINGS = settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def test_hand_built_grey_file_rows_bottom_to_top(tmp_path):
    path = tmp_path / "g.pfm"
    path.write_bytes(b"Pf\n2 2\n-1.0\n" + struct.pack("<4f", 1, 2, 3, float("inf")))
    image = read_pfm(path)
    assert image.dtype == np.float32 and image.shape == (2, 2)
    np.testing.assert_array_equal(image, [[3, np.nan], [1, 2]])


def test_hand_built_big_endian_colour_file(tmp_path):
    path = tmp_path / "c.pfm"
    # any whitespace between the header fields; scale magnitude is ignored
    path.write_bytes(b"PF\n2 1 4.5\n" + struct.pack(">6f", 1, 2, 3, 4, 5, -np.inf))
    image = read_pfm(path)
    assert image.shape == (1, 2, 3) and image.dtype.isnative
    np.testing.assert_array_equal(image, [[[1, 2, 3], [4, 5, -np.inf]]])


@pytest.mark.parametrize("little_endian", [True, False])
def test_written_bytes(tmp_path, little_endian):
    path = tmp_path / "w.pfm"
    write_pfm(path, np.array([[1.0], [np.nan]]), little_endian=little_endian)
    order, scale = ("<", b"-1.0") if little_endian else (">", b"1.0")
    assert path.read_bytes() == b"Pf\n1 2\n" + scale + b"\n" + struct.pack(order + "2f", np.inf, 1)


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("shape, dtype", [((130, 7), np.float64), ((65, 3, 3), np.float32),
                                          ((64, 5), np.int16), ((1, 2), np.bool_)])
def test_written_bytes_of_images_of_several_blocks(tmp_path, little_endian, shape, dtype):
    rng = np.random.default_rng(5)
    image = (rng.normal(size=shape) * 100).astype(dtype)
    if image.dtype.kind == "f":
        image[rng.random(shape) < 0.2] = np.nan
    path = tmp_path / "b.pfm"
    write_pfm(path, image, little_endian=little_endian)
    order, scale = ("<", "-1.0") if little_endian else (">", "1.0")
    pixels = image[::-1].astype(order + "f4")
    pixels[np.isnan(pixels)] = np.inf
    magic = "PF" if image.ndim == 3 else "Pf"
    header = f"{magic}\n{shape[1]} {shape[0]}\n{scale}\n".encode()
    assert path.read_bytes() == header + pixels.tobytes()


images = st.one_of(
    hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, max_side=9)),
    hnp.arrays(np.float32, st.tuples(st.integers(1, 7), st.integers(1, 7), st.just(3))),
)


@SETTINGS
@given(image=images, little_endian=st.booleans())
def test_round_trip_is_lossless_with_nan_for_inf(tmp_path, image, little_endian):
    path = tmp_path / "r.pfm"
    write_pfm(path, image, little_endian=little_endian)
    back = read_pfm(path)
    expected = np.where(image == np.inf, np.nan, image)
    assert back.shape == image.shape and back.dtype == np.float32
    np.testing.assert_array_equal(back, expected)
    numbers = ~np.isnan(expected)
    assert np.array_equal(np.signbit(back[numbers]), np.signbit(expected[numbers]))


def test_float64_input_and_single_channel_third_axis(tmp_path):
    path = tmp_path / "d.pfm"
    write_pfm(path, np.full((3, 4, 1), 0.1))
    back = read_pfm(path)
    assert back.shape == (3, 4)
    assert np.all(back == np.float32(0.1))


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        (b"", "empty"),
        (b"P5\n2 2\n255\n", "not a PFM"),
        (b"Pf\n2\n-1\n", "bad PFM header"),
        (b"Pf\n2 2\n0.0\n" + bytes(16), "non-zero"),
        (b"Pf\n2 2\nnan\n" + bytes(16), "non-zero"),
        (b"Pf\n2 2\n-1\n" + bytes(15), "truncated"),
        (b"Pf\n2 2\n-1\n" + bytes(17), "extra bytes"),
        (b"PF\n2 2\n-1\n" + bytes(16), "truncated"),
    ],
)
def test_bad_files(tmp_path, content, phrase):
    path = tmp_path / "bad.pfm"
    path.write_bytes(content)
    with pytest.raises(PfmError, match=phrase) as error:
        read_pfm(path)
    assert str(error.value).startswith(str(path))


def test_missing_file(tmp_path):
    with pytest.raises(PfmError, match="no such file"):
        read_pfm(tmp_path / "none.pfm")


@pytest.mark.parametrize("shape", [(2,), (2, 2, 2), (2, 2, 4)])
def test_write_rejects_other_shapes(tmp_path, shape):
    with pytest.raises(ValueError, match="shape"):
        write_pfm(tmp_path / "x.pfm", np.zeros(shape))
    assert list(tmp_path.iterdir()) == []


SAMPLE = b"PF\n3 2\n-1.0\n" + np.arange(18, dtype="<f4").tobytes()


@SETTINGS
@given(
    where=st.lists(st.integers(0, len(SAMPLE) - 1), min_size=1, max_size=3),
    value=st.integers(0, 255),
    keep=st.integers(0, len(SAMPLE)),
)
def test_random_corruption_and_truncation(tmp_path, where, value, keep):
    data = bytearray(SAMPLE)
    for position in where:
        data[position] = value
    path = tmp_path / "c.pfm"
    path.write_bytes(bytes(data[:keep]))
    try:
        read_pfm(path)
    except PfmError:
        pass
    if keep < len(SAMPLE) and data[:12] == SAMPLE[:12]:  # header intact, data short
        with pytest.raises(PfmError):
            read_pfm(path)
