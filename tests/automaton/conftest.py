import pytest

from evoskill.automaton import build
from evoskill.data import Dataset, load_dataset
from evoskill.fitness import Candidate, Settings

@pytest.fixture(scope="session")
def wiping(wiping_path) -> Dataset:
    return load_dataset(wiping_path)


@pytest.fixture(scope="session")
def wiping_automaton(wiping):
    return build(Candidate(("force", "angvel"), 3, "ergodic"), wiping, Settings(), {"search_sha256": "0" * 64, "seed": 0, "run": "wiping-test"})


@pytest.fixture(scope="session")
def tiny_robonaut() -> Dataset:
    """Locations 1-2, repetitions 1-2 of the simulated data: four recordings at 10 Hz."""
    full = load_dataset("builtin:robonaut")
    keep = [r for r in full.recordings if r.location <= 2 and r.repetition <= 2]
    return Dataset(full.name, full.groups, keep, full.preprocess, full.metadata)
