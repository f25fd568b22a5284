"""The simulated Robonaut dataset: layout, determinism, the written folder, and its difficulty."""

import warnings

import numpy as np
import pytest
from dataset_helpers import assert_same_dataset
from sklearn.metrics import normalized_mutual_info_score

from evoskill.cli import main
from evoskill.data import load_dataset
from evoskill.data.simulate import GROUPS, INFORMATIVE_GROUPS, robonaut_dataset, simulate_tables
from evoskill.preprocess import Preprocessor


@pytest.fixture(scope="module")
def robonaut():
    return load_dataset("builtin:robonaut")


def collapse(labels: np.ndarray) -> list[int]:
    keep = np.concatenate([[True], labels[1:] != labels[:-1]])
    return labels[keep].tolist()


def test_layout_follows_the_thesis(robonaut):
    assert len(robonaut.recordings) == 45
    assert sorted({(r.location, r.repetition) for r in robonaut.recordings}) == [
        (loc, rep) for loc in range(1, 10) for rep in range(1, 6)
    ]
    assert list(robonaut.groups) == ["AF", "AM", "SF", "SM", "JTA", "JTS", "T", "FF"]
    sizes = {g: len(c) for g, c in robonaut.groups.items()}
    assert sizes == {"AF": 3, "AM": 3, "SF": 3, "SM": 3, "JTA": 4, "JTS": 3, "T": 19, "FF": 5}
    assert len(robonaut.columns(INFORMATIVE_GROUPS)) == 25
    first = robonaut.recordings[0]
    assert len(first.columns) == 110 and first.rate_hz == 10.0
    arm, hand = simulate_tables(0)[0][3].values()
    assert arm.values.shape[1] == 62 and hand.values.shape[1] == 48
    assert hand.values.shape[0] == pytest.approx(3.125 * arm.values.shape[0], abs=4)


def test_every_repetition_visits_the_symmetric_state_sequence(robonaut):
    lengths = robonaut.lengths
    assert lengths.min() >= 400 and lengths.max() <= 800 and np.std(lengths) > 20
    for recording in robonaut.recordings:
        assert collapse(recording.labels) == [1, 2, 3, 4, 5, 6, 5, 4, 3, 2, 1]


def test_same_seed_same_data_other_seed_other_data(robonaut):
    again = robonaut_dataset(0)
    assert_same_dataset(robonaut, again)
    other = robonaut_dataset(1)
    assert not np.array_equal(other.recordings[0].values[:100], robonaut.recordings[0].values[:100])


def test_simulate_command_writes_a_folder_that_loads_identically(robonaut, tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "sim"), "--seed", "0"]) == 0
    assert "wrote simulated Robonaut dataset" in capsys.readouterr().out
    assert_same_dataset(load_dataset(tmp_path / "sim"), robonaut)
    assert main(["simulate", str(tmp_path / "sim")]) == 1  # never overwritten silently
    assert "already exists" in capsys.readouterr().err


def _segmentation_nmi(dataset, groups, n_states=6, seeds=(0, 1)):
    """NMI against the true states of the best-likelihood 6-state diagonal HMM (hmmlearn)."""
    from hmmlearn.hmm import GaussianHMM

    features = Preprocessor.for_groups(dataset, groups).fit_transform(dataset.recordings)
    best = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in seeds:
            model = GaussianHMM(n_states, "diag", n_iter=40, random_state=seed).fit(features.X, features.lengths)
            loglik = model.score(features.X, features.lengths)
            if best is None or loglik > best[0]:
                best = (loglik, model)
    states = best[1].predict(features.X, features.lengths)
    return normalized_mutual_info_score(np.concatenate(features.labels), states)


def test_all_channels_segment_worse_than_the_informative_groups(robonaut):
    informative = _segmentation_nmi(robonaut, INFORMATIVE_GROUPS)
    everything = _segmentation_nmi(robonaut, list(GROUPS))
    assert informative > 0.85
    assert everything < informative - 0.08
