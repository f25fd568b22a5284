"""Bad input gives clear ValueErrors."""

import numpy as np
import pytest

from evoskill.hmm import GaussianHMM, Topology, make_topology


@pytest.fixture
def fitted(chain_data):
    _, X, lengths, _ = chain_data
    return GaussianHMM(3, max_iter=3, random_state=0).fit(X, lengths), X, lengths


def test_wrong_dimensionality_at_score_time(fitted):
    model, X, lengths = fitted
    with pytest.raises(ValueError, match="3 features but the model was fitted with 2"):
        model.score(np.hstack([X, X[:, :1]]), lengths)
    with pytest.raises(ValueError, match="2-D"):
        model.score(X[:, 0])


def test_lengths_not_summing_to_samples(fitted):
    model, X, lengths = fitted
    with pytest.raises(ValueError, match="lengths sum to"):
        model.score(X, list(lengths[:-1]))
    with pytest.raises(ValueError, match="lengths sum to"):
        GaussianHMM(3).fit(X, [10, 10])
    with pytest.raises(ValueError, match="at least one sample"):
        model.score(X, [0] + list(lengths))
    with pytest.raises(ValueError, match="integers"):
        model.score(X, [len(X) - 0.5, 0.5])


def test_sequence_shorter_than_the_chain(chain_data):
    _, X, lengths, _ = chain_data
    with pytest.raises(ValueError, match="at least 4 samples; sequence 1 has 3"):
        GaussianHMM(4, topology="left-right").fit(X[:23], [20, 3])
    with pytest.raises(ValueError, match="at least 5 samples"):
        GaussianHMM(3, topology="symmetric").fit(X[:24], [20, 4])
    # Scoring a short sub-sequence is allowed.
    model = GaussianHMM(3, topology="left-right", max_iter=2).fit(X, lengths)
    assert np.isfinite(model.score(X[:2]))


def test_nan_and_infinity(chain_data):
    _, X, lengths, _ = chain_data
    bad = X.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinity .* row 7"):
        GaussianHMM(3).fit(bad, lengths)
    bad[7, 1] = np.inf
    with pytest.raises(ValueError, match="NaN or infinity"):
        GaussianHMM(3).fit(bad, lengths)


@pytest.mark.parametrize("params, message", [
    ({"covariance": "tied"}, "covariance must be one of"),
    ({"n_states": 0}, "n_states must be an integer"),
    ({"tol": -1.0}, "tol must be"),
    ({"min_covar": 0.0}, "min_covar must be positive"),
    ({"init": "kmeans"}, "init must be one of"),
    ({"topology": "zigzag"}, "unknown topology"),
    ({"topology": np.ones((2, 2), bool)}, "2 emission states but n_states=3"),
])
def test_bad_hyperparameters(chain_data, params, message):
    _, X, lengths, _ = chain_data
    with pytest.raises(ValueError, match=message):
        GaussianHMM(**{"n_states": 3, **params}).fit(X, lengths)


def test_bad_init_means_and_hand_set_parameters(fitted):
    model, X, lengths = fitted
    with pytest.raises(ValueError, match="init_means must have shape"):
        GaussianHMM(3).fit(X, lengths, init_means=np.zeros((3, 5)))
    model.transmat_ = model.transmat_ * 2
    with pytest.raises(ValueError, match="transmat_ must sum to 1"):
        model.score(X, lengths)


def test_topology_masks_are_checked():
    with pytest.raises(ValueError, match="no allowed transition"):
        make_topology(np.array([[True, False], [False, False]]), 2)
    with pytest.raises(ValueError, match="boolean"):
        make_topology(np.ones((2, 2)), 2)
    with pytest.raises(ValueError, match="no start state"):
        Topology("x", np.eye(2, dtype=bool), np.zeros(2, bool), np.arange(2))
