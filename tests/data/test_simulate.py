"""The simulated Robonaut dataset: layout, determinism, the written folder, and its difficulty."""

import warnings

import numpy as np
import pytest
from dataset_helpers import assert_same_dataset
from sklearn.metrics import normalized_mutual_info_score

from evoskill.cli import main
from evoskill.data import load_dataset
from evoskill.data.simulate import (
    GROUPS, INFORMATIVE_GROUPS, SURGICAL, Scale, robonaut_dataset, scaled_groups, simulate_tables,
)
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


def _canonical_correlations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    qa = np.linalg.qr(a - a.mean(axis=0))[0]
    qb = np.linalg.qr(b - b.mean(axis=0))[0]
    return np.linalg.svd(qa.T @ qb, compute_uv=False)


def test_scaled_data_has_the_asked_size_and_its_copies_carry_the_same_signal():
    scale = Scale(recordings=7, duration=0.5, channels=2.0, groups=10)
    data = robonaut_dataset(2, scale)
    assert len(data.recordings) == 7
    assert [(r.location, r.repetition) for r in data.recordings][-2:] == [(2, 1), (2, 2)]
    assert list(data.groups) == list(GROUPS) + ["AF2", "AM2"]
    assert {g: len(c) for g, c in data.groups.items()} == {**{g: 2 * len(c) for g, c in GROUPS.items()}, "AF2": 6, "AM2": 6}
    assert data.preprocess["unit_vector"] == ["AF", "AM", "SF", "SM", "AF2", "AM2"]
    assert data.lengths.max() < 0.6 * 800  # half the durations
    af, copy = np.vstack(data.arrays(["AF"])), np.vstack(data.arrays(["AF2"]))
    assert _canonical_correlations(af, copy)[:3].min() > 0.9
    assert np.array_equal(robonaut_dataset(2, scale).recordings[3].values, data.recordings[3].values)


def test_fewer_channels_keep_the_first_ones_and_the_surgical_preset_has_its_size():
    groups = scaled_groups(Scale(channels=0.5))
    assert groups["T"] == GROUPS["T"][:10] and groups["SF"] == GROUPS["SF"][:2]
    surgical = scaled_groups(SURGICAL)
    assert len(surgical) == 16 and sum(map(len, surgical.values())) == 76
    sample = robonaut_dataset(0, Scale(recordings=5, duration=SURGICAL.duration))
    assert 35_000 < SURGICAL.recordings * sample.lengths.mean() < 45_000
    assert sample.recordings[0].rate_hz == 10.0


def test_simulate_command_scales_and_rejects_bad_options(tmp_path, capsys):
    out = tmp_path / "scaled"
    assert main(["simulate", str(out), "--recordings", "3", "--groups", "9", "--channels-scale", "0.5",
                 "--duration-scale", "0.3", "--seed", "4"]) == 0
    assert_same_dataset(load_dataset(out), robonaut_dataset(4, Scale(recordings=3, duration=0.3, channels=0.5, groups=9)))
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "bad"), "--channels-scale", "0"]) == 1
    assert capsys.readouterr().err == "evoskill simulate: error: channels scale must be in (0, 20], got 0.0\n"
    assert main(["simulate", str(tmp_path / "bad"), "--recordings", "0"]) == 1
    assert "recordings must be an integer in [1, 1000], got 0" in capsys.readouterr().err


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
