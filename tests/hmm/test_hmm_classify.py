"""Classification with rejection (thesis Table 4.5)."""

import numpy as np
import pytest

from evoskill.hmm import GaussianHMM, calibrate_threshold, choose, classify, per_sample_loglik

from .conftest import repetitions


@pytest.fixture(scope="module")
def two_tasks():
    rng = np.random.default_rng(0)
    tasks = [np.cumsum(rng.normal(scale=2.0, size=(4, 3)), axis=0) for _ in range(2)]
    models, thresholds, held_out = [], [], []
    for index, means in enumerate(tasks):
        X, lengths, _ = repetitions(means, 5, seed=10 + index)
        n_train = lengths[:3].sum()
        train_X, train_lengths = X[:n_train], lengths[:3]
        model = GaussianHMM(4, topology="left-right", random_state=0)
        model.fit(train_X, train_lengths)
        models.append(model)
        thresholds.append(calibrate_threshold(model, train_X, train_lengths))
        held_out.append((X[n_train:], lengths[3:], train_X, train_lengths))
    return models, thresholds, held_out


def test_held_out_repetitions_go_to_their_own_task(two_tasks):
    models, thresholds, held_out = two_tasks
    for label, (X, lengths, _, _) in enumerate(held_out):
        result = classify(models, X, lengths, thresholds)
        np.testing.assert_array_equal(result.labels, label)
        assert result.per_sample_loglik.shape == (2, 2)


def test_training_and_sub_sequences_are_accepted(two_tasks):
    models, thresholds, held_out = two_tasks
    for label, (X, lengths, train_X, train_lengths) in enumerate(held_out):
        assert np.all(classify(models, train_X, train_lengths, thresholds).labels == label)
        start = X[:40]  # the first part of a repetition
        assert classify(models, start, [40], thresholds).labels[0] == label


def test_reordered_and_random_sequences_are_rejected(two_tasks):
    models, thresholds, held_out = two_tasks
    rng = np.random.default_rng(3)
    X, lengths, train_X, _ = held_out[0]
    n = lengths[0]
    shuffled = X[:n][rng.permutation(n)]
    reversed_ = X[:n][::-1]
    noise = train_X.mean(axis=0) + train_X.std(axis=0) * rng.standard_normal((n, 3))
    result = classify(models, np.vstack([shuffled, reversed_, noise]), [n] * 3, thresholds)
    np.testing.assert_array_equal(result.labels, -1)
    # Without thresholds every sequence gets some model.
    assert np.all(classify(models, noise, [n]).labels >= 0)


def test_threshold_follows_quantile_and_margin(two_tasks):
    models, _, held_out = two_tasks
    _, _, train_X, train_lengths = held_out[0]
    values = per_sample_loglik(models[0], train_X, train_lengths)
    assert calibrate_threshold(models[0], train_X, train_lengths, margin=0.0) == values.min()
    assert calibrate_threshold(models[0], train_X, train_lengths, quantile=1.0,
                               margin=2.0) == pytest.approx(values.max() - 2.0)
    with pytest.raises(ValueError, match="quantile"):
        calibrate_threshold(models[0], train_X, train_lengths, quantile=1.5)
    with pytest.raises(ValueError, match="one threshold per model"):
        classify(models, train_X, train_lengths, thresholds=[0.0])


def test_the_model_cleared_by_the_larger_margin_wins_over_the_more_likely_one():
    scores = np.array([[-1.0, -3.0], [-1.0, -1.5], [-9.0, -9.0]])
    thresholds = np.array([-0.5, -4.0])
    # row 0: only model 1 reaches its threshold; row 1: model 0 fails, model 1 clears it by 2.5;
    # row 2: neither accepts
    np.testing.assert_array_equal(choose(scores, thresholds), [1, 1, -1])
    assert choose(np.array([[-1.0, -2.0]]), np.array([-3.0, -2.5]))[0] == 0  # margins 2.0 and 0.5
    assert choose(np.array([[-1.0, -2.0]]), np.array([-1.5, -4.0]))[0] == 1  # 0.5 and 2.0
