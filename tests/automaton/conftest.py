import pytest

from evoskill.data import Dataset, load_dataset


@pytest.fixture(scope="session")
def tiny_robonaut() -> Dataset:
    """Locations 1-2, repetitions 1-2 of the simulated data: four recordings at 10 Hz."""
    full = load_dataset("builtin:robonaut")
    keep = [r for r in full.recordings if r.location <= 2 and r.repetition <= 2]
    return Dataset(full.name, full.groups, keep, full.preprocess, full.metadata)
