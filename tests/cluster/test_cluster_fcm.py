import numpy as np
import pytest
import skfuzzy
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.base import clone

from evoskill.cluster import FCM
from evoskill.cluster._distances import FLOOR, squared_euclidean
from evoskill.cluster._fuzzy import fcm_memberships


def fcm_objective(X, centers, memberships, m):
    d2 = ((X[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1)
    return float((memberships**m * d2).sum())


@pytest.mark.parametrize("m", [1.5, 2.0, 2.6])
def test_reaches_the_objective_of_scikit_fuzzy_from_the_same_start(m):
    rng = np.random.default_rng(3)
    X = np.vstack([rng.normal(centre, 1.0, (150, 4)) for centre in rng.normal(0.0, 3.0, (4, 4))])
    init = X[rng.choice(len(X), 4, replace=False)]
    # skfuzzy starts from memberships: give it the ones our initial centres imply
    u0 = fcm_memberships(squared_euclidean(X, init), m)
    centers, u, *_ = skfuzzy.cmeans(X.T, 4, m, error=1e-12, maxiter=1000, init=u0)
    ours = FCM(n_clusters=4, m=m, init=init, tol=1e-14, max_iter=1000).fit(X)

    theirs_objective = fcm_objective(X, centers, u.T, m)
    assert ours.objective_[-1] == pytest.approx(theirs_objective, rel=1e-6)
    assert fcm_objective(X, ours.centers_, ours.memberships_, m) == pytest.approx(theirs_objective, rel=1e-6)
    np.testing.assert_allclose(ours.centers_, centers, atol=1e-5)


def test_first_iteration_matches_a_direct_computation():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    init = X[:3] + 0.1
    fitted = FCM(n_clusters=3, m=1.5, init=init, tol=None, max_iter=1).fit(X)
    d2 = ((X[:, None, :] - init[None]) ** 2).sum(-1)
    u = 1.0 / ((d2[:, :, None] / d2[:, None, :]) ** 2).sum(axis=2)  # exponent 1/(m-1) = 2
    w = u**1.5
    centers = (w.T @ X) / w.sum(axis=0)[:, None]
    np.testing.assert_allclose(fitted.centers_, centers, rtol=1e-10)
    d2_new = ((X[:, None, :] - centers[None]) ** 2).sum(-1)
    u_new = 1.0 / ((d2_new[:, :, None] / d2_new[:, None, :]) ** 2).sum(axis=2)
    np.testing.assert_allclose(fitted.memberships_, u_new, rtol=1e-10)
    assert fitted.objective_[0] == pytest.approx(float((u_new**1.5 * d2_new).sum()), rel=1e-10)


def test_objective_never_increases_and_memberships_are_a_partition(three_blobs):
    X, _, _ = three_blobs
    fitted = FCM(n_clusters=5, m=1.5, random_state=0, tol=None, max_iter=40).fit(X)
    assert np.all(np.diff(fitted.objective_) <= 1e-9 * fitted.objective_[:-1])
    np.testing.assert_allclose(fitted.memberships_.sum(axis=1), 1.0)
    assert fitted.memberships_.min() >= 0.0 and fitted.memberships_.max() <= 1.0


def test_tol_none_runs_exactly_max_iter_and_a_tolerance_stops_earlier(three_blobs):
    X, _, _ = three_blobs
    exact = FCM(n_clusters=3, random_state=0, tol=None, max_iter=37).fit(X)
    assert exact.n_iter_ == 37 and exact.objective_.shape == (37,)
    early = FCM(n_clusters=3, random_state=0, tol=1e-4, max_iter=500).fit(X)
    assert early.n_iter_ < 500
    last, previous = early.objective_[-1], early.objective_[-2]
    assert previous - last <= 1e-4 * previous


def test_finds_the_blob_means(three_blobs):
    X, means, labels = three_blobs
    fitted = FCM(n_clusters=3, random_state=1).fit(X)
    order = [np.argmin(np.linalg.norm(fitted.centers_ - mean, axis=1)) for mean in means]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(fitted.centers_[order], means, atol=0.3)
    assert (np.array(order)[labels] == fitted.labels_).mean() > 0.99


def test_same_random_state_gives_identical_results(three_blobs):
    X, _, _ = three_blobs
    first = FCM(n_clusters=4, random_state=7).fit(X)
    second = FCM(n_clusters=4, random_state=7).fit(X)
    np.testing.assert_array_equal(first.centers_, second.centers_)
    np.testing.assert_array_equal(first.memberships_, second.memberships_)


@pytest.mark.parametrize("metric", ["euclidean", "mahalanobis", "gk"])
def test_predict_memberships_reproduces_the_training_memberships(three_blobs, metric):
    X, _, _ = three_blobs
    fitted = FCM(n_clusters=3, metric=metric, random_state=0).fit(X)
    np.testing.assert_allclose(fitted.predict_memberships(X), fitted.memberships_, atol=1e-9)
    np.testing.assert_array_equal(fitted.predict(X), fitted.labels_)


def test_mahalanobis_is_euclidean_fcm_on_whitened_data():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(300, 3)) @ np.array([[3.0, 0.0, 0.0], [1.0, 0.5, 0.0], [0.0, 0.2, 2.0]])
    centred = X - X.mean(axis=0)
    eigenvalues, eigenvectors = np.linalg.eigh(centred.T @ centred / len(X))
    whitening = eigenvectors / np.sqrt(eigenvalues)
    init = X[:3]
    mahalanobis = FCM(n_clusters=3, metric="mahalanobis", init=init, tol=None, max_iter=30).fit(X)
    euclidean = FCM(n_clusters=3, init=init @ whitening, tol=None, max_iter=30).fit(X @ whitening)
    np.testing.assert_allclose(mahalanobis.memberships_, euclidean.memberships_, atol=1e-8)
    np.testing.assert_allclose(mahalanobis.centers_ @ whitening, euclidean.centers_, atol=1e-8)


def test_gustafson_kessel_separates_elongated_clusters_that_euclidean_mixes():
    rng = np.random.default_rng(2)
    stretch = np.diag([6.0, 0.3])
    X = np.vstack([rng.normal(size=(300, 2)) @ stretch + [0.0, 0.0], rng.normal(size=(300, 2)) @ stretch + [0.0, 3.0]])
    truth = np.repeat([0, 1], 300)
    init = np.array([[0.0, -0.5], [0.0, 3.5]])

    def agreement(labels):
        return max((labels == truth).mean(), (labels != truth).mean())

    gk = FCM(n_clusters=2, metric="gk", init=init).fit(X)
    euclidean = FCM(n_clusters=2, init=init).fit(X)
    assert agreement(gk.labels_) > 0.97
    assert agreement(euclidean.labels_) < agreement(gk.labels_)
    # the fitted norms are volume-normalised: det(A_i) = 1
    for factor in gk.norm_factors_:
        assert np.linalg.det(factor @ factor.T) == pytest.approx(1.0, rel=1e-8)


def test_scikit_learn_conventions():
    estimator = FCM(n_clusters=4, m=2.0, metric="gk", random_state=3)
    assert estimator.get_params()["metric"] == "gk"
    copy = clone(estimator).set_params(n_clusters=2)
    assert copy.n_clusters == 2 and estimator.n_clusters == 4
    X = np.random.default_rng(0).normal(size=(50, 2))
    assert estimator.fit(X) is estimator
    np.testing.assert_array_equal(FCM(n_clusters=3, random_state=0).fit_predict(X),
                                  FCM(n_clusters=3, random_state=0).fit(X).labels_)


@pytest.mark.parametrize("params, message", [
    (dict(m=1.0), "m must be"),
    (dict(metric="cosine"), "metric must be one of"),
    (dict(max_iter=0), "max_iter"),
    (dict(tol=-1.0), "tol"),
    (dict(n_clusters=0), "n_clusters"),
    (dict(init=np.zeros((2, 2))), "init must have shape"),
])
def test_invalid_hyper_parameters_are_rejected_with_a_clear_message(params, message):
    X = np.random.default_rng(0).normal(size=(20, 2))
    with pytest.raises(ValueError, match=message):
        FCM(**{"n_clusters": 3, **params}).fit(X)


def test_predicting_with_the_wrong_number_of_features_fails_clearly(three_blobs):
    X, _, _ = three_blobs
    fitted = FCM(n_clusters=3, random_state=0).fit(X)
    with pytest.raises(ValueError, match="X has 3 features, but FCM is expecting 2 features as input"):
        fitted.predict_memberships(np.zeros((4, 3)))


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 6)),
              elements=st.floats(0.0, 1e6, allow_subnormal=False)),
       st.floats(1.05, 4.0))
def test_memberships_are_a_partition_for_any_distances(d2, m):
    u = fcm_memberships(np.maximum(d2, FLOOR), m)
    assert np.all(np.isfinite(u))
    assert np.all(u >= 0.0)
    np.testing.assert_allclose(u.sum(axis=0), 1.0, rtol=1e-12)
