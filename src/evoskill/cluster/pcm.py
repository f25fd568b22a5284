"""Possibilistic C-Means (Krishnapuram & Keller 1993; thesis 3.1.4) and the thesis's modified,
cluster-extracting variant."""

from dataclasses import dataclass

import numpy as np
from sklearn.utils import check_random_state

from evoskill.blas import single_blas_thread

from ._base import PrototypeClustering
from ._checks import (
    check_choice,
    check_cluster_count,
    check_int,
    check_real,
    check_samples,
    check_tol,
)
from ._distances import METRICS, make_metric, squared_distances
from ._fuzzy import fuzzy_power, possibilistic_memberships, weighted_means
from .fcm import converged, initial_centers, run_fcm

MODES = ("standard", "extract")


class PCM(PrototypeClustering):
    """Possibilistic C-Means: typicalities instead of shared memberships.

    Minimises ``J = sum_ij u_ij^m d2_ij + sum_i eta_i sum_j (1 - u_ij)^m`` without the
    sum-to-one constraint. The bandwidths ``eta_i = K sum_j u_ij^m d2_ij / sum_j u_ij^m``
    come from a preceding FCM run (Krishnapuram & Keller 1993, eq. 9, ``K = bandwidth_scale``),
    which also provides the starting prototypes.

    ``mode="extract"`` is the thesis's remedy for coincident clusters (3.1.4): run PCM to
    convergence, take the densest cluster (largest cardinality ``sum_j u_ij``), remove the
    samples distinctly assigned to it (see :func:`distinct_members`), rerun on the remaining
    samples with one cluster fewer, and repeat for ``n_clusters`` rounds or until no samples
    are left. A round whose densest cluster claims no sample distinctly extracts nothing.

    Parameters
    ----------
    n_clusters : int
    m : float > 1
        Fuzzifier of both the FCM and the PCM runs.
    metric : {"euclidean", "mahalanobis", "gk"}
    mode : {"standard", "extract"}
    bandwidth_scale : float > 0
        ``K`` in the bandwidth estimate.
    margin : float in [0, 1]
        Extract mode: how far a sample's largest typicality must exceed its second largest.
    cutoff : float in [0, 1]
        Extract mode: smallest typicality accepted for removal (the optional threshold).
    max_iter, tol : as in FCM, for every FCM and PCM run.
    init : array of shape (n_clusters, n_features) or None
        Initial prototypes of the FCM run (standard mode only).
    random_state : int, RandomState or None

    Attributes
    ----------
    centers_ : (n_clusters_, n_features)
    memberships_ : (n_samples, n_clusters_) typicalities of the training samples (rows need
        not sum to 1).
    bandwidths_ : (n_clusters_,) ``eta_i``.
    labels_ : index of each sample's largest typicality.
    n_clusters_ : number of clusters found (extract mode may stop early when data run out).
    objective_ : standard mode: ``J`` after each PCM iteration; extract mode: the final ``J``
        of each extraction round.
    n_iter_ : PCM iterations run (summed over rounds in extract mode).
    extraction_labels_ : extract mode only: round in which each sample was removed, -1 if never.
    norm_factors_ : fitted norm, needed for prediction.
    """

    def __init__(self, n_clusters=3, m=1.5, metric="euclidean", mode="standard", bandwidth_scale=1.0,
                 margin=0.1, cutoff=0.0, max_iter=300, tol=1e-6, init=None, random_state=None):
        self.n_clusters = n_clusters
        self.m = m
        self.metric = metric
        self.mode = mode
        self.bandwidth_scale = bandwidth_scale
        self.margin = margin
        self.cutoff = cutoff
        self.max_iter = max_iter
        self.tol = tol
        self.init = init
        self.random_state = random_state

    def fit(self, X, y=None):
        X = check_samples(X)
        n_clusters = check_int(self.n_clusters, "n_clusters", 1)
        check_cluster_count(n_clusters, X.shape[0])
        settings = dict(
            m=check_real(self.m, "m", low=1.0, low_inclusive=False),
            scale=check_real(self.bandwidth_scale, "bandwidth_scale", low=0.0, low_inclusive=False),
            max_iter=check_int(self.max_iter, "max_iter", 1),
            tol=check_tol(self.tol),
        )
        check_choice(self.metric, "metric", METRICS)
        check_choice(self.mode, "mode", MODES)
        margin = check_real(self.margin, "margin", 0.0, 1.0)
        cutoff = check_real(self.cutoff, "cutoff", 0.0, 1.0)
        if self.mode == "extract" and self.init is not None:
            raise ValueError("init is only used with mode='standard'; extract mode seeds every round itself")
        rng = check_random_state(self.random_state)
        with single_blas_thread():
            metric = make_metric(self.metric, X)
            if self.mode == "standard":
                centers = initial_centers(X, n_clusters, self.init, rng)
                run = run_pcm(X, metric, centers, **settings)
                self.centers_, self.bandwidths_ = run.centers, run.bandwidths
                self.norm_factors_ = run.norm_factors
                self.objective_, self.n_iter_ = run.objective, run.n_iter
                typicalities = run.typicalities
            else:
                self._fit_extracting(X, metric, n_clusters, margin, cutoff, rng, settings)
                d2 = squared_distances(X, self.centers_, self.norm_factors_)
                typicalities = possibilistic_memberships(d2, self.bandwidths_, settings["m"])
        self.memberships_ = np.ascontiguousarray(typicalities.T)
        self.labels_ = self.memberships_.argmax(axis=1)
        self.n_clusters_ = len(self.centers_)
        self.n_features_in_ = X.shape[1]
        return self

    def _fit_extracting(self, X, metric, n_clusters, margin, cutoff, rng, settings):
        remaining = np.arange(X.shape[0])
        self.extraction_labels_ = np.full(X.shape[0], -1)
        centers, bandwidths, factors, objective, self.n_iter_ = [], [], [], [], 0
        for round_index in range(n_clusters):
            k = min(n_clusters - round_index, remaining.size)
            if k == 0:
                break
            samples = X[remaining]
            run = run_pcm(samples, metric.subset(remaining), initial_centers(samples, k, None, rng), **settings)
            densest = int(run.typicalities.sum(axis=1).argmax())
            members = distinct_members(run, densest, margin, cutoff)
            self.n_iter_ += run.n_iter
            if not members.any():
                continue
            centers.append(run.centers[densest])
            bandwidths.append(run.bandwidths[densest])
            if run.norm_factors is not None:
                factors.append(run.norm_factors[densest] if run.norm_factors.ndim == 3 else run.norm_factors)
            objective.append(run.objective[-1])
            self.extraction_labels_[remaining[members]] = round_index
            remaining = remaining[~members]
        if not centers:
            raise ValueError(f"no sample was distinctly assigned to any cluster with margin={margin} and "
                             f"cutoff={cutoff}; lower them")
        self.centers_, self.bandwidths_ = np.array(centers), np.array(bandwidths)
        self.objective_ = np.array(objective)
        if not factors:
            self.norm_factors_ = None
        elif self.metric == "gk":
            self.norm_factors_ = np.array(factors)
        else:
            self.norm_factors_ = factors[0]

    def _memberships(self, d2):
        """Typicalities to the fitted prototypes (each in [0, 1], rows need not sum to 1)."""
        return possibilistic_memberships(d2, self.bandwidths_, float(self.m))


@dataclass
class PcmRun:
    """Result of one FCM-then-PCM run (typicalities cluster-major)."""

    centers: np.ndarray
    typicalities: np.ndarray
    bandwidths: np.ndarray
    objective: np.ndarray
    n_iter: int
    norm_factors: np.ndarray | None


def run_pcm(X, metric, centers, m, scale, max_iter, tol):
    """FCM to estimate bandwidths and starting prototypes, then PCM iterations."""
    fcm = run_fcm(X, metric, centers, m, max_iter, tol)
    bandwidths = estimate_bandwidths(fcm.memberships, fcm.distances, m, scale, metric.resolution)
    centers = fcm.centers
    typicalities = possibilistic_memberships(fcm.distances, bandwidths, m)
    objective = np.empty(max_iter)
    for n_iter in range(1, max_iter + 1):
        weights = fuzzy_power(typicalities, m)
        # a prototype whose typicalities all underflow keeps its place: PCM clusters are
        # independent modes, so there is nothing to re-seed it from
        centers, _ = weighted_means(X, weights, centers)
        d2 = metric(centers, weights)
        typicalities = possibilistic_memberships(d2, bandwidths, m)
        objective[n_iter - 1] = pcm_objective(typicalities, d2, bandwidths, m)
        if tol is not None and n_iter > 1 and converged(objective[n_iter - 2], objective[n_iter - 1], tol):
            break
    return PcmRun(centers, typicalities, bandwidths, objective[:n_iter], n_iter, metric.norm_factors)


def estimate_bandwidths(memberships, d2, m, scale, floor):
    """``eta_i = K sum_j u_ij^m d2_ij / sum_j u_ij^m`` (Krishnapuram & Keller 1993, eq. 9),
    floored at the metric's resolution so that a cluster of coincident samples stays usable."""
    weights = fuzzy_power(memberships, m)
    totals = weights.sum(axis=1)
    spread = np.divide(np.einsum("ij,ij->i", weights, d2), totals, out=np.zeros_like(totals), where=totals > 0)
    return np.maximum(scale * spread, floor)


def pcm_objective(typicalities, d2, bandwidths, m):
    weights = fuzzy_power(typicalities, m)
    return float(np.vdot(weights, d2) + bandwidths @ fuzzy_power(1.0 - typicalities, m).sum(axis=1))


def distinct_members(run, cluster, margin, cutoff):
    """Samples distinctly assigned to ``cluster`` (thesis 3.1.4): its typicality is at least
    ``cutoff`` and exceeds every other cluster's by at least ``margin``.

    Clusters whose prototype lies within ``cluster``'s bandwidth (typicality >= 1/2 of the
    prototype itself) are coincident copies of it, the very PCM artefact extraction is meant
    to remove, so they do not compete for its samples.
    """
    own = run.typicalities[cluster]
    factors = run.norm_factors
    if factors is not None and factors.ndim == 3:
        factors = factors[cluster][None]
    to_prototypes = squared_distances(run.centers, run.centers[cluster][None], factors)[0]
    rivals = to_prototypes > run.bandwidths[cluster]
    others = run.typicalities[rivals].max(axis=0) if rivals.any() else np.zeros_like(own)
    return (own - others >= margin) & (own >= cutoff)
