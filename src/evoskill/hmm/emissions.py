"""Gaussian (mixture) emission densities and their Baum-Welch re-estimation.

Components are indexed state-major, ``c = state * n_mix + mix``, and every array carries a
leading restart axis K.  Covariance parameters per component:

* ``"diag"``: variances (K, C, D)
* ``"full"``: matrices (K, C, D, D)
* ``"spherical"``: one variance (K, C)

The M-step maximises the expected complete log-likelihood subject to every covariance
eigenvalue being at least ``min_covar``: for a Gaussian that constrained maximiser is the
sample covariance with its eigenvalues clipped at the floor (for diagonal and spherical models,
the variances clipped).  Being an exact constrained maximiser, it keeps EM monotone.

With the compiled kernels, single-Gaussian states are computed straight from the samples
(:func:`compiled_from_samples`); the products with the grid's design below are the numpy
path, and serve mixtures.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from . import kernels
from .kernels import last_axis_max, last_axis_sum

COVARIANCE_TYPES = ("diag", "full", "spherical")
LOG_2PI = np.log(2.0 * np.pi)
# On the numpy path (and for mixtures), full covariances of at most this many features use a
# design holding every product x_d x_e (D (D + 1) / 2 columns); beyond, the whitened products
# below are faster.
MAX_PRODUCT_FEATURES = 16


def design_products(kind, n_features):
    """Whether the grid's design should hold every feature product (see make_grid)."""
    return kind == "full" and n_features <= MAX_PRODUCT_FEATURES


def log_density(grid, means, covars, kind, out=None):
    """Log N(x_t; mu_c, Sigma_c) for all samples of the grid and all components: (K, n, C).

    ``out`` is an optional (K, n, C) array to fill.
    """
    K, C, D = means.shape
    if out is None:
        out = np.empty((K, grid.X.shape[0], C))
    if kind == "full" and not grid.products:
        return _log_density_full(grid.X, means, covars, out)
    # -0.5 (x - mu)^T Sigma^-1 (x - mu) + const is linear in the design: one product.
    coefficients = np.ascontiguousarray(
        _design_coefficients(grid.pairs, means, covars, kind).transpose(0, 2, 1))
    for rows in _design_chunks(grid.design):
        np.matmul(grid.design[rows], coefficients, out=out[:, rows])
    return out


def compiled_from_samples(n_mix):
    """The compiled kernels when they compute the emissions and their moments straight from
    the samples (single-Gaussian states of any covariance type), else None."""
    fast = kernels.compiled()
    return fast if fast is not None and n_mix == 1 else None


def full_coefficients(means, covars):
    """Coefficients of full-covariance log-densities, ``constant - ||whiten x - offset||^2 / 2``:
    whiten (K, C, D, D) = L^-1 with Sigma = L L^T (lower triangular), offset = whiten mu
    (K, C, D), constant (K, C)."""
    whiten, log_det = _whitening(covars)
    offset = (whiten @ means[..., None])[..., 0]
    return (np.ascontiguousarray(whiten), np.ascontiguousarray(offset),
            -0.5 * (means.shape[-1] * LOG_2PI + log_det))


def diagonal_coefficients(means, covars, kind):
    """Coefficients of diagonal log-densities, ``constant + sum_d x_d (quadratic_d x_d +
    linear_d)``: linear and quadratic (K, C, D), constant (K, C)."""
    D = means.shape[-1]
    pairs = (np.arange(D), np.arange(D))
    coefficients = _design_coefficients(pairs, means, covars, kind)
    return (np.ascontiguousarray(coefficients[..., :D]),
            np.ascontiguousarray(coefficients[..., D:-1]),
            np.ascontiguousarray(coefficients[..., -1]))


def _whitening(covars):
    """L^-1 (lower triangular, with Sigma = L L^T) and log det Sigma of full covariances."""
    whiten = np.linalg.inv(np.linalg.cholesky(covars))
    return whiten, -2.0 * np.log(np.diagonal(whiten, axis1=-2, axis2=-1)).sum(axis=-1)


def _design_coefficients(pairs, means, covars, kind):
    """Coefficients (K, C, design columns) of the log-densities in the design's columns."""
    D = means.shape[-1]
    if kind == "full":
        whiten, log_det = _whitening(covars)
        precision = np.swapaxes(whiten, -1, -2) @ whiten
        first, second = pairs
        # x^T P x = sum_d P_dd x_d^2 + 2 sum_{d < e} P_de x_d x_e
        quadratic = precision[..., first, second] * np.where(first == second, 1.0, 2.0)
        linear = (precision @ means[..., None])[..., 0]
        mean_term = (means * linear).sum(axis=-1)
    else:
        variances = covars if kind == "diag" else np.repeat(covars[..., None], D, axis=-1)
        quadratic = 1.0 / variances
        linear = means * quadratic
        log_det = np.log(variances).sum(axis=-1)
        mean_term = (means ** 2 * quadratic).sum(axis=-1)
    constant = D * LOG_2PI + log_det + mean_term
    return -0.5 * np.concatenate([-2.0 * linear, quadratic, constant[..., None]], axis=-1)


def _log_density_full(X, means, covars, out):
    K, C, D = means.shape
    cholesky = np.linalg.cholesky(covars)
    identity = np.eye(D)
    for k in range(K):
        # ||L^-1 (x - mu)||^2 with Sigma = L L^T: every component's whitening in one product
        whiten = np.stack([linalg.solve_triangular(cholesky[k, c], identity, lower=True).T
                           for c in range(C)])  # (C, D, D)
        stacked = whiten.transpose(1, 0, 2).reshape(D, C * D)
        offset = np.einsum("cd,cde->ce", means[k], whiten)
        for rows in _chunks(X.shape[0]):
            projected = (X[rows] @ stacked).reshape(-1, C, D)
            projected -= offset
            out[k, rows] = np.einsum("nce,nce->nc", projected, projected)
    log_det = 2.0 * np.log(np.diagonal(cholesky, axis1=-2, axis2=-1)).sum(axis=-1)
    out += D * LOG_2PI + log_det[:, None, :]
    out *= -0.5
    return out


def _chunks(n_rows, size=1024):
    """Row slices bounding the temporaries of the full-covariance products (their cache
    footprint: 1024 rows ran faster than 4096 by 20 % on 25 features, measured)."""
    return [slice(start, start + size) for start in range(0, n_rows, size)]


def _design_chunks(design):
    """Row slices of about 1 MiB of the design: products with it run faster from cache
    (by 40 % for a 27,000 x 51 design times 51 x 6 coefficients, measured)."""
    return _chunks(design.shape[0], max(256, 2 ** 17 // design.shape[1]))


def mixture_log_prob(log_components, log_weights):
    """State log-densities (K, n, N) and component responsibilities within states.

    ``log_components`` is (K, n, N * M), ``log_weights`` (K, N, M).  Responsibilities are
    None for a single component per state.
    """
    K, n, C = log_components.shape
    N, M = log_weights.shape[1:]
    if M == 1:
        return log_components, None
    joint = log_components.reshape(K, n, N, M) + log_weights[:, None]
    peak = last_axis_max(joint)
    log_state = np.log(last_axis_sum(np.exp(joint - peak[..., None]))) + peak
    return log_state, np.exp(joint - log_state[..., None])


def moments(grid, posterior, kind):
    """Occupancy (K, C), first (K, C, D) and second moments of the data per component.

    ``posterior`` is (K, n, C), in the order of the grid's samples.
    """
    D = grid.X.shape[1]
    K, _, C = posterior.shape
    linear = np.zeros((K, C, grid.design.shape[1]))
    for rows in _design_chunks(grid.design):
        linear += np.matmul(posterior[:, rows].transpose(0, 2, 1), grid.design[rows])
    occupancy, first, quadratic = linear[..., -1], linear[..., :D], linear[..., D:-1]
    if kind != "full":
        return occupancy, first, quadratic
    if grid.products:
        second = np.empty((K, C, D, D))
        first_index, second_index = grid.pairs
        second[..., first_index, second_index] = quadratic
        second[..., second_index, first_index] = quadratic
        return occupancy, first, second
    # sum_t w_t x_t x_t^T = Y^T Y with Y = sqrt(w) x: numpy computes a product of an array's
    # transpose with itself by BLAS's symmetric rank-k update, half the work of a general
    # product (18.6 -> 12.8 ms for 27,000 x 25 samples and 6 components, measured).
    second = np.empty((K, C, D, D))
    root = np.sqrt(posterior)
    weighted = np.empty_like(grid.X)
    for k in range(K):
        for c in range(C):
            np.multiply(grid.X, root[k, :, c, None], out=weighted)
            second[k, c] = weighted.T @ weighted
    return occupancy, first, second


def maximise(occupancy, first, second, kind, min_covar):
    """Means and floored covariances from moments (Rabiner eqs. 53-54 / thesis 3.1.7).

    Components with zero occupancy get finite placeholders; callers re-seed them.
    """
    count = np.maximum(occupancy, np.finfo(float).tiny)[..., None]
    means = first / count
    if kind == "full":
        scatter = second / count[..., None] - means[..., :, None] * means[..., None, :]
        scatter = 0.5 * (scatter + np.swapaxes(scatter, -1, -2))
        return means, floor_full(scatter, min_covar)
    variances = np.maximum(second / count - means ** 2, 0.0)
    if kind == "spherical":
        variances = variances.mean(axis=-1)
    return means, np.maximum(variances, min_covar)


def floor_full(matrices, min_covar):
    """Clip the eigenvalues of symmetric matrices (..., D, D) at ``min_covar``."""
    lowest = np.linalg.eigvalsh(matrices)[..., 0]
    needs = lowest < min_covar
    if needs.any():
        values, vectors = np.linalg.eigh(matrices[needs])
        values = np.maximum(values, min_covar)
        matrices = matrices.copy()
        matrices[needs] = (vectors * values[..., None, :]) @ np.swapaxes(vectors, -1, -2)
    return matrices


def data_covariance(X, kind, min_covar):
    """Covariance parameter of the whole data set, floored: one component's worth."""
    ddof = 1 if X.shape[0] > 1 else 0
    if kind == "full":
        full = np.atleast_2d(np.cov(X, rowvar=False, ddof=ddof))
        return floor_full(full, min_covar)
    variances = np.maximum(X.var(axis=0, ddof=ddof), min_covar)
    return variances if kind == "diag" else np.maximum(variances.mean(), min_covar)


def full_matrices(covars, kind, n_features):
    """Covariance parameters as (..., D, D) matrices."""
    if kind == "full":
        return covars
    if kind == "diag":
        return covars[..., :, None] * np.eye(n_features)
    return covars[..., None, None] * np.eye(n_features)


def check_covars(covars, kind, shape_prefix, n_features):
    """Validate user-set covariance parameters; returns them as a float array."""
    covars = np.asarray(covars, dtype=float)
    expected = {"diag": shape_prefix + (n_features,),
                "full": shape_prefix + (n_features, n_features),
                "spherical": shape_prefix}[kind]
    if covars.shape != expected:
        raise ValueError(f"covars_ for covariance={kind!r} must have shape {expected}, "
                         f"got {covars.shape}")
    if not np.all(np.isfinite(covars)):
        raise ValueError("covars_ contains NaN or infinity")
    if kind == "full":
        if not np.allclose(covars, np.swapaxes(covars, -1, -2)):
            raise ValueError("full covars_ must be symmetric")
        if np.linalg.eigvalsh(covars).min() <= 0:
            raise ValueError("full covars_ must be positive definite")
    elif covars.min() <= 0:
        raise ValueError(f"{kind} covars_ must be positive")
    return covars
