"""Shared fixtures: where the YCB meshes are, small posed meshes."""
from pathlib import Path

import pytest

#: ../shared/ycb relative to the repository root, as CI lays it out
YCB_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"


@pytest.fixture(scope="session")
def ycb_dir():
    if not YCB_DIR.is_dir():
        pytest.skip(f"YCB meshes not found at {YCB_DIR}")
    return YCB_DIR
