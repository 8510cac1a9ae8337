"""Input checks shared by the projections; each failure is a :class:`TranspecError`."""

from __future__ import annotations

import numpy as np

from transpec3d.errors import TranspecError


def check_shape(shape) -> tuple[int, int]:
    """Return ``(H, W)`` as ints, refusing anything but two positive sizes."""
    try:
        height, width = (int(size) for size in shape)
    except (TypeError, ValueError):
        raise TranspecError(f"image shape must be (height, width), got {shape!r}") from None
    if height < 1 or width < 1:
        raise TranspecError(f"image shape must be positive, got {height}x{width} (HxW)")
    return height, width


def check_points(positions, values) -> tuple[np.ndarray, np.ndarray]:
    """Return positions (N, 2) and values (N,) as contiguous float64, all finite."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    values = np.ascontiguousarray(values, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise TranspecError(f"positions must have shape (N, 2), got {positions.shape}")
    if values.shape != (positions.shape[0],):
        raise TranspecError(
            f"values must have shape ({positions.shape[0]},) like the positions, got {values.shape}"
        )
    for name, array in (("positions", positions), ("values", values)):
        # The common case, cheaply: a sum is finite when every term is (unless it
        # overflows, which the exact test below then clears). Details only on failure.
        with np.errstate(over="ignore", invalid="ignore"):
            total = array.sum()
        if np.isfinite(total):
            continue
        bad = ~np.isfinite(array)
        if bad.ndim == 2:
            bad = bad.any(axis=1)
        if bad.any():
            example = int(np.flatnonzero(bad)[0])
            raise TranspecError(
                f"{int(bad.sum())} point(s) have NaN or infinite {name} "
                f"(first: point {example}, {array[example]})"
            )
    return positions, values
