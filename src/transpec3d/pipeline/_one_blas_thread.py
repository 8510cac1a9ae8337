"""One OpenBLAS thread in each worker of the local pool (:mod:`transpec3d.pipeline._pool`)
and of a ``dask-local`` cluster, and in the command line's own process (every command).

The pool's fork server imports this module first, before NumPy loads OpenBLAS (which reads
``OPENBLAS_NUM_THREADS`` once, when it loads), so every worker forked from it multiplies its
matrices on its own thread. The pool already runs one worker per core: BLAS threads on top of
them only wait for each other. On this project's loaded 2-core machine, moving 486 k points
((N, 3) @ (3, 3)) took 143 ms of CPU with two threads, 18 ms with one, and annotate spent
10 % less CPU in all. A value set in the environment is kept.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
