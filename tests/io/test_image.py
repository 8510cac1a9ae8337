import numpy as np
import pytest

from transpec3d.errors import InputError
from transpec3d.io.image import read_grey, read_image, to_grey8, write_image

from png_rows import png_scanlines


@pytest.mark.parametrize(
    "image",
    [
        np.arange(12, dtype=np.uint8).reshape(3, 4),
        np.arange(36, dtype=np.uint8).reshape(3, 4, 3),
        np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000,
        np.arange(48, dtype=np.uint16).reshape(3, 4, 4) * 1000,
        # noise beside runs, as the run-length PNG strategy sees in a rectified image
        np.pad(np.random.default_rng(0).integers(0, 256, (40, 50), np.uint8), 20),
        np.pad(np.random.default_rng(1).integers(0, 65536, (40, 50), np.uint16), 20),
    ],
)
def test_png_round_trip_keeps_depth_and_channels(tmp_path, image):
    path = tmp_path / "i.png"
    write_image(path, image)
    back = read_image(path)
    assert back.dtype == image.dtype
    np.testing.assert_array_equal(back, image)
    assert [p.name for p in tmp_path.iterdir()] == ["i.png"]


def test_8_bit_png_rows_use_the_chosen_filter(tmp_path):
    # the rows of a noisy image, where libpng's own choice would mix filters
    image = np.random.default_rng(2).integers(0, 256, (30, 40), np.uint8)
    write_image(tmp_path / "i.png", image)
    _, rows = png_scanlines(tmp_path / "i.png")
    assert set(rows[:, 0].tolist()) == {3}  # PNG's 'Average'
    np.testing.assert_array_equal(read_image(tmp_path / "i.png"), image)


def test_uncompressed_png_stores_the_rows_as_they_are(tmp_path):
    # a smooth ramp that compression would shrink to a few bytes
    image = np.tile(np.arange(200, dtype=np.uint8), (30, 1))
    write_image(tmp_path / "ramp.png", image)
    write_image(tmp_path / "stored.png", image, compress=False)
    compressed, _ = png_scanlines(tmp_path / "ramp.png")
    stored, rows = png_scanlines(tmp_path / "stored.png")
    assert compressed < image.size / 10 and stored >= rows.size
    assert set(rows[:, 0].tolist()) == {0}  # no row filter
    np.testing.assert_array_equal(rows[:, 1:], image)
    np.testing.assert_array_equal(read_image(tmp_path / "stored.png"), image)
    colour = np.random.default_rng(3).integers(0, 65536, (5, 6, 3), np.uint16)
    write_image(tmp_path / "colour.png", colour, compress=False)
    np.testing.assert_array_equal(read_image(tmp_path / "colour.png"), colour)


def test_colour_decoding_expands_grey(tmp_path):
    write_image(tmp_path / "g.png", np.full((2, 3), 7, np.uint8))
    colour = read_image(tmp_path / "g.png", unchanged=False)
    assert colour.shape == (2, 3, 3) and np.all(colour == 7)


def test_read_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_image(tmp_path / "none.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        read_image(tmp_path / "empty.png")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(InputError, match="junk.png: not an image"):
        read_image(tmp_path / "junk.png")


@pytest.mark.parametrize(
    ("image", "name"),
    [(np.zeros((2, 2), np.float32), "f.png"), (np.zeros((2, 2, 2), np.uint8), "c.png"),
     (np.zeros((2, 2), np.uint8), "x.unknownformat")],
)  # fmt: skip
def test_write_errors_leave_nothing(tmp_path, image, name):
    with pytest.raises(ValueError):
        write_image(tmp_path / name, image)
    assert list(tmp_path.iterdir()) == []


def test_grey_conversion_is_value_preserving_and_image_independent(tmp_path):
    bgr = np.zeros((5, 7, 3), np.uint8)
    bgr[..., 2] = 255
    assert to_grey8(bgr).shape == (5, 7) and to_grey8(bgr).dtype == np.uint8
    assert np.all(to_grey8(bgr) == 76)  # OpenCV's luma weight of red, 0.299
    dim = np.full((2, 2), 257 * 40, np.uint16)
    assert np.all(to_grey8(dim) == 40)  # 16-bit divided by 257, not stretched to the maximum
    assert to_grey8(np.full((2, 2), 65535, np.uint16)).max() == 255
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert to_grey8(grey) is grey
    write_image(tmp_path / "g.png", dim)
    np.testing.assert_array_equal(read_grey(tmp_path / "g.png"), to_grey8(dim))
