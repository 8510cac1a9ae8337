from pathlib import Path

import pytest

# `shared/` lies beside the repository root (tests/io/conftest.py -> parents[2] is the root).
SHARED = Path(__file__).resolve().parents[2] / ".." / "shared"


@pytest.fixture(scope="session")
def tmrp_dir() -> Path:
    folder = SHARED / "conformance" / "tmrp"
    if not folder.is_dir():
        pytest.fail(f"conformance data missing: {folder}")
    return folder
