"""Fuzzy C-Means (Bezdek 1981; thesis 3.1.3) with Euclidean, Mahalanobis and GK norms."""

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import kmeans_plusplus
from sklearn.utils import check_random_state

from evoskill.blas import single_blas_thread

from ._base import PrototypeClustering
from ._checks import (
    check_choice,
    check_cluster_count,
    check_initial_centers,
    check_int,
    check_real,
    check_samples,
    check_tol,
)
from ._distances import METRICS, make_metric
from ._fuzzy import fcm_memberships, fuzzy_power, weighted_means


@dataclass
class FcmResult:
    centers: np.ndarray
    memberships: np.ndarray  # cluster-major, (n_clusters, n_samples)
    distances: np.ndarray  # squared, cluster-major, to ``centers``
    objective: np.ndarray
    n_iter: int
    norm_factors: np.ndarray | None


class FCM(PrototypeClustering):
    """Fuzzy C-Means clustering: minimise ``J = sum_ij u_ij^m d^2(x_i, v_j)`` with rows of U summing to 1.

    Parameters
    ----------
    n_clusters : int
        Number of prototypes.
    m : float > 1
        Fuzzifier (the thesis's fuzzy factor q; it used 1.5).
    metric : {"euclidean", "mahalanobis", "gk"}
        Norm of the distances (thesis 3.1.2); "gk" is Gustafson-Kessel with unit cluster volumes.
    max_iter : int
        Maximum number of prototype updates.
    tol : float or None
        Stop once an iteration improves the objective by at most ``tol`` relative
        (``J_prev - J <= tol * J_prev``). ``None`` runs exactly ``max_iter`` iterations.
    init : array of shape (n_clusters, n_features) or None
        Initial prototypes; ``None`` seeds them with k-means++ drawn from ``random_state``.
    random_state : int, RandomState or None

    Attributes
    ----------
    centers_ : (n_clusters, n_features) prototypes.
    memberships_ : (n_samples, n_clusters) memberships of the training samples to ``centers_``.
    labels_ : (n_samples,) index of each sample's largest membership.
    objective_ : (n_iter_,) ``J`` after each iteration (memberships updated for the new prototypes).
    n_iter_ : number of iterations run.
    norm_factors_ : fitted norm (see ``evoskill.cluster._distances``), needed for prediction.

    A cluster whose memberships all underflow to zero is re-seeded at the training sample
    worst represented by the other prototypes, so no prototype is ever NaN.
    """

    def __init__(self, n_clusters=3, m=1.5, metric="euclidean", max_iter=300, tol=1e-6, init=None,
                 random_state=None):
        self.n_clusters = n_clusters
        self.m = m
        self.metric = metric
        self.max_iter = max_iter
        self.tol = tol
        self.init = init
        self.random_state = random_state

    def fit(self, X, y=None):
        X = check_samples(X)
        n_clusters = check_int(self.n_clusters, "n_clusters", 1)
        check_cluster_count(n_clusters, X.shape[0])
        m = check_real(self.m, "m", low=1.0, low_inclusive=False)
        check_choice(self.metric, "metric", METRICS)
        max_iter = check_int(self.max_iter, "max_iter", 1)
        tol = check_tol(self.tol)
        with single_blas_thread():
            centers = initial_centers(X, n_clusters, self.init, check_random_state(self.random_state))
            result = run_fcm(X, make_metric(self.metric, X), centers, m, max_iter, tol)
        self.centers_ = result.centers
        self.memberships_ = np.ascontiguousarray(result.memberships.T)
        self.labels_ = self.memberships_.argmax(axis=1)
        self.objective_ = result.objective
        self.n_iter_ = result.n_iter
        self.norm_factors_ = result.norm_factors
        self.n_features_in_ = X.shape[1]
        return self

    def _memberships(self, d2):
        """FCM memberships with the fitted fuzzifier (rows of the result sum to 1)."""
        return fcm_memberships(d2, float(self.m))


def initial_centers(X, n_clusters, init, rng):
    """Validated ``init`` or k-means++ seeds (Arthur & Vassilvitskii 2007)."""
    if init is not None:
        return check_initial_centers(init, n_clusters, X.shape[1]).copy()
    centers, _ = kmeans_plusplus(X, n_clusters, random_state=rng)
    return centers


def run_fcm(X, metric, centers, m, max_iter, tol):
    """Alternate prototype and membership updates (thesis 3.1.3) from the given prototypes.

    Stops when the objective improves by at most ``tol`` relative (never when ``tol`` is None).
    Returns memberships cluster-major, (n_clusters, n_samples).
    """
    d2 = metric(centers)
    memberships = fcm_memberships(d2, m)
    weights = fuzzy_power(memberships, m)
    objective = np.empty(max_iter)
    for n_iter in range(1, max_iter + 1):
        centers, empty = weighted_means(X, weights, centers)
        if empty.any():
            centers[empty] = X[worst_represented(d2, int(empty.sum()))]
        d2 = metric(centers, weights, out=d2)
        fcm_memberships(d2, m, out=memberships)
        fuzzy_power(memberships, m, out=weights)
        objective[n_iter - 1] = np.vdot(weights, d2)
        if tol is not None and n_iter > 1 and converged(objective[n_iter - 2], objective[n_iter - 1], tol):
            break
    return FcmResult(centers, memberships, d2, objective[:n_iter], n_iter, metric.norm_factors)


def converged(previous, current, tol):
    """The objective improved by at most ``tol`` relative (or got worse)."""
    return previous - current <= tol * previous


def worst_represented(d2, count):
    """Indices of the ``count`` samples farthest from their nearest prototype."""
    nearest = d2.min(axis=0)
    return np.argsort(nearest, kind="stable")[::-1][:count]
