import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from PIL import Image

from transpec3d.io import png16
from transpec3d.io.bbf import read_bbf
from transpec3d.io.png16 import (
    SCALE_KEY,
    PngError,
    read_kitti_png,
    read_png16,
    write_kitti_png,
    write_png16,
)

SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def test_conformance_png_from_ply2image_matches_its_bbf(tmrp_dir):
    reference = read_bbf(tmrp_dir / "tmrp_max.bbf")
    with pytest.raises(PngError, match="no transpec3d:scale text chunk"):
        read_png16(tmrp_dir / "tmrp_max_x64.png")
    values, scale = read_png16(tmrp_dir / "tmrp_max_x64.png", scale=64)  # Adam7 interlaced
    assert scale == 64.0
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    assert np.nanmax(np.abs(values - reference)) <= 0.5 / 64 + 1e-12  # half the fixed-point step


@pytest.mark.parametrize("interlace", [False, True])
def test_writer_reproduces_ply2image_pixels(tmp_path, tmrp_dir, interlace):
    reference = read_bbf(tmrp_dir / "tmrp_max.bbf")
    write_png16(tmp_path / "ours.png", reference, 64, interlace=interlace)
    ours = cv2.imread(str(tmp_path / "ours.png"), cv2.IMREAD_UNCHANGED)
    theirs = cv2.imread(str(tmrp_dir / "tmrp_max_x64.png"), cv2.IMREAD_UNCHANGED)
    assert ours.dtype == np.uint16 and ours.shape == (120, 150, 4)
    np.testing.assert_array_equal(ours, theirs)


def test_other_readers_see_sixteen_bits_alpha_and_the_scale_chunk(tmp_path):
    values = np.array([[0.0, 1.0, np.nan], [2.5, 1000.0, 3.25]])
    path = tmp_path / "v.png"
    write_png16(path, values, 4.0)
    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(pixels[:, :, 0], [[0, 4, 0], [10, 4000, 13]])
    np.testing.assert_array_equal(pixels[:, :, 3], [[65535, 65535, 0], [65535, 65535, 65535]])
    with Image.open(path) as image:
        assert image.size == (3, 2) and image.text == {SCALE_KEY: "4.0"}


def test_round_half_up_and_clamping(tmp_path):
    values = np.array([[0.5, 1.5, 2.5, -3.0, 1e9, 0.49999]])
    path = tmp_path / "r.png"
    write_png16(path, values, 1.0)
    grey = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[:, :, 0]
    np.testing.assert_array_equal(grey, [[1, 2, 3, 0, 65535, 0]])


@SETTINGS
@given(
    values=hnp.arrays(
        np.float64, hnp.array_shapes(min_dims=2, max_dims=2, max_side=12),
        elements=st.one_of(st.floats(0, 1000), st.just(np.nan)),
    ),
    scale=st.sampled_from([1.0, 16.0, 64.0, 65.535]),
    interlace=st.booleans(),
)  # fmt: skip
def test_round_trip_within_the_fixed_point_step(tmp_path, values, scale, interlace):
    path = tmp_path / "p.png"
    write_png16(path, values, scale, interlace=interlace)
    back, read_scale = read_png16(path)
    assert read_scale == scale
    np.testing.assert_array_equal(np.isnan(back), np.isnan(values))
    valid = ~np.isnan(values)
    assert np.all(np.abs(back[valid] - values[valid]) <= 0.5 / scale + 1e-9)


def test_scale_chunk_takes_precedence_and_bad_scales_fail(tmp_path):
    path = tmp_path / "p.png"
    write_png16(path, np.ones((2, 2)), 8.0)
    assert read_png16(path, scale=100.0)[1] == 8.0
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="positive"):
            write_png16(tmp_path / "x.png", np.ones((2, 2)), bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png"]


def test_kitti_round_trip(tmp_path):
    disparity = np.array([[0.0, 1 / 256, 12.3456], [np.nan, 255.99, 300.0]])
    path = tmp_path / "k.png"
    write_kitti_png(path, disparity)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw.ndim == 2
    np.testing.assert_array_equal(raw, [[0, 1, 3160], [0, 65533, 65535]])  # 300 px clamps
    back = read_kitti_png(path)
    assert np.isnan(back).tolist() == [[True, False, False], [True, False, False]]
    np.testing.assert_allclose(back[0, 1:], [1 / 256, 3160 / 256])


def test_layouts_are_not_confused(tmp_path):
    write_kitti_png(tmp_path / "k.png", np.ones((2, 2)))
    write_png16(tmp_path / "g.png", np.ones((2, 2)), 1.0)
    with pytest.raises(PngError, match="read_kitti_png"):
        read_png16(tmp_path / "k.png", 1.0)
    with pytest.raises(PngError, match="expected a 16-bit grey PNG"):
        read_kitti_png(tmp_path / "g.png")
    cv2.imwrite(str(tmp_path / "eight.png"), np.zeros((2, 2), np.uint8))
    with pytest.raises(PngError, match="bit depth 8"):
        read_png16(tmp_path / "eight.png", 1.0)


# A small interlaced grey + alpha file with a scale chunk, straight from the encoder.
SAMPLE = png16._encode_png(
    np.arange(24, dtype=np.uint16).reshape(3, 4, 2), {SCALE_KEY: "2.0"}, interlace=True
)


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        (b"", "empty"),
        (b"GIF89a", "not a PNG"),
        (SAMPLE[:-5], "truncated"),
        (SAMPLE[:40], "truncated"),
    ],
)
def test_bad_files(tmp_path, content, phrase):
    path = tmp_path / "bad.png"
    path.write_bytes(content)
    with pytest.raises(PngError, match=phrase) as error:
        read_png16(path)
    assert str(error.value).startswith(str(path))
    with pytest.raises(PngError, match="no such file"):
        read_png16(tmp_path / "none.png")


@SETTINGS
@given(
    position=st.integers(0, len(SAMPLE) - 1),
    flip=st.integers(1, 255),
    keep=st.integers(0, len(SAMPLE) - 1),
)
def test_any_damage_or_truncation_raises_png_error(tmp_path, position, flip, keep):
    data = bytearray(SAMPLE)
    data[position] ^= flip  # every byte is covered by the signature or a CRC
    path = tmp_path / "d.png"
    path.write_bytes(bytes(data))
    with pytest.raises(PngError):
        read_png16(path)
    path.write_bytes(SAMPLE[:keep])
    with pytest.raises(PngError):
        read_png16(path)
