"""PNG compression by measurement: size and CPU time per zlib level, strategy and row filter
for each kind of data-set file, the setting each is written with, and what the paper's data
set costs with them.

Kinds: a rectified 1680 x 1304 8-bit camera image (``im0_00.png``), an 8-bit mask
(``mask0.png``), and the disparity as 16-bit grey + alpha (``disp0GT.png``) and 16-bit KITTI
(``disp0GT_kitti.png``), both through ``io.png16``'s own zlib encoder (always the 'Up' filter),
and as 16-bit KITTI through OpenCV (``write_image``'s 16-bit setting). They come from the
densest scene of the data set ``bench_annotate.py`` caches in ``bench_out/annotate_dataset``
when it exists, otherwise from a simulated random-dot scene (denser than any real one).

Settings: every level 0-9 with zlib's default strategy and libpng's choice of filter per row
(OpenCV's default), RLE and Huffman-only at level 1; the 8-bit images also at level 1 with the
RLE strategy and each of PNG's five row filters on every row, and at level 0 (no compression)
without a row filter.

The pick of each kind (marked) is the setting that costs least to write and store: its CPU
time plus its bytes at :data:`DISK_MB_S` (100 MB/s, a hard disk or a gigabit network share);
compression pays only for the time the bytes it saves would take to move. Each table also
prints the storage speed below which its smallest file would cost less than the pick
(break-even). Lossless at every setting: every file is decoded and compared with the pixels.
Masks are written with ``write_image``'s compressed 8-bit default, which the simulator's camera
images share: the masks' own pick (no row filter) would save 4 ms per mask but make those
images 40 % larger, so the default stays.
Times are CPU seconds (``time.process_time``, medians of RUNS): the machine is shared.

Usage: ``python benchmarks/bench_png.py``.
"""

from __future__ import annotations

import tempfile
import time
import zlib
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from transpec3d.dataset.layout import DISPARITY_PNG_SCALE
from transpec3d.io import png16
from transpec3d.io.image import (
    PNG_COMPRESSION,
    PNG_FILTER,
    PNG_STRATEGY,
    UNCOMPRESSED_PNG,
    png_parameters,
    read_image,
)
from transpec3d.io.pfm import read_pfm
from transpec3d.sim.randomdot import random_dot_scene

from _timing import median_seconds

RUNS = 5
#: Storage speed at which a file's bytes are charged (MB/s).
DISK_MB_S = 100.0
CACHED_SCENES = Path(__file__).resolve().parents[1] / "bench_out/annotate_dataset/scenes"
FILTERS = {"all": cv2.IMWRITE_PNG_ALL_FILTERS, "none": cv2.IMWRITE_PNG_FILTER_NONE,
           "sub": cv2.IMWRITE_PNG_FILTER_SUB, "up": cv2.IMWRITE_PNG_FILTER_UP,
           "avg": cv2.IMWRITE_PNG_FILTER_AVG, "paeth": cv2.IMWRITE_PNG_FILTER_PAETH}
OPENCV_STRATEGY = {"default": cv2.IMWRITE_PNG_STRATEGY_DEFAULT,
                   "rle": cv2.IMWRITE_PNG_STRATEGY_RLE,
                   "huffman": cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY}
ZLIB_STRATEGY = {"default": zlib.Z_DEFAULT_STRATEGY, "rle": zlib.Z_RLE,
                 "huffman": zlib.Z_HUFFMAN_ONLY}
#: (level, strategy, row filter); "all" is libpng's choice per row.
SETTINGS = ([(level, "default", "all") for level in range(10)]
            + [(1, "rle", "all"), (1, "huffman", "all")])
SETTINGS_8BIT = (SETTINGS + [(1, "rle", name) for name in FILTERS if name != "all"]
                 + [(0, "default", "none")])
#: Files of each kind in the paper's data set (148 scenes, 1 037 image sets): two rectified
#: images per image set; mask0, lrcheck0 and (most scenes) withheld0, disp0GT.png and
#: disp0GT_kitti.png per scene.
PAPER_FILES = {"im0_00.png": 2 * 1037, "mask0.png": 3 * 148, "disp0GT.png": 148,
               "disp0GT_kitti.png": 148}


def _name(table: dict, value) -> str:
    return next(name for name, constant in table.items() if constant == value)


def _named(level: int, strategy: int, row_filter: int) -> tuple:
    """An OpenCV setting (level and ``cv2`` constants) by the names of the tables."""
    return level, _name(OPENCV_STRATEGY, strategy), _name(FILTERS, row_filter)


def _written_with(dtype) -> tuple:
    """``write_image``'s default setting for images of `dtype`, by name."""
    dtype = np.dtype(dtype)
    return _named(PNG_COMPRESSION, PNG_STRATEGY[dtype], PNG_FILTER[dtype])


def data_set_images() -> tuple[str, dict[str, np.ndarray], np.ndarray]:
    """(source, 8/16-bit images by name, disparity (H, W) px, NaN invalid)."""
    scenes = sorted(CACHED_SCENES.glob("*/disp0GT.pfm")) if CACHED_SCENES.is_dir() else []
    if scenes:
        disparities = [read_pfm(path) for path in scenes]
        densest = int(np.argmax([np.isfinite(d).mean() for d in disparities]))
        folder, disparity = scenes[densest].parent, disparities[densest]
        rectified, source = read_image(folder / "im0_00.png"), str(folder)
    else:
        scene = random_dot_scene(1680, 1304, np.random.default_rng(0))
        disparity = scene["disp0"]
        rectified = np.clip(np.round(scene["left"]), 0, 255).astype(np.uint8)
        source = "a simulated random-dot scene"
    kitti = np.clip(np.round(np.nan_to_num(disparity) * 256), 0, 65535).astype(np.uint16)
    return source, {"im0_00.png": rectified,
                    "mask0.png": np.where(np.isfinite(disparity), 255, 0).astype(np.uint8),
                    "KITTI through OpenCV": kitti}, disparity


def table(name: str, encode, settings, now: tuple) -> tuple[tuple, dict]:
    """Print size and CPU time of ``encode(level, strategy, row_filter)`` (bytes) per setting,
    marking the pick and the setting written `now`; return (pick, {setting: (bytes, CPU s)})."""
    rows = {setting: (len(encode(*setting)),
                      median_seconds(lambda setting=setting: encode(*setting), RUNS,
                                     clock=time.process_time))
            for setting in settings}
    pick = min(rows, key=lambda setting: _cost(*rows[setting]))
    print(f"\n{name}: level, strategy, row filter, size (MB), CPU ms, cost ms "
          f"(CPU + size at {DISK_MB_S:.0f} MB/s; median of {RUNS})")
    for setting, (size, seconds) in rows.items():
        marks = (["<- pick"] if setting == pick else []) + (["now"] if setting == now else [])
        print(f"  {setting[0]}  {setting[1]:8s} {setting[2]:6s} {size / 1e6:7.3f}  "
              f"{1000 * seconds:7.1f}  {1000 * _cost(size, seconds):7.1f}  {' '.join(marks)}")
    smallest = min(rows, key=lambda setting: rows[setting][0])
    (pick_size, pick_s), (small_size, small_s) = rows[pick], rows[smallest]
    if smallest != pick and small_s > pick_s:
        print(f"  the smallest file {smallest} costs less only below "
              f"{(pick_size - small_size) / 1e6 / (small_s - pick_s):.2g} MB/s")
    return pick, rows


def _cost(size: int, seconds: float) -> float:
    return seconds + size / (DISK_MB_S * 1e6)


def _opencv_png(image: np.ndarray, level: int, strategy: str, row_filter: str) -> bytes:
    encoded = cv2.imencode(".png", image, png_parameters(
        image.dtype, level, OPENCV_STRATEGY[strategy], FILTERS[row_filter]))[1]
    return encoded.tobytes()


def _png16_with(write, path: Path, disparity: np.ndarray):
    """``encode(level, strategy, row_filter)``: the bytes `write` (a ``png16`` writer) writes
    with zlib at `level` and `strategy`."""
    def encode(level: int, strategy: str, row_filter: str) -> bytes:
        png16.ZLIB_LEVEL, png16.ZLIB_STRATEGY = level, ZLIB_STRATEGY[strategy]
        write(path, disparity)
        return path.read_bytes()
    return encode


def _check_lossless(settings, encode, pixels: np.ndarray | None = None) -> None:
    """Every setting's file decodes to `pixels` (default: the first setting's pixels)."""
    for setting in settings:
        decoded = cv2.imdecode(np.frombuffer(encode(*setting), np.uint8), cv2.IMREAD_UNCHANGED)
        pixels = decoded if pixels is None else pixels
        assert np.array_equal(decoded, pixels), f"{setting} changed the pixels"


def paper_totals(rows: dict, settings: dict) -> None:
    """Size and CPU of the paper's data set's PNG files at each kind's `settings`."""
    size = sum(count * rows[name][settings[name]][0] for name, count in PAPER_FILES.items())
    cpu = sum(count * rows[name][settings[name]][1] for name, count in PAPER_FILES.items())
    print(f"  {size / 1e9:5.2f} GB, {cpu:5.1f} CPU s: " + ", ".join(
        f"{name} {settings[name]}" for name in PAPER_FILES))


def main() -> None:
    source, images, disparity = data_set_images()
    chosen = png16.ZLIB_LEVEL, png16.ZLIB_STRATEGY
    png16_now = (chosen[0], _name(ZLIB_STRATEGY, chosen[1]), "up")
    print(f"images from {source}; written now: camera images {_named(*UNCOMPRESSED_PNG)}, "
          f"other 8-bit {_written_with(np.uint8)}, 16-bit "
          f"{_written_with(np.uint16)}, io.png16 {png16_now}")
    now = {"im0_00.png": _named(*UNCOMPRESSED_PNG), "mask0.png": _written_with(np.uint8),
           "KITTI through OpenCV": _written_with(np.uint16),
           "disp0GT.png": png16_now, "disp0GT_kitti.png": png16_now}
    picks, rows = {}, {}
    for name, image in images.items():
        encode = partial(_opencv_png, image)
        settings = SETTINGS_8BIT if image.dtype == np.uint8 else SETTINGS
        picks[name], rows[name] = table(f"cv2 {name}", encode, settings, now[name])
        _check_lossless(rows[name], encode, image)
    with tempfile.TemporaryDirectory() as folder:
        writers = {"disp0GT.png": lambda path, d: png16.write_png16(path, d, DISPARITY_PNG_SCALE),
                   "disp0GT_kitti.png": png16.write_kitti_png}
        for name, write in writers.items():
            encode = _png16_with(write, Path(folder) / name, disparity)
            settings = [(level, strategy, "up") for level, strategy, _ in SETTINGS]
            picks[name], rows[name] = table(f"png16 {name} (zlib)", encode, settings, now[name])
            _check_lossless(settings, encode)
    png16.ZLIB_LEVEL, png16.ZLIB_STRATEGY = chosen
    print("\nthe paper's data set's PNG files (" + ", ".join(
        f"{count} x {name}" for name, count in PAPER_FILES.items()) + "):")
    print(" as written now:", end="")
    paper_totals(rows, now)
    print(" at the picks:  ", end="")
    paper_totals(rows, picks)


if __name__ == "__main__":
    main()
