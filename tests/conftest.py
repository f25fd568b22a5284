from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
WIPING = SHARED_DATA / "wiping-circular"


@pytest.fixture
def wiping_path() -> Path:
    if not (WIPING / "dataset.toml").is_file():
        pytest.fail(f"the shared wiping dataset is missing at {WIPING}")
    return WIPING
