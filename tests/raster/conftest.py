"""The ``tmrp_kernels`` fixture: run a TMRP test with each kernel build in turn.

``compiled`` is the ahead-of-time module ``make`` builds (skipped, with the reason, when it
is missing or stale); ``jit`` is numba's JIT compilation of the same source.
"""

import importlib

import pytest

from transpec3d.raster import _aot


@pytest.fixture(params=["compiled", "jit"])
def tmrp_kernels(request, monkeypatch):
    if request.param == "compiled":
        kernels = _aot.tmrp_kernels()
        if kernels.__name__.rpartition(".")[2] != _aot.COMPILED_MODULE:
            pytest.skip("the ahead-of-time TMRP kernels are not built or are stale: run "
                        "`make test` (or python -m transpec3d.raster._aot)")
    else:
        kernels = importlib.import_module("transpec3d.raster._tmrp_kernel")
    monkeypatch.setattr("transpec3d.raster.tmrp.tmrp_kernels", lambda: kernels)
    return kernels
