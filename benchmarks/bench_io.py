"""File-format speed on the sizes of the `transpec3d project` hot path.

Prints the median of several runs for: writing 1e6 PLY vertices (binary), reading a
0.37 Mpx binary raster cloud (x, y, z double, raster_x, raster_y int), and writing a
1680 x 1304 PFM.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from transpec3d.io.pfm import write_pfm
from transpec3d.io.ply import read_ply, write_ply

from _timing import median_seconds

RUNS = 7


def cloud(n_x: int, n_y: int) -> dict[str, np.ndarray]:
    raster_y, raster_x = np.divmod(np.arange(n_x * n_y), n_x)
    rng = np.random.default_rng(0)
    return {
        "x": raster_x * 2.4 + rng.normal(0, 0.1, raster_x.size),
        "y": raster_y * 2.4 + rng.normal(0, 0.1, raster_y.size),
        "z": rng.uniform(100, 300, raster_x.size),
        "raster_x": raster_x.astype(np.int32),
        "raster_y": raster_y.astype(np.int32),
    }


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        million = cloud(1000, 1000)
        big = folder / "million.ply"
        print(f"write_ply 1e6 vertices binary (x,y,z f8, raster i4): "
              f"{1000 * median_seconds(lambda: write_ply(big, million), RUNS):7.1f} ms median of {RUNS}")
        raster = cloud(696, 534)
        path = folder / "raster.ply"
        write_ply(path, raster)
        print(f"read_ply  0.37 Mpx binary cloud ({path.stat().st_size / 1e6:.1f} MB):        "
              f"{1000 * median_seconds(lambda: read_ply(path), RUNS):7.1f} ms median of {RUNS}")
        write_ply(path, raster, fmt="ascii")
        print(f"read_ply  0.37 Mpx ascii cloud ({path.stat().st_size / 1e6:.1f} MB):         "
              f"{1000 * median_seconds(lambda: read_ply(path), 3):7.1f} ms median of 3")
        image = np.random.default_rng(1).uniform(0, 300, (1304, 1680))
        pfm = folder / "out.pfm"
        print(f"write_pfm 1680 x 1304:                                      "
              f"{1000 * median_seconds(lambda: write_pfm(pfm, image), RUNS):7.1f} ms median of {RUNS}")


if __name__ == "__main__":
    main()
