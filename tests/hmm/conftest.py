"""Small known models and data for the HMM tests."""

import numpy as np
import pytest


def sample(startprob, transmat, means, variances, lengths, seed=1):
    """Sequences from a diagonal Gaussian HMM; returns X, lengths, states."""
    rng = np.random.default_rng(seed)
    X, states = [], []
    for length in lengths:
        state = rng.choice(len(startprob), p=startprob)
        for _ in range(length):
            states.append(state)
            noise = np.sqrt(variances[state]) * rng.standard_normal(means.shape[1])
            X.append(means[state] + noise)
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


@pytest.fixture(params=["numba", "numpy"])
def backend(request, monkeypatch):
    """Run the test once with the compiled kernels and once with the numpy recursions."""
    from evoskill.hmm import kernels

    monkeypatch.setattr(kernels, "BACKEND", request.param)
    return request.param
