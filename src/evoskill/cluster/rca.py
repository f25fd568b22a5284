"""Competitive agglomeration (Frigui & Krishnapuram 1997), the thesis's RCA (3.1.5).

Starts from many prototypes and lets clusters compete for samples: the FCM (m = 2)
memberships get a bias towards clusters of above-average cardinality, so weak clusters
shrink and are dropped, and the number of clusters is found while the algorithm runs.
"""

from dataclasses import dataclass

import numpy as np
from sklearn.utils import check_random_state

from evoskill.blas import single_blas_thread
from evoskill.validation import Integer, Options, Real, validate_parameters

from ._base import PrototypeClustering
from ._checks import check_cluster_count, check_int, check_samples
from ._distances import _RESOLUTION, METRICS, make_metric, mean_squared_spread, squared_distances
from ._fuzzy import fcm_memberships, weighted_means
from .som import near_square_grid, som_prototypes

DROP_MODES = ("harsh", "soft")


class RCA(PrototypeClustering):
    """Competitive agglomeration: FCM plus a competition term that finds the number of clusters.

    Objective (Frigui & Krishnapuram 1997, eq. 3), with rows of U summing to 1::

        J = sum_ij u_ij^2 d2_ij - alpha sum_i N_i^2,   N_i = sum_j u_ij.

    Each iteration (their section 3): prototypes ``v_i = sum_j u_ij^2 x_j / sum_j u_ij^2``; then

        alpha(k) = eta(k) * sum_ij u_ij^2 d2_ij / sum_i N_i^2          (eq. 21, previous U)
        u_ij = u_ij^FCM + alpha / d2_ij * (N_i - Gamma_j)               (eq. 11)
        Gamma_j = sum_i N_i / d2_ij / sum_i 1 / d2_ij                   (weighted mean cardinality)

    with the learning rate ``eta(k) = eta0 * exp(-|k - k0| / tau)`` (Frigui & Krishnapuram
    1999, RCA eq. 18; the thesis's defaults eta0 = 1, k0 = 5, tau = 10): competition ramps up
    over the ``k0`` warm-up iterations, peaks, then decays so that the algorithm settles into FCM.

    ``eta0`` decides how far agglomeration goes. Two prototypes sharing one of K clusters
    among C prototypes split apart only while roughly ``eta * C / (2 K) > 1``, so the thesis's
    eta0 = 1 typically stops at about twice the true number of clusters on well-separated
    blobs, where eta0 = 5 recovers it; on 25-D trajectories with trails between the states,
    though, eta0 >= 3 can merge everything into one cluster (measured with benchmarks/bench_cluster.py data).

    The bias can push memberships outside [0, 1]; as in the authors' implementation negative
    values are clipped to 0 and every sample's memberships are rescaled to sum to 1 (the bias
    sums to zero over clusters, so only clipping changes the row sum, and the largest
    cluster's membership never goes negative). After each update a cluster is dropped when its
    share of the current total cardinality ``100 * N_i / sum_k N_k`` falls below
    ``drop_threshold`` percent: at once in ``"harsh"`` mode, or once it stayed below for more
    than ``grace_iterations`` consecutive iterations in ``"soft"`` mode (thesis 3.1.5). Clusters
    with zero cardinality are always dropped; the largest cluster never is.

    Initial prototypes (thesis 3.1.5): the units of a seeded batch SOM (``som_shape``; "auto"
    is the largest near-square grid within ``max_clusters - n_random`` units, 5 x 5 for 25)
    plus randomly chosen samples to make up ``max_clusters``. Coincident prototypes (at the
    start, or when several converge onto the same duplicated samples) are merged, adding up
    their memberships, since identical prototypes can never out-compete each other.

    Parameters
    ----------
    max_clusters : int
        Number of initial prototypes.
    drop_threshold : float in [0, 100)
        Minimum relative cardinality in percent.
    drop_mode : {"harsh", "soft"}
    grace_iterations : int
        Soft mode: iterations a weak cluster may stay weak before it is dropped.
    eta0, k0, tau : learning-rate schedule (see above).
    metric : {"euclidean", "mahalanobis", "gk"}
    max_iter : int
    tol : float or None
        Converged ("until the prototypes stabilise", Frigui & Krishnapuram 1997) when, past
        the warm-up and with no cluster dropped or merged, no prototype moved by more than
        ``tol`` times the data's RMS distance to their mean. ``None`` runs ``max_iter``
        iterations.
    som_shape : "auto" or (rows, cols)
    n_random : int
        Prototypes reserved for randomly chosen samples.
    max_samples : int or None
        Fit on a seeded random subsample of at most this many samples (memberships of all
        samples are computed at the end). Speeds up repeated fits on large data.
    init : array of shape (n_prototypes, n_features) or None
        Initial prototypes instead of SOM + random samples.
    random_state : int, RandomState or None

    Attributes
    ----------
    n_clusters_ : number of clusters found.
    centers_ : (n_clusters_, n_features)
    memberships_ : (n_samples, n_clusters_) FCM (m = 2) memberships to the final prototypes,
        the partition CA converges to as alpha decays; equal to ``predict_memberships(X)``.
    labels_ : index of each sample's largest membership.
    cardinalities_ : (n_clusters_,) final ``N_i`` over the samples the fit used.
    history_ : number of clusters at the start and after each iteration.
    alphas_ : alpha used in each iteration.
    n_iter_ : iterations run.
    norm_factors_ : fitted norm, needed for prediction.
    """

    def __init__(self, max_clusters=25, drop_threshold=2.0, drop_mode="harsh", grace_iterations=3,
                 eta0=1.0, k0=5, tau=10.0, metric="euclidean", max_iter=100, tol=1e-3, som_shape="auto",
                 n_random=0, max_samples=None, init=None, random_state=None):
        self.max_clusters = max_clusters
        self.drop_threshold = drop_threshold
        self.drop_mode = drop_mode
        self.grace_iterations = grace_iterations
        self.eta0 = eta0
        self.k0 = k0
        self.tau = tau
        self.metric = metric
        self.max_iter = max_iter
        self.tol = tol
        self.som_shape = som_shape
        self.n_random = n_random
        self.max_samples = max_samples
        self.init = init
        self.random_state = random_state

    parameter_constraints = {
        "max_clusters": Integer(1),
        "drop_threshold": Real(0.0, 100.0, high_inclusive=False),
        "drop_mode": Options(DROP_MODES),
        "grace_iterations": Integer(0),
        "eta0": Real(low=0.0),
        "k0": Integer(0),
        "tau": Real(low=0.0, low_inclusive=False),
        "metric": Options(METRICS),
        "max_iter": Integer(1),
        "tol": Real(low=0.0, low_inclusive=False, optional=True),
        "n_random": Integer(0),
        "max_samples": Integer(1, optional=True),
    }

    def fit(self, X, y=None):
        X = check_samples(X)
        validate_parameters(self.parameter_constraints, self.get_params())
        schedule = Schedule(eta0=float(self.eta0), k0=int(self.k0), tau=float(self.tau))
        dropping = DropRule(
            threshold=float(self.drop_threshold), mode=self.drop_mode, grace=int(self.grace_iterations)
        )
        max_iter = int(self.max_iter)
        tol = None if self.tol is None else float(self.tol)
        rng = check_random_state(self.random_state)
        samples = self._training_samples(X, rng)
        with single_blas_thread():
            prototypes = self._initial_prototypes(samples, rng)
            metric = make_metric(self.metric, samples)
            run = run_ca(samples, metric, prototypes, schedule, dropping, max_iter, tol,
                         mean_squared_spread(samples))
            d2 = squared_distances(X, run.centers, run.norm_factors)
            self.memberships_ = np.ascontiguousarray(fcm_memberships(d2, 2.0).T)
        self.centers_ = run.centers
        self.n_clusters_ = len(run.centers)
        self.cardinalities_ = run.cardinalities
        self.history_ = run.history
        self.alphas_ = run.alphas
        self.n_iter_ = len(run.alphas)
        self.norm_factors_ = run.norm_factors
        self.labels_ = self.memberships_.argmax(axis=1)
        self.n_features_in_ = X.shape[1]
        return self

    def _training_samples(self, X, rng):
        if self.max_samples is None:
            return X
        max_samples = int(self.max_samples)
        if X.shape[0] <= max_samples:
            return X
        return X[np.sort(rng.choice(X.shape[0], max_samples, replace=False))]

    def _initial_prototypes(self, X, rng):
        if self.init is not None:
            prototypes = check_samples(self.init, "init")
            if prototypes.shape[1] != X.shape[1]:
                raise ValueError(f"init has {prototypes.shape[1]} features, X has {X.shape[1]}")
            check_cluster_count(prototypes.shape[0], X.shape[0], "the number of init prototypes")
            prototypes = prototypes.copy()
        else:
            max_clusters = check_int(self.max_clusters, "max_clusters", 1)
            check_cluster_count(max_clusters, X.shape[0], "max_clusters")
            n_random = check_int(self.n_random, "n_random", 0)
            if n_random > max_clusters:
                raise ValueError(f"n_random={n_random} exceeds max_clusters={max_clusters}")
            shape = self._grid_shape(max_clusters - n_random)
            units = som_prototypes(X, shape, rng) if shape[0] * shape[1] > 0 else np.empty((0, X.shape[1]))
            extra = X[np.sort(rng.choice(X.shape[0], max_clusters - len(units), replace=False))]
            prototypes = np.vstack([units, extra])
        return prototypes

    def _grid_shape(self, n_units):
        if isinstance(self.som_shape, str) and self.som_shape == "auto":
            return near_square_grid(n_units)
        try:
            rows, cols = (check_int(size, "som_shape entries", 1) for size in self.som_shape)
        except (TypeError, ValueError):
            raise ValueError(
                f"som_shape must be 'auto' or a pair of positive integers, got {self.som_shape!r}") from None
        if rows * cols > n_units:
            raise ValueError(f"som_shape {rows}x{cols} has more units than max_clusters - n_random = {n_units}")
        return rows, cols

    def _memberships(self, d2):
        """FCM (m = 2) memberships to the fitted prototypes (rows of the result sum to 1)."""
        return fcm_memberships(d2, 2.0)


@dataclass(frozen=True)
class Schedule:
    """Learning rate ``eta(k) = eta0 * exp(-|k - k0| / tau)``."""

    eta0: float
    k0: int
    tau: float

    def __call__(self, k):
        return self.eta0 * np.exp(-abs(k - self.k0) / self.tau)


@dataclass(frozen=True)
class DropRule:
    threshold: float
    mode: str
    grace: int

    def keep(self, cardinalities, strikes):
        """Mask of clusters that survive; updates the soft mode's consecutive-weak counts."""
        weak = 100.0 * cardinalities < self.threshold * cardinalities.sum()
        weak[cardinalities.argmax()] = False
        strikes[:] = np.where(weak, strikes + 1, 0)
        drop = weak if self.mode == "harsh" else strikes > self.grace
        return ~drop & (cardinalities > 0.0)


@dataclass
class CaRun:
    centers: np.ndarray
    cardinalities: np.ndarray
    history: np.ndarray
    alphas: np.ndarray
    norm_factors: np.ndarray | None


def run_ca(X, metric, centers, schedule, dropping, max_iter, tol, spread):
    """Competitive agglomeration iterations (Frigui & Krishnapuram 1997, section 3).

    ``spread`` is the data's mean squared distance to their mean: prototypes closer than
    ``1e-12 * spread`` (squared) are merged, and the run has converged when no prototype moved
    more than ``tol * sqrt(spread)``. The n_clusters x n_samples matrices live in buffers sized
    for the initial prototypes and shrink (as leading-row views) when clusters go.
    """
    n_samples = X.shape[0]
    memory = np.empty((4, len(centers), n_samples))
    memberships_buffer, weights_buffer, distances_buffer, scratch_buffer = memory
    coincidence, settled = _RESOLUTION * spread, (tol**2 * spread if tol is not None else -1.0)

    d2 = metric(centers, out=distances_buffer)
    memberships = fcm_memberships(d2, 2.0, out=memberships_buffer)
    centers, merged_memberships, _ = merge_coincident(centers, memberships, coincidence)
    memberships = _store(memberships_buffer, merged_memberships)
    cardinalities = memberships.sum(axis=1)
    strikes = np.zeros(len(centers), dtype=int)
    history, alphas = [len(centers)], []
    for k in range(max_iter):
        count = len(centers)
        weights = np.multiply(memberships, memberships, out=weights_buffer[:count])
        previous = centers
        centers, _ = weighted_means(X, weights, previous)
        shift = ((centers - previous) ** 2).sum(axis=1).max()
        centers, merged_memberships, kept = merge_coincident(centers, memberships, coincidence)
        merged = not kept.all()
        if merged:
            count = len(centers)
            memberships = _store(memberships_buffer, merged_memberships)
            weights = np.multiply(memberships, memberships, out=weights_buffer[:count])
            cardinalities, strikes = memberships.sum(axis=1), strikes[kept]
        d2 = metric(centers, weights, out=distances_buffer[:count])
        alpha = schedule(k) * np.vdot(weights, d2) / (cardinalities @ cardinalities)
        memberships = ca_memberships(d2, cardinalities, alpha, metric.resolution,
                                     out=memberships_buffer[:count], scratch=scratch_buffer[:count])
        cardinalities = memberships.sum(axis=1)
        keep = dropping.keep(cardinalities, strikes)
        dropped = not keep.all()
        if dropped:
            centers, strikes = centers[keep], strikes[keep]
            memberships = _store(memberships_buffer, renormalised(memberships[keep], d2[keep]))
            cardinalities = memberships.sum(axis=1)
        history.append(len(centers))
        alphas.append(alpha)
        if not (merged or dropped) and k >= schedule.k0 and shift <= settled:
            break
    return CaRun(centers, cardinalities, np.array(history), np.array(alphas), metric.norm_factors)


def _store(buffer, rows):
    """Copy ``rows`` into the leading rows of ``buffer`` and return that view."""
    view = buffer[: len(rows)]
    view[...] = rows
    return view


def ca_memberships(d2, cardinalities, alpha, floor, out=None, scratch=None):
    """``u = u^FCM + alpha / d2 * (N - Gamma)``, clipped at 0 and rescaled to sum to 1 per sample.

    Evaluated as ``u_ij = (1/d2_ij) * (alpha N_i + 1/sum_k(1/d2_kj) - alpha Gamma_j)``, one
    pass instead of four. ``d2`` is floored at the metric's resolution so the reciprocals stay
    finite for samples on a prototype. Should clipping leave a sample without membership (only
    possible through rounding), it keeps its FCM memberships.
    """
    inverse = np.reciprocal(np.maximum(d2, floor, out=scratch), out=scratch)
    total = inverse.sum(axis=0)
    gamma = (cardinalities @ inverse) / total
    memberships = np.add.outer(alpha * cardinalities, 1.0 / total - alpha * gamma, out=out)
    memberships *= inverse
    np.maximum(memberships, 0.0, out=memberships)
    sums = memberships.sum(axis=0)
    starved = ~(sums > 0.0)
    if starved.any():
        memberships[:, starved] = inverse[:, starved] / total[starved]
        sums[starved] = 1.0
    memberships /= sums
    return memberships


def renormalised(memberships, d2):
    """Rescale memberships after clusters were dropped; samples left without any membership
    get FCM (m = 2) memberships to the remaining prototypes."""
    sums = memberships.sum(axis=0)
    starved = ~(sums > 0.0)
    if starved.any():
        memberships[:, starved] = fcm_memberships(d2[:, starved], 2.0)
        sums[starved] = 1.0
    return memberships / sums


def merge_coincident(centers, memberships, coincidence):
    """Merge each prototype into the first one within ``coincidence`` of it, adding memberships.

    Returns the remaining prototypes, their memberships and the mask of kept prototypes.
    """
    close = ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1) <= coincidence
    target = close.argmax(axis=1)
    kept = target == np.arange(len(centers))
    if kept.all():
        return centers, memberships, kept
    merge = np.zeros((int(kept.sum()), len(centers)))
    merge[np.cumsum(kept)[target] - 1, np.arange(len(centers))] = 1.0
    return centers[kept], merge @ memberships, kept
