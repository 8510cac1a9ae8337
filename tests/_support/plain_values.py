"""Nested values reduced to dicts, lists and Python scalars, for exact comparison."""

import numpy as np


def plain(value):
    """`value` with tuples and arrays as lists, recursively (floats compare bit for bit)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    return value
