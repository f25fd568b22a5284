"""Cluster validity indices (thesis 3.1.6) and a sweep over the number of clusters.

Every index takes samples ``X`` (n_samples, n_features), prototypes ``centers``
(n_clusters, n_features) and memberships (n_samples, n_clusters), as the estimators'
``centers_`` and ``memberships_``; crisp indices harden memberships by their largest entry.
"""

from dataclasses import dataclass

import numpy as np
from scipy.special import entr
from sklearn.base import clone

from ._checks import check_int, check_samples
from ._distances import squared_euclidean
from .fcm import FCM


def davies_bouldin(X, centers, memberships):
    """Davies-Bouldin index exactly as the thesis defines it (3.1.6); lower is better.

    ``DB = 1/c sum_i max_{j != i} (S_i + S_j) / d_ij`` with the scatter
    ``S_i = 1/|A_i| sum_{x in A_i} ||x - v_i||^2`` (the mean *squared* distance of the crisp
    members ``A_i`` to the prototype) and the separation ``d_ij = ||v_i - v_j||`` between
    prototypes (not between member sets, because of the trails of samples between clusters).
    A cluster without members has scatter 0. Coincident prototypes give ``inf``.
    """
    X, centers, memberships = _check_partition(X, centers, memberships)
    if len(centers) < 2:
        raise ValueError("the Davies-Bouldin index needs at least 2 clusters")
    labels = memberships.argmax(axis=1)
    offsets = X - centers[labels]
    d2 = np.einsum("ij,ij->i", offsets, offsets)
    counts = np.bincount(labels, minlength=len(centers))
    scatter = np.bincount(labels, weights=d2, minlength=len(centers))
    scatter = np.divide(scatter, counts, out=np.zeros_like(scatter), where=counts > 0)
    separation = np.sqrt(_pairwise_squared(centers))
    spread = scatter[:, None] + scatter[None, :]
    ratios = np.divide(spread, separation, out=np.full_like(spread, np.inf), where=separation > 0.0)
    np.fill_diagonal(ratios, -np.inf)
    return float(ratios.max(axis=1).mean())


def xie_beni(X, centers, memberships, m=2.0):
    """Xie-Beni index ``sum_ij u_ij^m ||x_j - v_i||^2 / (n min_{i != k} ||v_i - v_k||^2)``; lower is better."""
    X, centers, memberships = _check_partition(X, centers, memberships)
    if len(centers) < 2:
        raise ValueError("the Xie-Beni index needs at least 2 clusters")
    compactness = float(np.vdot(memberships.T**m, squared_euclidean(X, centers)))
    separation = _pairwise_squared(centers)
    np.fill_diagonal(separation, np.inf)
    closest = separation.min()
    return compactness / (X.shape[0] * closest) if closest > 0.0 else np.inf


def partition_coefficient(memberships):
    """Bezdek's partition coefficient ``1/n sum_ij u_ij^2``, in [1/c, 1]; higher is crisper."""
    memberships = _check_memberships(memberships)
    return float(np.vdot(memberships, memberships) / memberships.shape[0])


def partition_entropy(memberships):
    """Bezdek's partition entropy ``-1/n sum_ij u_ij ln u_ij`` (0 ln 0 = 0), in [0, ln c]; lower is crisper."""
    memberships = _check_memberships(memberships)
    return float(entr(memberships).sum() / memberships.shape[0])


INDICES = {
    "davies_bouldin": davies_bouldin,
    "xie_beni": xie_beni,
    "partition_coefficient": lambda X, centers, memberships: partition_coefficient(memberships),
    "partition_entropy": lambda X, centers, memberships: partition_entropy(memberships),
}


@dataclass(frozen=True)
class ValidityCurve:
    """Index value per number of clusters, as returned by :func:`validity_curve`."""

    index: str
    n_clusters: np.ndarray
    values: np.ndarray

    def best(self):
        """Number of clusters with the best value (lowest, highest for the partition coefficient)."""
        pick = np.argmax if self.index == "partition_coefficient" else np.argmin
        return int(self.n_clusters[pick(self.values)])


def validity_curve(X, n_clusters, estimator=None, index="davies_bouldin"):
    """Fit ``estimator`` (default ``FCM()``) once per number of clusters and evaluate ``index``.

    ``estimator`` is cloned and given each ``n_clusters`` through ``set_params``, so its other
    settings (``m``, ``metric``, ``random_state``...) apply to every fit.
    """
    if index not in INDICES:
        raise ValueError(f"index must be one of {', '.join(map(repr, INDICES))}, got {index!r}")
    X = check_samples(X)
    counts = np.array([check_int(c, "n_clusters entries", 1) for c in n_clusters])
    if counts.size == 0:
        raise ValueError("n_clusters must list at least one number of clusters")
    template = FCM() if estimator is None else estimator
    values = np.empty(counts.size)
    for i, count in enumerate(counts):
        fitted = clone(template).set_params(n_clusters=int(count)).fit(X)
        values[i] = INDICES[index](X, fitted.centers_, fitted.memberships_)
    return ValidityCurve(index, counts, values)


def _pairwise_squared(centers):
    """Exact (zero for coincident prototypes) squared distances between prototypes."""
    return ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1)


def _check_memberships(memberships):
    memberships = check_samples(memberships, "memberships")
    if (memberships < 0.0).any():
        raise ValueError("memberships must be non-negative")
    return memberships


def _check_partition(X, centers, memberships):
    X = check_samples(X)
    centers = check_samples(centers, "centers")
    memberships = _check_memberships(memberships)
    if centers.shape[1] != X.shape[1]:
        raise ValueError(f"centers have {centers.shape[1]} features, X has {X.shape[1]}")
    if memberships.shape != (X.shape[0], centers.shape[0]):
        raise ValueError(f"memberships must have shape (n_samples, n_clusters) = {(X.shape[0], centers.shape[0])}, "
                         f"got {memberships.shape}")
    return X, centers, memberships
