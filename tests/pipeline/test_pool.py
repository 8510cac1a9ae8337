import operator
import os

import cv2
import numba

from transpec3d.pipeline._pool import run_tasks
from transpec3d.raster.tmrp import _thread_count


def test_pool_workers_multiply_matrices_on_one_blas_thread():
    # the pool runs a worker per core; OpenBLAS's own threads would only compete with them
    values = list(run_tasks(os.getenv, ["OPENBLAS_NUM_THREADS"] * 2, 2,
                            preload="transpec3d.pipeline.annotate"))
    assert values == ["1", "1"]


def test_pool_workers_share_the_cores_between_their_kernels():
    # numba's threads, TMRP's (which follow them) and OpenCV's, in two workers of the pool
    counts = list(run_tasks(operator.call, [numba.get_num_threads, _thread_count,
                                            cv2.getNumThreads], 2,
                            preload="transpec3d.pipeline.annotate"))
    assert counts == [max(1, numba.config.NUMBA_NUM_THREADS // 2)] * 3
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS  # not this process's
