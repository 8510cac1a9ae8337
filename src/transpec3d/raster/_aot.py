"""The TMRP kernels compiled ahead of time, so that a projection need not start numba's JIT.

numba's JIT costs about 0.6 s of start-up in every new process (its import, then the
target context it builds on the first call, even of a cached kernel), more than a
whole ``transpec3d project`` run should take. ``python -m transpec3d.raster._aot`` (run by
``make``) compiles the kernels of :mod:`._tmrp_kernel` with ``numba.pycc`` into the
extension module ``transpec3d.raster._tmrp_aot``, for this machine's CPU and releasing
the GIL like the JIT kernels. :func:`tmrp_kernels` returns that module when it was built
from the current kernel sources, and :mod:`._tmrp_kernel` (JIT) otherwise: the results
are the same either way.
"""

from __future__ import annotations

import functools
import importlib
import zlib
from pathlib import Path

COMPILED_MODULE = "_tmrp_aot"
# Exported kernels and their signatures (every array C-contiguous, as the callers pass).
EXPORTS = {
    "raster_bounds": "UniTuple(i8, 4)(i4[:, ::1])",
    "place_on_raster": (
        "UniTuple(i8, 2)(i4[:, ::1], i8, i8, i8, i8, f8[:, ::1], i4[:, ::1], f8[::1],"
        " f8[::1])"
    ),
    "cut_edges": "void(i4[:, ::1], f8[:, ::1], f8[::1], f8, i8, i8, b1[:, :, ::1])",
    "project_bands": (
        "UniTuple(i8, 2)(i4[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], u1[:, ::1], i8,"
        " i8, i8, i8, f8[:, ::1], i4[::1], i2[:, ::1], i4[::1], i4[::1], f8[::1], f8[::1],"
        " i2[:, ::1], i4[::1], f8[:, ::1], f8[:, ::1], i4[:, ::1], f8[:, ::1], i8,"
        " f8[:, ::1])"
    ),
}
_KERNEL_SOURCES = ("_tmrp_kernel.py", "_average_kernel.py", "_pixel_state.py")


def source_digest():
    """Fingerprint of the kernel sources and signatures (a CRC-32; zlib, unlike hashlib,
    adds nothing to a process's start-up)."""
    digest = 0
    folder = Path(__file__).parent
    for name in _KERNEL_SOURCES:
        digest = zlib.crc32((folder / name).read_bytes(), digest)
    return zlib.crc32(repr(sorted(EXPORTS.items())).encode(), digest)


@functools.cache
def tmrp_kernels():
    """The module whose ``raster_bounds``, ``place_on_raster``, ``cut_edges`` and
    ``project_bands`` to use.

    Returns
    -------
    module
        ``transpec3d.raster._tmrp_aot`` if it is built and matches :func:`source_digest`,
        else ``transpec3d.raster._tmrp_kernel``.
    """
    try:
        compiled = importlib.import_module(f"{__package__}.{COMPILED_MODULE}")
    except ImportError:
        compiled = None
    if compiled is not None and compiled.source_digest() == source_digest():
        return compiled
    return importlib.import_module(f"{__package__}._tmrp_kernel")


def build(output_dir=None):
    """Compile the kernels into ``_tmrp_aot`` beside this module (or in `output_dir`).

    Needs a C compiler and the Python headers (numba.pycc links the module with them).

    Returns
    -------
    pathlib.Path
        The extension module written.
    """
    import os
    import shutil
    import tempfile
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        import numba.pycc.compiler
        from numba.pycc import CC

    from transpec3d.raster import _tmrp_kernel

    folder = Path(output_dir or Path(__file__).parent)
    compiler = CC(COMPILED_MODULE)
    # Built in a temporary folder beside the target, then renamed into place: a module
    # half written by an interrupted build is never imported.
    compiler.output_dir = tempfile.mkdtemp(prefix=".tmrp_aot-", dir=folder)
    compiler.target_cpu = "host"  # built where it runs, by `make`
    compiler.verbose = False
    for name, signature in EXPORTS.items():
        compiler.export(name, signature)(getattr(_tmrp_kernel, name).py_func)
    digest = source_digest()
    compiler.export("source_digest", "i8()")(lambda: digest)

    # pycc has no option for it, but its exported wrappers release the GIL when their
    # compile flags say so, as the JIT kernels' `nogil=True` does: the bands run in threads.
    class _ReleaseGilFlags(numba.pycc.compiler.Flags):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    plain_flags = numba.pycc.compiler.Flags
    numba.pycc.compiler.Flags = _ReleaseGilFlags
    try:
        compiler.compile()
        target = folder / compiler.output_file
        os.replace(Path(compiler.output_dir) / compiler.output_file, target)
    finally:
        numba.pycc.compiler.Flags = plain_flags
        shutil.rmtree(compiler.output_dir, ignore_errors=True)
    return target


def _main():
    import sys
    import time

    start = time.perf_counter()
    try:
        path = build()
    except Exception as error:  # noqa: BLE001 - any failure leaves the JIT kernels in use
        print(f"transpec3d: could not compile the TMRP kernels ahead of time ({error}); "
              "the JIT kernels will be used (same results, slower start)", file=sys.stderr)
        return
    print(f"transpec3d: compiled the TMRP kernels into {path.name} "
          f"in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    _main()
