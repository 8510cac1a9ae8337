"""Puts ``tests/_support`` on ``sys.path``, so test modules import the shared helpers there,
and starts the slowest test modules first.

pytest runs with ``--import-mode=importlib``, which adds no test folder to ``sys.path``.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "_support"))

#: The modules that take longest, about slowest first (``--durations`` of the suite). `make
#: test` gives each xdist worker whole modules in collection order (``--dist loadscope
#: --no-loadscope-reorder``): started first, none of them is still running on one worker
#: when the others have finished. test_hardening (its bombs are held to a valid run's CPU
#: seconds, which the Dask workers beside it do not add to) comes after the longest ones.
SLOWEST_MODULES = (
    "tests/pipeline/test_cluster.py",
    "tests/stereo/test_calibrate.py",
    "tests/pipeline/test_demo.py",
    "tests/cli/test_outputs.py",
    "tests/cli/test_unix.py",
    "tests/pipeline/test_calibrate_bootstrap.py",
    "tests/cli/test_hardening.py",
    "tests/cli/test_mutations.py",
    "tests/pipeline/test_calibrate.py",
    "tests/rig/test_bootstrap.py",
    "tests/sim/test_catalog.py",
    "tests/pipeline/test_report.py",
    "tests/pipeline/test_annotate.py",
    "tests/sim/test_truth.py",
)


def pytest_collection_modifyitems(items):
    """The tests of :data:`SLOWEST_MODULES` first, in that order; a module's tests stay
    together and every other module keeps its place in the collection order."""
    rank = {module: index for index, module in enumerate(SLOWEST_MODULES)}
    items.sort(key=lambda item: rank.get(item.nodeid.partition("::")[0], len(rank)))
