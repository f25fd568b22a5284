import numpy as np
import pytest

from evoskill.cluster import FCM
from evoskill.cluster.validity import (
    davies_bouldin,
    partition_coefficient,
    partition_entropy,
    validity_curve,
    xie_beni,
)

X = np.array([[0.0, 0.0], [0.0, 2.0], [4.0, 0.0], [4.0, 2.0], [10.0, 10.0]])
CENTERS = np.array([[0.0, 1.0], [4.0, 1.0], [10.0, 10.0]])
CRISP = np.eye(3)[[0, 0, 1, 1, 2]]


def test_davies_bouldin_matches_a_hand_computation():
    # S = mean squared distance to the prototype: 1, 1, 0; d01 = 4, d02 = sqrt(181), d12 = sqrt(117)
    r0 = max((1 + 1) / 4, (1 + 0) / np.sqrt(181))
    r1 = max((1 + 1) / 4, (1 + 0) / np.sqrt(117))
    r2 = max((0 + 1) / np.sqrt(181), (0 + 1) / np.sqrt(117))
    assert davies_bouldin(X, CENTERS, CRISP) == pytest.approx((r0 + r1 + r2) / 3, rel=1e-12)


def test_davies_bouldin_hardens_fuzzy_memberships_and_uses_squared_scatter():
    fuzzy = 0.6 * CRISP + 0.2 * (1.0 - CRISP)
    assert davies_bouldin(X, CENTERS, fuzzy) == davies_bouldin(X, CENTERS, CRISP)
    # doubling all coordinates doubles separations but quadruples the (squared) scatter
    assert davies_bouldin(2 * X, 2 * CENTERS, CRISP) == pytest.approx(2 * davies_bouldin(X, CENTERS, CRISP))


def test_davies_bouldin_of_coincident_prototypes_is_infinite_and_one_cluster_is_an_error():
    assert davies_bouldin(X, np.array([[0.0, 1.0], [0.0, 1.0], [10.0, 10.0]]), CRISP) == np.inf
    with pytest.raises(ValueError, match="at least 2 clusters"):
        davies_bouldin(X, CENTERS[:1], np.ones((5, 1)))


def test_xie_beni_matches_a_hand_computation():
    rng = np.random.default_rng(0)
    memberships = rng.dirichlet(np.ones(3), size=5)
    compactness = sum(memberships[j, i] ** 2 * np.sum((X[j] - CENTERS[i]) ** 2) for i in range(3) for j in range(5))
    closest = min(np.sum((CENTERS[i] - CENTERS[k]) ** 2) for i in range(3) for k in range(3) if i != k)
    assert xie_beni(X, CENTERS, memberships) == pytest.approx(compactness / (5 * closest), rel=1e-12)


def test_partition_coefficient_and_entropy_span_crisp_to_uniform():
    uniform = np.full((5, 3), 1.0 / 3.0)
    assert partition_coefficient(CRISP) == pytest.approx(1.0)
    assert partition_coefficient(uniform) == pytest.approx(1.0 / 3.0)
    assert partition_entropy(CRISP) == 0.0
    assert partition_entropy(uniform) == pytest.approx(np.log(3.0))
    memberships = np.array([[0.5, 0.5, 0.0]])
    assert partition_entropy(memberships) == pytest.approx(np.log(2.0))


def test_partition_shapes_are_checked():
    with pytest.raises(ValueError, match="memberships must have shape"):
        davies_bouldin(X, CENTERS, CRISP[:, :2])
    with pytest.raises(ValueError, match="non-negative"):
        partition_coefficient(-CRISP)


def test_curve_sweeps_the_number_of_clusters_and_points_at_the_truth(separated_mixture):
    data, _, _ = separated_mixture(4, seed=2)
    template = FCM(m=1.5, random_state=0)
    curve = validity_curve(data, range(2, 8), estimator=template)
    np.testing.assert_array_equal(curve.n_clusters, np.arange(2, 8))
    assert curve.values.shape == (6,) and np.all(np.isfinite(curve.values))
    assert curve.best() == 4
    assert not hasattr(template, "centers_")  # the template is cloned, never fitted
    fitted = FCM(n_clusters=3, m=1.5, random_state=0).fit(data)
    assert curve.values[1] == pytest.approx(davies_bouldin(data, fitted.centers_, fitted.memberships_))
    assert validity_curve(data, [2, 4, 6], estimator=template, index="partition_coefficient").best() == 4


def test_curve_rejects_unknown_indices():
    with pytest.raises(ValueError, match="index must be one of"):
        validity_curve(X, [2], index="silhouette")
