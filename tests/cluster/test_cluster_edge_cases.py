"""Edge cases every estimator must survive (issue 3): no NaN ever reaches the output."""

import numpy as np
import pytest

from evoskill.cluster import FCM, PCM, RCA

ESTIMATORS = {
    "fcm": lambda k: FCM(n_clusters=k, random_state=0),
    "fcm-mahalanobis": lambda k: FCM(n_clusters=k, metric="mahalanobis", random_state=0),
    "fcm-gk": lambda k: FCM(n_clusters=k, metric="gk", random_state=0),
    "pcm": lambda k: PCM(n_clusters=k, random_state=0),
    "pcm-extract": lambda k: PCM(n_clusters=k, mode="extract", random_state=0),
    "rca": lambda k: RCA(max_clusters=k, random_state=0, eta0=5.0),
    "rca-gk": lambda k: RCA(max_clusters=k, metric="gk", random_state=0, eta0=5.0),
}
PARTITIONS = ("fcm", "fcm-mahalanobis", "fcm-gk", "rca", "rca-gk")  # rows of memberships sum to 1
DISTINCT = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])


def assert_clean(fitted, name, n_samples):
    assert np.all(np.isfinite(fitted.centers_))
    assert np.all(np.isfinite(fitted.memberships_))
    assert fitted.memberships_.shape[0] == n_samples
    assert fitted.memberships_.min() >= 0.0 and fitted.memberships_.max() <= 1.0 + 1e-12
    if name in PARTITIONS:
        np.testing.assert_allclose(fitted.memberships_.sum(axis=1), 1.0)


@pytest.mark.parametrize("name", ESTIMATORS)
def test_single_sample(name):
    x = np.array([[1.5, -2.0, 0.25]])
    fitted = ESTIMATORS[name](1).fit(x)
    assert_clean(fitted, name, 1)
    np.testing.assert_allclose(fitted.centers_, x)
    np.testing.assert_allclose(fitted.memberships_, [[1.0]])


@pytest.mark.parametrize("name", ESTIMATORS)
def test_more_clusters_than_samples_is_a_clear_error(name):
    with pytest.raises(ValueError, match="exceeds the number of samples, n_samples=2"):
        ESTIMATORS[name](3).fit(np.zeros((2, 2)))


@pytest.mark.parametrize("name", ESTIMATORS)
@pytest.mark.parametrize("bad, message", [(np.nan, "X contains NaN in 1 sample\\(s\\), first at row 4"),
                                          (np.inf, "X contains infinite values")])
def test_non_finite_input_is_a_clear_error(name, bad, message):
    X = np.random.default_rng(0).normal(size=(10, 2))
    X[4, 1] = bad
    with pytest.raises(ValueError, match=message):
        ESTIMATORS[name](2).fit(X)


@pytest.mark.parametrize("name", ESTIMATORS)
def test_one_dimensional_input_is_a_clear_error(name):
    with pytest.raises(ValueError, match="must be a 2-D array"):
        ESTIMATORS[name](2).fit(np.arange(10.0))


@pytest.mark.parametrize("name", ESTIMATORS)
def test_duplicate_points(name):
    X = np.repeat(DISTINCT, 15, axis=0)
    fitted = ESTIMATORS[name](3).fit(X)
    assert_clean(fitted, name, len(X))
    if name in ("fcm", "fcm-mahalanobis", "rca"):  # GK's degenerate covariances may merge points
        found = sorted(map(tuple, fitted.centers_.round(6)))
        np.testing.assert_allclose(found, sorted(map(tuple, DISTINCT)), atol=1e-6)
    # more clusters than distinct points
    assert_clean(ESTIMATORS[name](5).fit(X), name, len(X))


@pytest.mark.parametrize("name", ESTIMATORS)
def test_all_samples_identical(name):
    X = np.full((12, 2), 3.0)
    fitted = ESTIMATORS[name](2).fit(X)
    assert_clean(fitted, name, len(X))
    np.testing.assert_allclose(fitted.centers_, 3.0)


@pytest.mark.parametrize("name", ESTIMATORS)
def test_constant_feature(name, three_blobs):
    X, _, _ = three_blobs
    with_constant = np.column_stack([X, np.full(len(X), 7.0)])
    fitted = ESTIMATORS[name](3).fit(with_constant)
    assert_clean(fitted, name, len(X))
    np.testing.assert_allclose(fitted.centers_[:, 2], 7.0)
    if name.startswith("fcm"):
        without = ESTIMATORS[name](3).fit(X)
        np.testing.assert_allclose(fitted.memberships_, without.memberships_, atol=1e-6)


def test_fcm_reseeds_a_cluster_emptied_during_iteration(three_blobs):
    X, _, _ = three_blobs
    # memberships to a prototype 1e150 away underflow to exactly zero after the first update
    init = np.vstack([X[[0, 300]], [[1e150, 1e150]]])
    fitted = FCM(n_clusters=3, init=init, tol=None, max_iter=20).fit(X)
    assert_clean(fitted, "fcm", len(X))
    assert np.all(fitted.centers_ >= X.min(axis=0) - 1.0) and np.all(fitted.centers_ <= X.max(axis=0) + 1.0)
    assert np.all(fitted.memberships_.sum(axis=0) > 1.0)  # every cluster ends up holding samples


def test_rca_drops_a_cluster_emptied_during_iteration(three_blobs):
    X, means, _ = three_blobs
    init = np.vstack([means, [[1e150, 1e150]]])
    fitted = RCA(init=init, eta0=5.0).fit(X)
    assert_clean(fitted, "rca", len(X))
    assert fitted.n_clusters_ == 3 and fitted.history_[1] == 3


@pytest.mark.parametrize("mode", ["standard", "extract"])
def test_pcm_survives_a_cluster_emptied_during_iteration(three_blobs, mode):
    X, means, _ = three_blobs
    init = np.vstack([means[:2], [[1e150, 1e150]]]) if mode == "standard" else None
    fitted = PCM(n_clusters=3, mode=mode, init=init, random_state=0).fit(X)
    assert_clean(fitted, "pcm", len(X))
