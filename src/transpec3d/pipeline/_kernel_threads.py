"""How many threads a worker's kernels use: numba's parallel loops and OpenCV's.

Shared by the local pool (:mod:`transpec3d.pipeline._pool`, a worker's share of the cores) and
the Dask backend (:mod:`transpec3d.pipeline._dask`, one thread per task).
"""

from __future__ import annotations


def set_kernel_threads(threads: int) -> None:
    """Run the calling thread's kernels on `threads` threads: numba's parallel loops (which
    TMRP's thread count follows) and OpenCV's (for the whole process).

    Examples
    --------
    >>> import cv2, numba
    >>> before = numba.get_num_threads(), cv2.getNumThreads()
    >>> set_kernel_threads(1)
    >>> numba.get_num_threads(), cv2.getNumThreads()
    (1, 1)
    >>> numba.set_num_threads(before[0]); cv2.setNumThreads(before[1])
    """
    import cv2
    import numba

    numba.set_num_threads(threads)
    cv2.setNumThreads(threads)
