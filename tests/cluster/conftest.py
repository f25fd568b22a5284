import numpy as np
import pytest


def _separated_mixture(n_components, seed, n_features=2, separation=8.0):
    """Gaussian blobs (unit variance, 80-240 samples each) whose means are >= ``separation`` apart."""
    rng = np.random.default_rng(seed)
    means = []
    while len(means) < n_components:
        candidate = rng.uniform(-1.0, 1.0, n_features) * separation * n_components**0.5
        if all(np.linalg.norm(candidate - mean) >= separation for mean in means):
            means.append(candidate)
    sizes = rng.integers(80, 240, n_components)
    X = np.vstack([rng.normal(mean, 1.0, (size, n_features)) for mean, size in zip(means, sizes)])
    return X, np.array(means), np.repeat(np.arange(n_components), sizes)


@pytest.fixture
def separated_mixture():
    return _separated_mixture


@pytest.fixture
def three_blobs():
    X, means, labels = _separated_mixture(3, seed=11)
    return X, means, labels
