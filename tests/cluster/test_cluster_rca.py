import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from evoskill.cluster import RCA
from evoskill.cluster._fuzzy import fcm_memberships
from evoskill.cluster.rca import Schedule, ca_memberships, merge_coincident
from evoskill.cluster.som import near_square_grid, som_prototypes

# The thesis's eta0 = 1 is too weak to separate prototypes that share a cluster (see
# test_weaker_competition_leaves_more_clusters); recovery uses the stronger competition.
RECOVERING = dict(eta0=5.0, drop_threshold=2.0)


@pytest.mark.parametrize("n_components", [3, 5, 8])
def test_recovers_the_number_of_well_separated_gaussians_from_25_prototypes(separated_mixture, n_components):
    found = []
    for seed in range(10):
        X, _, _ = separated_mixture(n_components, seed)
        fitted = RCA(max_clusters=25, random_state=seed, **RECOVERING).fit(X)
        assert fitted.history_[0] == 25
        found.append(fitted.n_clusters_)
    assert sum(count == n_components for count in found) >= 9, found


def test_recovered_prototypes_sit_on_the_component_means(separated_mixture):
    X, means, labels = separated_mixture(5, seed=3)
    fitted = RCA(random_state=3, **RECOVERING).fit(X)
    distances = np.linalg.norm(fitted.centers_[:, None, :] - means[None], axis=-1)
    assert sorted(distances.argmin(axis=1)) == [0, 1, 2, 3, 4]
    assert distances.min(axis=1).max() < 0.3
    assert (distances.argmin(axis=1)[fitted.labels_] == labels).mean() > 0.99


def test_weaker_competition_leaves_more_clusters(three_blobs):
    X, _, _ = three_blobs
    thesis = RCA(random_state=0, eta0=1.0).fit(X)
    strong = RCA(random_state=0, eta0=5.0).fit(X)
    assert strong.n_clusters_ == 3 < thesis.n_clusters_


def test_history_counts_clusters_and_never_grows(three_blobs):
    X, _, _ = three_blobs
    fitted = RCA(random_state=1, **RECOVERING).fit(X)
    assert fitted.history_[0] == 25 and fitted.history_[-1] == fitted.n_clusters_
    assert np.all(np.diff(fitted.history_) <= 0)
    assert fitted.n_iter_ == len(fitted.history_) - 1 == len(fitted.alphas_)
    assert fitted.centers_.shape == (fitted.n_clusters_, 2)
    assert fitted.memberships_.shape == (len(X), fitted.n_clusters_)
    np.testing.assert_allclose(fitted.memberships_.sum(axis=1), 1.0)


def test_soft_mode_gives_weak_clusters_grace_iterations(three_blobs):
    X, _, _ = three_blobs
    harsh = RCA(random_state=2, drop_mode="harsh", **RECOVERING).fit(X)
    soft = RCA(random_state=2, drop_mode="soft", grace_iterations=3, **RECOVERING).fit(X)
    assert harsh.history_[1] < 25
    # a cluster must be weak for more than 3 consecutive iterations before it goes
    np.testing.assert_array_equal(soft.history_[:4], 25)
    assert soft.history_[4] < 25
    assert harsh.n_clusters_ == soft.n_clusters_ == 3


@pytest.mark.parametrize("threshold", [2.0, 10.0])
def test_surviving_clusters_hold_at_least_the_threshold_share(separated_mixture, threshold):
    X, _, _ = separated_mixture(5, seed=4)
    fitted = RCA(random_state=4, eta0=1.0, drop_threshold=threshold).fit(X)
    shares = 100.0 * fitted.cardinalities_ / fitted.cardinalities_.sum()
    assert shares.min() >= threshold
    np.testing.assert_allclose(fitted.cardinalities_.sum(), len(X))


def test_learning_rate_ramps_up_to_eta0_at_k0_then_decays():
    schedule = Schedule(eta0=2.0, k0=5, tau=10.0)
    assert schedule(5) == pytest.approx(2.0)
    assert schedule(0) == pytest.approx(2.0 * np.exp(-0.5))
    assert schedule(25) == pytest.approx(2.0 * np.exp(-2.0))
    values = [schedule(k) for k in range(30)]
    assert np.all(np.diff(values[:6]) > 0) and np.all(np.diff(values[5:]) < 0)


def test_alpha_is_eta_times_the_ratio_of_the_two_objective_terms():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 2))
    init = X[[0, 10, 20, 30]] + 0.05
    fitted = RCA(init=init, max_iter=1, tol=None, eta0=1.0, k0=5, tau=10.0).fit(X)
    d2 = ((X[:, None, :] - init[None]) ** 2).sum(-1)
    u = fcm_memberships(d2.T, 2.0).T
    weights = u**2
    centers = weights.T @ X / weights.sum(axis=0)[:, None]
    d2_new = ((X[:, None, :] - centers[None]) ** 2).sum(-1)
    cardinalities = u.sum(axis=0)
    expected = np.exp(-0.5) * (weights * d2_new).sum() / (cardinalities**2).sum()
    assert fitted.alphas_[0] == pytest.approx(expected, rel=1e-10)


def test_membership_update_is_fcm_plus_the_cardinality_bias():
    d2 = np.array([[1.0, 4.0, 2.0], [2.0, 1.0, 3.0]])  # 2 clusters x 3 samples
    cardinalities = np.array([2.0, 1.0])
    alpha = 0.3
    inverse = 1.0 / d2
    fcm = inverse / inverse.sum(axis=0)
    gamma = (cardinalities[:, None] * inverse).sum(axis=0) / inverse.sum(axis=0)
    expected = fcm + alpha * inverse * (cardinalities[:, None] - gamma)
    assert expected.min() > 0.0  # no clipping in this example
    np.testing.assert_allclose(ca_memberships(d2, cardinalities, alpha, 1e-12), expected, rtol=1e-12)
    np.testing.assert_allclose(expected.sum(axis=0), 1.0)  # the bias sums to zero over clusters


def test_membership_update_clips_negative_memberships_and_renormalises():
    d2 = np.array([[1.0, 1.0], [1.5, 9.0], [9.0, 1.5]])
    cardinalities = np.array([10.0, 0.5, 0.5])
    memberships = ca_memberships(d2, cardinalities, alpha=2.0, floor=1e-12)
    assert memberships.min() == 0.0
    np.testing.assert_allclose(memberships.sum(axis=0), 1.0)
    assert np.all(memberships[0] > memberships[1:])  # the big cluster wins the competition


@settings(max_examples=80, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 8), st.integers(1, 20)),
              elements=st.floats(0.0, 1e8, allow_subnormal=False)),
       st.floats(0.0, 1e3),
       st.integers(0, 2**31 - 1))
def test_membership_update_always_gives_a_partition(d2, alpha, seed):
    cardinalities = np.random.default_rng(seed).uniform(0.0, 100.0, d2.shape[0])
    memberships = ca_memberships(d2, cardinalities, alpha, floor=1e-9)
    assert np.all(np.isfinite(memberships)) and memberships.min() >= 0.0
    np.testing.assert_allclose(memberships.sum(axis=0), 1.0, rtol=1e-12)


def test_coincident_prototypes_are_merged_with_their_memberships():
    centers = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0 + 1e-9]])
    memberships = np.array([[0.1, 0.2], [0.2, 0.3], [0.3, 0.1], [0.4, 0.4]])
    merged_centers, merged, kept = merge_coincident(centers, memberships, coincidence=1e-12)
    np.testing.assert_array_equal(kept, [True, True, False, False])
    np.testing.assert_array_equal(merged_centers, centers[:2])
    np.testing.assert_allclose(merged, [[0.4, 0.3], [0.6, 0.7]])


def test_prototypes_converging_onto_duplicated_samples_are_merged():
    X = np.repeat(np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]]), 20, axis=0)
    fitted = RCA(max_clusters=10, random_state=0).fit(X)
    assert fitted.n_clusters_ == 3
    np.testing.assert_allclose(sorted(map(tuple, fitted.centers_.round(6))), [(0, 0), (0, 4), (3, 0)], atol=1e-9)


@pytest.mark.parametrize("n_units, shape", [(25, (5, 5)), (24, (4, 5)), (12, (3, 4)), (10, (3, 3)), (2, (1, 2)),
                                            (1, (1, 1))])
def test_auto_grid_is_the_largest_near_square(n_units, shape):
    assert near_square_grid(n_units) == shape


def test_default_prototypes_come_from_a_5x5_som_and_random_samples_fill_up(three_blobs):
    X, _, _ = three_blobs
    assert RCA(max_iter=1, random_state=0).fit(X).history_[0] == 25
    assert RCA(max_clusters=28, n_random=3, max_iter=1, random_state=0).fit(X).history_[0] == 28
    with pytest.raises(ValueError, match="som_shape 6x5 has more units"):
        RCA(som_shape=(6, 5)).fit(X)


def test_som_units_keep_the_topology_of_a_line():
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(0.0, 10.0, 500), rng.normal(0.0, 0.1, 500)])
    units = som_prototypes(X, (1, 6), rng)
    steps = np.diff(units[:, 0])
    assert np.all(steps > 0) or np.all(steps < 0)
    assert units[:, 0].min() < 2.0 and units[:, 0].max() > 8.0


def test_subsampled_fit_still_finds_the_clusters_and_labels_every_sample(separated_mixture):
    X, _, labels = separated_mixture(3, seed=6)
    fitted = RCA(max_samples=200, random_state=6, **RECOVERING).fit(X)
    assert fitted.n_clusters_ == 3
    assert fitted.memberships_.shape == (len(X), 3)
    np.testing.assert_allclose(fitted.cardinalities_.sum(), 200)
    agreement = max((fitted.labels_[labels == c] == np.bincount(fitted.labels_[labels == c]).argmax()).mean()
                    for c in range(3))
    assert agreement > 0.99


@pytest.mark.parametrize("metric", ["mahalanobis", "gk"])
def test_other_metrics_recover_the_blobs(three_blobs, metric):
    X, _, _ = three_blobs
    fitted = RCA(metric=metric, random_state=0, **RECOVERING).fit(X)
    assert fitted.n_clusters_ == 3
    np.testing.assert_allclose(fitted.predict_memberships(X), fitted.memberships_, atol=1e-9)


def test_explicit_initial_prototypes_are_used(three_blobs):
    X, means, _ = three_blobs
    init = np.vstack([means, means + 0.5])
    fitted = RCA(init=init, **RECOVERING).fit(X)
    assert fitted.history_[0] == 6 and fitted.n_clusters_ == 3
    with pytest.raises(ValueError, match="init has 3 features"):
        RCA(init=np.zeros((4, 3))).fit(X)


def test_same_random_state_gives_identical_results(separated_mixture):
    X, _, _ = separated_mixture(5, seed=8)
    first = RCA(random_state=5).fit(X)
    second = RCA(random_state=5).fit(X)
    np.testing.assert_array_equal(first.centers_, second.centers_)
    np.testing.assert_array_equal(first.memberships_, second.memberships_)
    np.testing.assert_array_equal(first.history_, second.history_)


@pytest.mark.parametrize("params, message", [
    (dict(drop_threshold=100.0), "drop_threshold"),
    (dict(drop_mode="gentle"), "drop_mode must be one of"),
    (dict(tau=0.0), "tau"),
    (dict(n_random=30), "n_random=30 exceeds max_clusters=25"),
    (dict(som_shape=(2, "a")), "som_shape"),
])
def test_invalid_hyper_parameters_are_rejected_with_a_clear_message(three_blobs, params, message):
    X, _, _ = three_blobs
    with pytest.raises(ValueError, match=message):
        RCA(**params).fit(X)
