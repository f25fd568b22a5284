"""Squared distances between samples and prototypes (thesis 3.1.2 dissimilarity measures).

A metric object is built once per fit from the training samples and then asked, every
iteration, for the squared distances to the current prototypes. Internally every matrix is
cluster-major, shape (n_clusters, n_samples): reductions over clusters then run along
contiguous rows, which is several times faster than along a short last axis.

Every norm is a quadratic form ``(x - v)^T A (x - v)`` with ``A = L L^T``; the fitted
factors ``L`` (``norm_factors_`` on the estimators) are all that prediction needs:

- ``"euclidean"``: ``A = I``, factors ``None``;
- ``"mahalanobis"``: one ``A`` = inverse covariance of the training data, factor of shape
  (n_features, rank) (a pseudo-inverse: directions without variance are ignored);
- ``"gk"``: Gustafson-Kessel, one ``A_i = det(F_i)^(1/d) F_i^-1`` per cluster from its fuzzy
  covariance ``F_i`` within the subspace the data span (rank r), factors of shape
  (n_clusters, n_features, r).
"""

import copy

import numpy as np

METRICS = ("euclidean", "mahalanobis", "gk")

# Squared distances are clipped below at the smallest normal float, so ratios of distances
# and their reciprocals are always defined (a sample on a prototype is at distance FLOOR).
FLOOR = np.finfo(np.float64).tiny
# Squared distances below this fraction of the data's mean squared spread count as zero: the
# BLAS identity ||x||^2 - 2 x.v + ||v||^2 is only accurate to about 1e-15 of that scale anyway.
_RESOLUTION = 1e-12
# Largest eigenvalue ratio allowed in a GK covariance (Babuska, van der Veen & Kaymak 2002).
_MAX_CONDITION = 1e15


def squared_euclidean(X, centers):
    """``||x - v||^2`` as (n_clusters, n_samples) through the BLAS identity, clipped at FLOOR."""
    d2 = centers @ (-2.0 * X.T)
    d2 += np.einsum("ij,ij->i", X, X)[None, :]
    d2 += np.einsum("ij,ij->i", centers, centers)[:, None]
    return np.maximum(d2, FLOOR, out=d2)


def squared_distances(X, centers, norm_factors=None):
    """(n_clusters, n_samples) squared distances of new samples to fitted prototypes."""
    offset = centers.mean(axis=0)
    Xc, Cc = X - offset, centers - offset
    if norm_factors is None:
        return squared_euclidean(Xc, Cc)
    if norm_factors.ndim == 2:
        return squared_euclidean(Xc @ norm_factors, Cc @ norm_factors)
    d2 = np.stack([_quadratic_form(Xc - Cc[i], factor) for i, factor in enumerate(norm_factors)])
    return np.maximum(d2, FLOOR, out=d2)


def _quadratic_form(diff, factor):
    projected = diff @ factor
    return np.einsum("ij,ij->i", projected, projected)


def mean_squared_spread(X):
    """Mean squared Euclidean distance of the samples to their mean, or 1 if they all coincide
    (any positive scale keeps the thresholds derived from it well defined)."""
    spread = float(((X - X.mean(axis=0)) ** 2).sum(axis=1).mean())
    return spread if spread > 0.0 else 1.0


def make_metric(name, X):
    return {"euclidean": Euclidean, "mahalanobis": Mahalanobis, "gk": GustafsonKessel}[name](X)


class Euclidean:
    """Squared Euclidean distances to the training samples.

    The samples are centred once (less cancellation in the BLAS identity) and stored
    augmented as rows ``[x, 1, ||x||^2]`` so that one matrix product with prototype rows
    ``[-2 v, ||v||^2, 1]`` yields every ``||x||^2 - 2 x.v + ||v||^2`` in a single pass.
    """

    def __init__(self, X):
        self.norm_factors = None
        self._set_samples(X)

    def _set_samples(self, samples):
        self.offset = samples.mean(axis=0)
        self.samples = samples - self.offset
        n_samples, n_features = self.samples.shape
        self._augmented = np.empty((n_features + 2, n_samples))
        self._augmented[:n_features] = self.samples.T
        self._augmented[n_features] = 1.0
        self._augmented[n_features + 1] = np.einsum("ij,ij->i", self.samples, self.samples)
        spread = float(self._augmented[n_features + 1].mean())
        self.resolution = _RESOLUTION * (spread if spread > 0.0 else 1.0)

    def __call__(self, centers, weights=None, out=None):
        """(n_clusters, n_samples) squared distances; ``weights`` (u^m, same shape) only matter for GK."""
        return self._from_centred(centers - self.offset, out)

    def _from_centred(self, centred_centers, out):
        augmented_centers = np.hstack([-2.0 * centred_centers,
                                       np.einsum("ij,ij->i", centred_centers, centred_centers)[:, None],
                                       np.ones((len(centred_centers), 1))])
        d2 = np.matmul(augmented_centers, self._augmented, out=out)
        return np.maximum(d2, FLOOR, out=d2)

    def subset(self, rows):
        """The same norm restricted to some training samples (used by the modified PCM)."""
        metric = copy.copy(self)
        metric._set_samples(self.samples[rows] + self.offset)
        return metric


class Mahalanobis(Euclidean):
    """Squared Mahalanobis distances under the training data's covariance (thesis 3.1.2 MD).

    Distances are Euclidean between whitened samples ``x L``; the norm is kept when the
    metric is restricted to a subset of the samples.
    """

    def __init__(self, X):
        centred = X - X.mean(axis=0)
        self.norm_factors = _whitening_factor(centred.T @ centred / X.shape[0])
        self._set_samples(X @ self.norm_factors)

    def __call__(self, centers, weights=None, out=None):
        return self._from_centred(centers @ self.norm_factors - self.offset, out)


class GustafsonKessel(Euclidean):
    """Per-cluster norms from fuzzy covariances (Gustafson & Kessel 1979, cluster volume 1).

    Works in the subspace the training data span, so a feature without variance (a constant
    channel) neither distorts the volume normalisation nor the distances. Without weights
    (the first membership computation) the distances are Euclidean.
    """

    def __init__(self, X):
        centred = X - X.mean(axis=0)
        self._basis = _spanned_basis(centred.T @ centred / X.shape[0])
        self.norm_factors = None
        self._set_samples(X @ self._basis)

    def __call__(self, centers, weights=None, out=None):
        centred_centers = centers @ self._basis - self.offset
        if weights is None:
            self.norm_factors = None
            return self._from_centred(centred_centers, out)
        n_clusters, n_dims = centred_centers.shape
        d2 = np.empty((n_clusters, self.samples.shape[0])) if out is None else out
        self.norm_factors = np.empty((n_clusters, self._basis.shape[0], n_dims))
        # each cluster has its own norm matrix, so this loop over clusters is inherent to GK
        for i in range(n_clusters):
            diff = self.samples - centred_centers[i]
            total = weights[i].sum()
            if total > 0.0:
                covariance = (diff * weights[i, :, None]).T @ diff / total
            else:
                covariance = np.zeros((n_dims, n_dims))
            factor = _gk_factor(covariance)
            self.norm_factors[i] = self._basis @ factor
            d2[i] = _quadratic_form(diff, factor)
        return np.maximum(d2, FLOOR, out=d2)


def _spanned_basis(covariance):
    """Orthonormal basis (n_features, rank) of the directions in which the data vary."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    return eigenvectors[:, eigenvalues > _null_cutoff(eigenvalues)]


def _null_cutoff(eigenvalues):
    """numpy's pinv cut-off: eigenvalues below it are rounding noise."""
    return max(eigenvalues[-1], 0.0) * len(eigenvalues) * np.finfo(np.float64).eps


def _whitening_factor(covariance):
    """``L`` with ``L L^T`` = pseudo-inverse of ``covariance`` (numpy's pinv cut-off)."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    keep = eigenvalues > _null_cutoff(eigenvalues)
    return eigenvectors[:, keep] / np.sqrt(eigenvalues[keep])


def _gk_factor(covariance):
    """``L`` with ``L L^T = det(F)^(1/d) F^-1`` after capping the condition number of ``F``."""
    if covariance.size == 0:
        return np.eye(0)
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    largest = eigenvalues[-1]
    if not largest > 0.0:
        # a cluster without spread (a single point or coincident points) has no shape: use I
        return np.eye(covariance.shape[0])
    eigenvalues = np.maximum(eigenvalues, largest / _MAX_CONDITION)
    volume = np.exp(np.mean(np.log(eigenvalues)))
    return eigenvectors * np.sqrt(volume / eigenvalues)
