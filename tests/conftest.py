import os
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

SHARED_DATA = Path(os.environ.get("EVOSKILL_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
WIPING = SHARED_DATA / "wiping-circular"


@pytest.fixture(scope="session")
def wiping_path() -> Path:
    if not (WIPING / "dataset.toml").is_file():
        pytest.fail(f"the shared wiping dataset is missing at {WIPING}")
    return WIPING


# The suite runs on 2 shared cores: one BLAS thread per process avoids oversubscription.
threadpool_limits(1)


def pytest_collection_modifyitems(config, items):
    """Deselect scikit-learn's array-API estimator checks: evoskill's engines are numpy-only,
    and those checks would only report themselves skipped."""
    kept = [item for item in items if "array_api" not in item.nodeid]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[item for item in items if "array_api" in item.nodeid])
        items[:] = kept
