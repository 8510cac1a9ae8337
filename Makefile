# Two commands on a fresh machine: `make demo` and `make test` (see README).
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# The TMRP kernels compiled ahead of time (see src/transpec3d/raster/_aot.py).
KERNELS := $(VENV)/.kernels
KERNEL_SOURCES := $(addprefix src/transpec3d/raster/,_tmrp_kernel.py _average_kernel.py \
                    _pixel_state.py _aot.py)
DEMO_OUT ?= demo_out

.PHONY: demo test bench clean

# uv resolves and downloads in parallel: the install takes about 25 s instead of pip's 3 min.
# --compile-bytecode: uv, unlike pip, writes no bytecode, and under PYTHONDONTWRITEBYTECODE no
# import does either; without it every process (each test worker, pool worker, subprocess)
# would compile numpy, scipy, numba, ... anew: 5 CPU-seconds each, 22 once here.
UV_VERSION := 0.13.15

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check "uv==$(UV_VERSION)"
	$(VENV)/bin/uv pip install --quiet --compile-bytecode --python $(PY) -e ".[dev]"
	touch $(STAMP)

# numba's cache is filled here, beside the AOT build (the two jobs of the one line share the
# cores), instead of by each test worker, pool worker and subprocess that would compile the
# same kernels at the same time on a fresh clone: the simulator's (30 CPU-seconds, by a
# one-scene capture at a tenth of the size), and TMRP's JIT build (the tests run it beside
# the compiled one) and the occluder test's (23 CPU-seconds, annotate.compile_kernels, run
# before the AOT module exists).
WARM_UP := $(VENV)/.warm-up-capture

$(KERNELS): $(STAMP) $(KERNEL_SOURCES)
	rm -rf $(WARM_UP)
	$(VENV)/bin/transpec3d simulate $(WARM_UP) --scenes 1 --lightings 1 --scale 0.1 -q & \
	  $(PY) -c "from transpec3d.pipeline.annotate import compile_kernels; compile_kernels()" \
	  && $(PY) -m transpec3d.raster._aot; built=$$?; wait $$! && exit $$built
	rm -rf $(WARM_UP)
	@# Bytecode written once, so that no command recompiles the package on every run
	@# (PYTHONDONTWRITEBYTECODE stops Python from caching it by itself).
	$(PY) -m compileall -q src/transpec3d
	touch $(KERNELS)

demo: $(KERNELS)
	$(VENV)/bin/transpec3d demo --out $(DEMO_OUT)

# One module per worker (loadscope), so that a module's shared fixtures are built once, the
# slowest modules first (tests/conftest.py; xdist would start those with most tests);
# one OpenBLAS thread each, since the workers already fill the cores.
test: $(KERNELS)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -n auto --dist loadscope --no-loadscope-reorder

bench: $(KERNELS)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) src/transpec3d/raster/_tmrp_aot*.so $(DEMO_OUT) bench_out .pytest_cache .hypothesis
