import numpy as np
import pytest

from evoskill.cluster import FCM, PCM


def dense_blob_and_two_sparse_ones(seed):
    rng = np.random.default_rng(seed)
    return np.vstack([rng.normal((0.0, 0.0), 0.5, (400, 2)),
                      rng.normal((4.0, 0.0), 1.5, (80, 2)),
                      rng.normal((0.0, 4.5), 1.5, (80, 2))])


def squared_distances_to(X, centers):
    return ((X[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1)


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_bandwidths_follow_krishnapuram_keller_from_the_fcm_run(three_blobs, scale):
    X, _, _ = three_blobs
    init = X[[0, 200, 400]]
    fcm = FCM(n_clusters=3, m=1.5, init=init).fit(X)
    weights = fcm.memberships_**1.5
    expected = scale * (weights * squared_distances_to(X, fcm.centers_)).sum(axis=0) / weights.sum(axis=0)
    pcm = PCM(n_clusters=3, m=1.5, init=init, bandwidth_scale=scale).fit(X)
    np.testing.assert_allclose(pcm.bandwidths_, expected, rtol=1e-8)


def test_typicalities_are_the_possibilistic_formula_at_a_fixed_point(three_blobs):
    X, _, _ = three_blobs
    pcm = PCM(n_clusters=3, m=2.0, random_state=0, tol=1e-12, max_iter=500).fit(X)
    d2 = squared_distances_to(X, pcm.centers_)
    expected = 1.0 / (1.0 + d2 / pcm.bandwidths_[None, :])
    np.testing.assert_allclose(pcm.memberships_, expected, rtol=1e-9)
    weights = pcm.memberships_**2
    np.testing.assert_allclose(pcm.centers_, weights.T @ X / weights.sum(axis=0)[:, None], atol=1e-6)
    np.testing.assert_allclose(pcm.predict_memberships(X), pcm.memberships_, rtol=1e-9)


def test_typicalities_need_not_sum_to_one_and_stay_in_the_unit_interval(three_blobs):
    X, _, _ = three_blobs
    typicalities = PCM(n_clusters=3, random_state=0).fit(X).memberships_
    assert typicalities.min() >= 0.0 and typicalities.max() <= 1.0
    assert np.abs(typicalities.sum(axis=1) - 1.0).max() > 0.2


def test_prototypes_resist_outliers_better_than_fcm():
    rng = np.random.default_rng(4)
    X = np.vstack([rng.normal((0.0, 0.0), 0.5, (200, 2)), rng.normal((6.0, 0.0), 0.5, (200, 2)),
                   rng.normal((3.0, 10.0), 0.5, (15, 2))])
    init = np.array([[0.0, 0.5], [6.0, 0.5]])
    fcm = FCM(n_clusters=2, init=init).fit(X)
    pcm = PCM(n_clusters=2, init=init).fit(X)
    truth = np.array([[0.0, 0.0], [6.0, 0.0]])
    pcm_error = np.linalg.norm(pcm.centers_ - truth, axis=1).max()
    fcm_error = np.linalg.norm(fcm.centers_ - truth, axis=1).max()
    assert pcm_error < 0.1 and pcm_error < 0.5 * fcm_error


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_extraction_avoids_the_coincident_clusters_of_standard_pcm(seed):
    X = dense_blob_and_two_sparse_ones(seed)
    standard = PCM(n_clusters=3, random_state=seed).fit(X)
    spread = squared_distances_to(standard.centers_, standard.centers_).max()
    assert spread < 0.1  # every prototype was drawn into the dense blob

    extracted = PCM(n_clusters=3, mode="extract", random_state=seed).fit(X)
    truth = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.5]])
    assert extracted.n_clusters_ == 3
    nearest = squared_distances_to(extracted.centers_, truth).argmin(axis=1)
    assert sorted(nearest) == [0, 1, 2]
    assert nearest[0] == 0  # the densest cluster is extracted first
    assert np.sqrt(squared_distances_to(extracted.centers_, truth).min(axis=1)).max() < 1.0
    # most of the dense blob leaves in the first round
    assert (extracted.extraction_labels_[:400] == 0).mean() > 0.95
    assert extracted.objective_.shape == (3,)


def test_extraction_memberships_cover_all_samples_with_the_extracted_prototypes():
    X = dense_blob_and_two_sparse_ones(3)
    extracted = PCM(n_clusters=3, mode="extract", random_state=3).fit(X)
    d2 = squared_distances_to(X, extracted.centers_)
    expected = 1.0 / (1.0 + (d2 / extracted.bandwidths_[None, :]) ** 2)
    np.testing.assert_allclose(extracted.memberships_, expected, rtol=1e-9)
    assert extracted.extraction_labels_.min() >= -1 and extracted.extraction_labels_.max() <= 2


@pytest.mark.parametrize("metric", ["mahalanobis", "gk"])
def test_extraction_works_with_every_metric(metric):
    X = dense_blob_and_two_sparse_ones(1)
    extracted = PCM(n_clusters=3, mode="extract", metric=metric, random_state=1).fit(X)
    assert np.all(np.isfinite(extracted.memberships_))
    np.testing.assert_allclose(extracted.predict_memberships(X), extracted.memberships_, rtol=1e-8)


def test_extract_mode_rejects_init():
    with pytest.raises(ValueError, match="init is only used with mode='standard'"):
        PCM(n_clusters=2, mode="extract", init=np.zeros((2, 2))).fit(np.random.default_rng(0).normal(size=(10, 2)))


@pytest.mark.parametrize("mode", ["standard", "extract"])
def test_same_random_state_gives_identical_results(mode):
    X = dense_blob_and_two_sparse_ones(5)
    first = PCM(n_clusters=3, mode=mode, random_state=9).fit(X)
    second = PCM(n_clusters=3, mode=mode, random_state=9).fit(X)
    np.testing.assert_array_equal(first.centers_, second.centers_)
    np.testing.assert_array_equal(first.memberships_, second.memberships_)
