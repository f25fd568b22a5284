from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

from evoskill.data.builtin import shipped_path


@pytest.fixture(scope="session")
def wiping_path() -> Path:
    """The real wiping recordings shipped with evoskill (builtin:wiping-circular)."""
    return shipped_path("wiping-circular")


@pytest.fixture(scope="session")
def wiping(wiping_path):
    from evoskill.data import load_dataset

    return load_dataset(wiping_path)


@pytest.fixture(scope="session")
def wiping_automaton(wiping):
    """A small automaton of the wiping data (force + angular velocity, 3 ergodic states)."""
    from evoskill.automaton import build
    from evoskill.fitness import Candidate, Settings

    provenance = {"search_sha256": "0" * 64, "seed": 0, "run": "wiping-test"}
    return build(Candidate(("force", "angvel"), 3, "ergodic"), wiping, Settings(), provenance)


# The suite runs on 2 shared cores: one BLAS thread per process avoids oversubscription.
threadpool_limits(1)


def pytest_collection_modifyitems(config, items):
    """Deselect scikit-learn's array-API estimator checks: evoskill's engines are numpy-only,
    and those checks would only report themselves skipped."""
    kept = [item for item in items if "array_api" not in item.nodeid]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[item for item in items if "array_api" in item.nodeid])
        items[:] = kept


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    """A dataset folder of two 20-sample recordings (tests/dataset_helpers.py)."""
    from dataset_helpers import make_folder

    return make_folder(tmp_path_factory.mktemp("tiny") / "tiny")


@pytest.fixture(scope="session")
def tiny_automaton(tiny_dataset, tmp_path_factory) -> Path:
    """An automaton file fitted on ``tiny_dataset`` (force + pos, 2 ergodic states)."""
    from evoskill.automaton import build
    from evoskill.data import load_dataset
    from evoskill.fitness import Candidate, Settings

    path = tmp_path_factory.mktemp("tiny-automaton") / "tiny.json"
    build(Candidate(("force", "pos"), 2, "ergodic"), load_dataset(tiny_dataset), Settings(), {"run": "tiny"}).save(path)
    return path


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """A finished run folder: one generation of 3 candidates on the small Robonaut data."""
    from hardening_helpers import cli
    from search_helpers import write_search

    root = tmp_path_factory.mktemp("tiny-run")
    search = write_search(root, population=3, generations=1)
    assert cli("run", search, "--out", root / "run", "--quiet").code == 0
    return root / "run"


@pytest.fixture(scope="session")
def robonaut_run(tmp_path_factory):
    """(run folder, its `run --json` summary): a short GA on four recordings of builtin:robonaut
    over the groups AF, SF, SM, T (the informative ones are SF, SM and T), 3-5 states, symmetric.
    Five generations: with four (evoskill 0.3.0; three before) the GA had not reached SF+SM+T,
    the top of its 45-candidate grid."""
    import contextlib
    import io
    import json

    from search_helpers import write_search

    from evoskill.cli import main

    root = tmp_path_factory.mktemp("robonaut-run")
    search = write_search(root, population=8, generations=5)
    search.write_text(search.read_text().replace("states = [3, 4]", "states = [3, 5]")
                      .replace('topologies = ["ergodic", "left-right"]', 'topologies = ["symmetric"]'))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["run", str(search), "--out", str(root / "run"), "--quiet", "--json"]) == 0
    return root / "run", json.loads(out.getvalue())
