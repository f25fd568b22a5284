"""Small known models and data for the HMM tests."""

import numpy as np
import pytest


def chain_model(n_states=3, n_features=2, stay=0.9, separation=4.0, seed=0):
    """A left-right chain with well separated Gaussian states."""
    rng = np.random.default_rng(seed)
    means = np.cumsum(rng.normal(size=(n_states, n_features)), axis=0) * separation
    transmat = np.eye(n_states) * stay + np.eye(n_states, k=1) * (1 - stay)
    transmat[-1, -1] = 1.0
    startprob = np.eye(n_states)[0]
    variances = rng.uniform(0.5, 1.5, size=(n_states, n_features))
    return startprob, transmat, means, variances


def sample(startprob, transmat, means, variances, lengths, seed=1):
    """Sequences from a diagonal Gaussian HMM; returns X, lengths, states."""
    rng = np.random.default_rng(seed)
    X, states = [], []
    for length in lengths:
        state = rng.choice(len(startprob), p=startprob)
        for _ in range(length):
            states.append(state)
            X.append(means[state] + np.sqrt(variances[state]) * rng.standard_normal(means.shape[1]))
            state = rng.choice(len(startprob), p=transmat[state])
    return np.array(X), np.asarray(lengths), np.array(states)


def repetitions(means, count, seed, noise=0.5):
    """Repetitions of a task: its states in order, each held for 15-24 samples.

    Returns X, lengths and the state of every sample.
    """
    rng = np.random.default_rng(seed)
    X, lengths, path = [], [], []
    for _ in range(count):
        states = np.repeat(np.arange(len(means)), rng.integers(15, 25, size=len(means)))
        X.append(means[states] + noise * rng.standard_normal((states.size, means.shape[1])))
        lengths.append(states.size)
        path.append(states)
    return np.vstack(X), np.array(lengths), np.concatenate(path)


CHAIN_MEANS = np.array([[0.0, 0.0], [4.0, 1.0], [2.0, 5.0]])


@pytest.fixture
def chain_data():
    """Four repetitions (lengths 45-72) of a 3-state task; means CHAIN_MEANS, noise sd 0.5."""
    X, lengths, states = repetitions(CHAIN_MEANS, 4, seed=1)
    return CHAIN_MEANS, X, lengths, states
