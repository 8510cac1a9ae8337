"""Sub-pixel refinement of checkerboard corners by the straight edges through them.

``cv2.findChessboardCornersSB`` finds every inner corner to about 0.03 px on a sharp,
noisy image. The two square edges through an inner corner are straight lines over a
good part of a square, and a pixel's grey level is linear in how much of it lies on the
light side of an edge. So along one pixel row (or column) that crosses an edge, the sum
of the normalised grey levels ``(I - dark) / (light - dark)`` is the length of the light
part, which places the edge's mean position in that row exactly, whatever the edge's
slope. The positions of many rows on either side of the corner are fitted with a line per
edge; the corner is where the two lines cross. On the virtual rig's boards this brings the
corners to about 0.012 px (against sensor2's true cameras), the principal points to about
a third of their error, and with them the ground truth's sideways shift.
"""

from __future__ import annotations

import numpy as np

__all__ = ["refine_corners"]

#: Rows closer than this to the corner (px, along the edge) are left out, and so are rows
#: whose segment would come within a pixel of the other edge.
_NEAR_PX = 3.0
#: Rows reach this share of the corner spacing from the corner (both edges stay straight
#: and no other corner's edge comes into the segment).
_REACH = 0.45
#: Half-length of the pixel segment summed across the edge (px).
_HALF_SEGMENT = 4
#: Fewest rows per edge for a line fit; with fewer the detector's corner is kept.
_MIN_ROWS = 4


def refine_corners(image: np.ndarray, corners: np.ndarray, inner_corners, *,
                   return_refined: bool = False):
    """Corners (cols·rows, 2) refined on the edges through them (px).

    Parameters
    ----------
    image : ndarray (H, W)
        Grey image the corners were found in.
    corners : ndarray (cols·rows, 2)
        Inner corners row by row, as ``cv2.findChessboardCornersSB`` reports them (x, y
        in px, pixel centres at whole numbers); the neighbours in the grid give each
        corner's edge directions and spacing.
    inner_corners : (cols, rows)
        Inner-corner counts.
    return_refined : bool, optional
        Also return which corners were refined.

    Returns
    -------
    ndarray (cols·rows, 2) float64
        The refined corners; a corner whose edges leave the image, or show no contrast,
        keeps its position.
    ndarray of bool (cols·rows,)
        Only with `return_refined`: True where the corner was refined.

    Examples
    --------
    The four inner corners of a box-filtered checkerboard (squares of 20 px, 10 × 10
    samples per pixel), found to the nearest pixel:

    >>> ys, xs = np.mgrid[0:60, 0:60].astype(float)
    >>> def board(x, y):
    ...     return np.where((np.floor((x - 20.3) / 20) + np.floor((y - 18.6) / 20)) % 2, 30, 220)
    >>> sub = np.linspace(-0.45, 0.45, 10)
    >>> image = sum(board(xs + a, ys + b) for a in sub for b in sub) / 100
    >>> true = np.array([[20.3, 18.6], [40.3, 18.6], [20.3, 38.6], [40.3, 38.6]])
    >>> refined = refine_corners(image, np.rint(true), (2, 2))
    >>> float(np.abs(refined - true).max()) < 0.01
    True
    """
    cols, rows = (int(v) for v in np.asarray(inner_corners).ravel())
    grid = np.asarray(corners, dtype=np.float64).reshape(rows, cols, 2)
    points = grid.reshape(-1, 2)
    along_rows = _grid_steps(grid, axis=1).reshape(-1, 2)
    along_cols = _grid_steps(grid, axis=0).reshape(-1, 2)
    usable = np.any(along_rows, axis=1) & np.any(along_cols, axis=1)
    # a corner without two steps is left as it is; a stand-in step keeps its arithmetic finite
    along_rows[~usable], along_cols[~usable] = (1.0, 0.0), (0.0, 1.0)
    reach = _REACH * np.minimum(np.linalg.norm(along_rows, axis=1),
                                np.linalg.norm(along_cols, axis=1))
    image = np.asarray(image)
    levels, contrast = _grey_levels(image, points, np.ceil(reach).astype(int))
    first, found_first = _edge_lines(image, points, along_rows, along_cols, reach, levels)
    second, found_second = _edge_lines(image, points, along_cols, along_rows, reach, levels)
    crossing, crossed = _intersections(first, second)
    done = (usable & contrast & found_first & found_second & crossed
            & (np.linalg.norm(crossing - points, axis=1) < 1.0))
    refined = np.where(done[:, None], crossing, points)
    return (refined, done) if return_refined else refined


def _grid_steps(grid: np.ndarray, axis: int) -> np.ndarray:
    """Step to the next corner along `axis` (central differences; zero for one corner)."""
    if grid.shape[axis] < 2:
        return np.zeros_like(grid)
    return np.gradient(grid, axis=axis)


def _grey_levels(image: np.ndarray, points: np.ndarray, halves: np.ndarray):
    """Dark and light grey levels (N, 2) around each corner: the medians of its window's
    pixels below and above the window's middle grey (the few edge pixels barely move a
    median); and whether the window shows contrast (N,) (where not, the levels are
    meaningless).

    The window of a corner reaches `halves` px from its nearest pixel, cut at the image
    border.
    """
    height, width = image.shape
    centres = np.rint(points).astype(int)
    offsets = np.arange(-halves.max(), halves.max() + 1)
    near = np.abs(offsets)[None, :] <= halves[:, None]
    xs, ys = centres[:, :1] + offsets, centres[:, 1:] + offsets
    in_x, in_y = near & (xs >= 0) & (xs < width), near & (ys >= 0) & (ys < height)
    window = (in_y[:, :, None] & in_x[:, None, :]).reshape(len(points), -1)
    values = image[np.clip(ys, 0, height - 1)[:, :, None],
                   np.clip(xs, 0, width - 1)[:, None, :]].reshape(len(points), -1)
    # one sort per window, pixels outside it last: the dark pixels are then the first
    # `dark` of a row, the light ones the next `light`
    ordered = np.sort(np.where(window, values.astype(np.float64), np.inf), axis=1)
    count = window.sum(axis=1)
    rows = np.arange(len(points))
    lowest, highest = ordered[:, 0], ordered[rows, np.maximum(count - 1, 0)]
    contrast = (count > 0) & (highest > lowest)
    with np.errstate(invalid="ignore"):
        middle = ((lowest + highest) / 2.0)[:, None]
    dark = np.sum(window & (values < middle), axis=1)
    light = np.sum(window & (values >= middle), axis=1)
    levels = np.column_stack([_middle_of(ordered, 0, dark), _middle_of(ordered, dark, light)])
    return levels, contrast


def _middle_of(ordered: np.ndarray, first: np.ndarray | int, count: np.ndarray) -> np.ndarray:
    """Median (N,) of each row's `count` values from column `first` of the sorted rows, as
    ``np.median`` takes it (the mean of the two middle ones of an even count); NaN for a
    row without any."""
    rows = np.arange(len(ordered))
    low = first + np.maximum(count - 1, 0) // 2
    high = first + count // 2
    high = np.minimum(high, ordered.shape[1] - 1)  # a full row of dark pixels has no light
    with np.errstate(invalid="ignore"):
        return np.where(count > 0, (ordered[rows, low] + ordered[rows, high]) / 2.0, np.nan)


def _edge_lines(image: np.ndarray, points: np.ndarray, steps: np.ndarray, others: np.ndarray,
                reach: np.ndarray, levels: np.ndarray):
    """The edge through each corner along its step (the other edge along `others`) as
    ``(a, alpha, beta)`` arrays (N,): coordinate ``a`` (0 for x, 1 for y) is ``alpha +
    beta`` times the other one; and whether the edge had enough rows (N,).

    Each row (or column) ``scan`` across the edge sums the normalised grey levels of a
    segment of ``2 * _HALF_SEGMENT`` pixels; rows near the corner, where the segment would
    come near the other edge, or that leave the image are left out.
    """
    height, width = image.shape
    index = np.arange(len(points))
    direction = steps / np.linalg.norm(steps, axis=1)[:, None]
    a = np.where(np.abs(direction[:, 1]) >= np.abs(direction[:, 0]), 0, 1)  # sum along a
    b = 1 - a
    corner_a, corner_b = points[index, a], points[index, b]
    slope = direction[index, a] / direction[index, b]
    span = reach * np.abs(direction[index, b])
    first, last = np.ceil(corner_b - span), np.floor(corner_b + span)
    scans = first[:, None] + np.arange(max(int((last - first).max()) + 1, 0))[None, :]
    rows = ((scans <= last[:, None])
            & (np.abs(scans - corner_b[:, None]) >= (_NEAR_PX * np.abs(direction[index, b]))
               [:, None]))
    centres = corner_a[:, None] + (scans - corner_b[:, None]) * slope[:, None]
    other_a, other_b = others[index, a], others[index, b]
    crosses = other_b != 0
    other_slope = other_a / np.where(crosses, other_b, 1.0)
    other_centres = corner_a[:, None] + (scans - corner_b[:, None]) * other_slope[:, None]
    rows &= ~crosses[:, None] | (np.abs(centres - other_centres) > _HALF_SEGMENT + 1.0)
    offsets = np.arange(-_HALF_SEGMENT + 1, _HALF_SEGMENT + 1)
    across = np.floor(centres).astype(int)[:, :, None] + offsets
    along = scans.astype(int)
    size_a = np.where(a == 0, width, height)[:, None, None]
    size_b = np.where(a == 0, height, width)[:, None]
    rows &= ((across >= 0).all(2) & (across < size_a).all(2) & (along >= 0) & (along < size_b))
    found = rows.sum(axis=1) >= _MIN_ROWS
    by_x = (a == 0)[:, None, None]
    xs = np.where(by_x, across, along[:, :, None])
    ys = np.where(by_x, along[:, :, None], across)
    values = image[np.clip(ys, 0, height - 1), np.clip(xs, 0, width - 1)].astype(np.float64)
    dark, light = levels[:, 0, None], levels[:, 1, None]
    # the side of the segment's first pixel decides which level it starts from
    starts_light = values[:, :, 0] > values[:, :, -1]
    low = np.where(starts_light, light, dark)[:, :, None]
    high = np.where(starts_light, dark, light)[:, :, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        positions = across[:, :, -1] + 0.5 - ((values - low) / (high - low)).sum(axis=2)
    alpha, beta = _line_fits(scans, positions, rows & found[:, None])
    return (a, alpha, beta), found


def _line_fits(x: np.ndarray, y: np.ndarray, used: np.ndarray):
    """Least-squares lines ``y = alpha + beta x`` through each row's used points (N, S);
    alpha and beta (N,), NaN for rows with fewer than two distinct x."""
    count = used.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_mean = np.where(used, x, 0.0).sum(axis=1) / count
        y_mean = np.where(used, y, 0.0).sum(axis=1) / count
        dx = np.where(used, x - x_mean[:, None], 0.0)
        dy = np.where(used, y - y_mean[:, None], 0.0)
        beta = (dx * dy).sum(axis=1) / (dx * dx).sum(axis=1)
    return y_mean - beta * x_mean, beta


def _intersections(first, second):
    """Where the edge lines of :func:`_edge_lines` cross (N, 2), and whether they do (N,)
    (not parallel)."""
    matrix = np.zeros((len(first[0]), 2, 2))
    rhs = np.zeros((len(first[0]), 2))
    index = np.arange(len(first[0]))
    for row, (a, alpha, beta) in enumerate((first, second)):
        matrix[index, row, a], matrix[index, row, 1 - a] = 1.0, -beta
        rhs[:, row] = alpha
    determinant = matrix[:, 0, 0] * matrix[:, 1, 1] - matrix[:, 0, 1] * matrix[:, 1, 0]
    crossed = np.abs(determinant) >= 1e-9  # False for NaN too
    matrix[~crossed], rhs[~crossed] = np.eye(2), 0.0
    return np.linalg.solve(matrix, rhs[:, :, None])[:, :, 0], crossed
