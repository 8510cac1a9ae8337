"""The checks of sensor1's raster cloud for :mod:`transpec3d.capture.check`: PLY properties
and types, NaN points, raster indices duplicated, out of range or not a pinhole view."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from transpec3d.capture._findings import ERROR, Findings
from transpec3d.io.ply import read_ply

#: A raster whose pinhole fit leaves a median residual above this is not a pinhole view (px).
PINHOLE_ERROR_PX = 1.0
#: Points the pinhole fit uses at most (a random subset of a larger cloud).
PINHOLE_FIT_POINTS = 20000


def check_sensor1(findings: Findings, path: Path, rig) -> None:
    """sensor1.ply: properties and types, NaN points, raster indices."""
    if not path.is_file():
        findings.add(ERROR, path, None, "missing", "save sensor1's raster cloud here "
                     "(x y z in mm, gt frame; raster_x raster_y integers)")
        return
    columns = findings.attempt(read_ply, path, hint="a PLY file with a vertex element")
    if columns is None:
        return
    wanted = {"x": "f", "y": "f", "z": "f", "raster_x": "iu", "raster_y": "iu"}
    missing = [name for name in wanted if name not in columns]
    for name in missing:
        findings.add(ERROR, path, name, "property missing (the file has "
                     f"{', '.join(columns) or 'none'})",
                     "transpec3d import-cloud writes a raster PLY from an organised cloud")
    if missing:
        return
    for name, kinds in wanted.items():
        if columns[name].dtype.kind not in kinds:
            findings.add(ERROR, path, name, f"is {columns[name].dtype}",
                         "write float32 or float64 (mm)" if kinds == "f" else
                         "write an integer type (int32): raster indices are whole cells")
    # column by column, never as rows of three: a tenth of the time
    finite = np.logical_and.reduce([np.isfinite(columns[k]) for k in ("x", "y", "z")])
    if not finite.all():
        findings.add(ERROR, path, None, f"{np.count_nonzero(~finite)} points are NaN or inf",
                     "leave out the vertices of cells without a measurement")
        columns = {name: values[finite] for name, values in columns.items()}
    _check_raster(findings, path, columns, rig)


def _check_raster(findings: Findings, path: Path, columns: dict, rig) -> None:
    rx, ry = (columns[name].astype(np.int64, copy=False) for name in ("raster_x", "raster_y"))
    if len(rx) == 0:
        findings.add(ERROR, path, None, "holds no points", "rescan the scene")
        return
    if min(rx.min(), ry.min()) < 0:
        findings.add(ERROR, path, "raster_x/raster_y",
                     f"{np.count_nonzero((rx < 0) | (ry < 0))} raster indices are "
                     "negative", "indices count the raster's columns and rows from 0")
    sensor1 = None if rig is None else rig.sensor1
    if sensor1 is not None:
        width, height = sensor1.raster_size
        outside = (rx >= width) | (ry >= height)
        if outside.any():
            findings.add(ERROR, path, "raster_x/raster_y",
                         f"{np.count_nonzero(outside)} raster indices beyond the rig's "
                         f"sensor1 raster {width}x{height}", "check raster_x against raster_y")
    points_shared, cells, example = _shared_cells(rx, ry)
    if cells:
        findings.add(ERROR, path, "raster_x/raster_y",
                     f"{points_shared} points share {cells} raster cells (e.g. {example})",
                     "one point per raster cell: the cell sensor1 measured it in")
    if len(rx) >= 6:
        sample = _fit_sample(len(rx))  # only the points of the fit are gathered into rows
        residual = pinhole_residuals(np.column_stack([columns[k][sample] for k in "xyz"]),
                                     np.column_stack([rx[sample], ry[sample]]))
        median = float(np.median(residual))
        if median > PINHOLE_ERROR_PX:
            findings.add(ERROR, path, "raster_x/raster_y",
                         f"not a pinhole view of the points: a fitted projection misses the "
                         f"raster indices by {median:.2f} px (median)",
                         "raster_x, raster_y must be sensor1's pixel of each point")


def _shared_cells(rx: np.ndarray, ry: np.ndarray):
    """Raster cells of the indices `rx`, `ry` (N,) int64 that hold more than one point.

    Returns
    -------
    points, cells : int
        How many points share how many cells.
    example : list of int or None
        One such cell ``[x, y]``.
    """
    low = np.array([rx.min(), ry.min()], dtype=np.int64)
    span = np.int64(rx.max()) - low[0] + 1
    keys = (ry - low[1]) * span + (rx - low[0])
    if (np.int64(ry.max()) - low[1] + 1) * span <= 4 * len(rx) + (1 << 22):
        counts = np.bincount(keys)  # a dense raster: counting beats sorting tenfold
        cells = np.flatnonzero(counts > 1)
        shared = counts[cells]
    else:
        keys, counts = np.unique(keys, return_counts=True)
        cells, shared = keys[counts > 1], counts[counts > 1]
    if len(cells) == 0:
        return 0, 0, None
    example = [int(cells[0] % span + low[0]), int(cells[0] // span + low[1])]
    return int(shared.sum()), len(cells), example


def pinhole_residuals(points: np.ndarray, index: np.ndarray, *,
                      max_points: int = PINHOLE_FIT_POINTS, seed: int = 0) -> np.ndarray:
    """How far a fitted pinhole camera in sensor1's frame puts each point from its raster cell.

    sensor1's frame gt is its (rectified left) camera's (docs/design.md §3), so a raster
    cloud satisfies ``(rx, ry) = A · (x / z, y / z, 1)`` for a camera matrix's top two rows
    ``A`` (focal lengths, skew, principal point); ``A`` is fitted by least squares, which no
    shape of the scene (a plane facing the sensor included) makes degenerate.

    Parameters
    ----------
    points : ndarray (N, 3)
        Finite points (mm, frame gt).
    index : ndarray (N, 2)
        Their raster indices (px).
    max_points : int
        Fit on at most this many points (a random subset).
    seed : int

    Returns
    -------
    ndarray (M,)
        Image distance (px) of each point of the fit, ``M = min(N, max_points)``; inf for a
        point at z <= 0.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> points = rng.uniform([-50, -50, 300], [50, 50, 400], (200, 3))
    >>> index = 500 * points[:, :2] / points[:, 2:] + [320, 240]
    >>> float(pinhole_residuals(points, index).max()) < 1e-9
    True
    >>> float(np.median(pinhole_residuals(points, rng.permutation(index)))) > 10
    True
    """
    keep = _fit_sample(len(points), max_points, seed)
    points, index = points[keep], index[keep]
    points, index = np.asarray(points, float), np.asarray(index, float)
    in_front = points[:, 2] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        rays = np.column_stack([points[:, :2] / points[:, 2:], np.ones(len(points))])
    A = np.linalg.lstsq(rays[in_front], index[in_front], rcond=None)[0]
    distance = np.linalg.norm(rays @ A - index, axis=1)
    return np.where(in_front & np.isfinite(distance), distance, np.inf)


def _fit_sample(count: int, max_points: int = PINHOLE_FIT_POINTS, seed: int = 0):
    """The points of :func:`pinhole_residuals`' fit among `count`: all (a slice), or
    `max_points` random ones in file order (gathered twice as fast as in random order)."""
    if count <= max_points:
        return slice(None)
    return np.sort(np.random.default_rng(seed).choice(count, max_points, replace=False))
