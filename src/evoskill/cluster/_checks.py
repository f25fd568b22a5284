"""Input validation at the boundary of the clustering estimators."""

import numpy as np
from scipy.sparse import issparse

from evoskill.validation import check_choice, check_int, check_real  # noqa: F401 (the estimators import them from here)



def check_samples(X, name="X"):
    """Return ``X`` as a C-contiguous float64 array of shape (n_samples, n_features).

    Raises ValueError naming the problem: sparse or complex input, wrong shape, no samples or
    features, NaN or inf (TypeError for non-numeric objects).
    """
    if issparse(X):
        raise ValueError(f"sparse input is not supported for {name}; convert it with {name}.toarray()")
    if np.iscomplexobj(X):
        raise ValueError(f"Complex data not supported for {name}; pass its real part or modulus")
    try:
        array = np.asarray(X, dtype=np.float64, order="C")
    except (TypeError, ValueError) as error:
        raise type(error)(f"{name} must be a numeric array of shape (n_samples, n_features): {error}") from None
    if array.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D array of shape (n_samples, n_features), got {array.ndim}-D with shape "
            f"{array.shape}. Reshape your data with {name}.reshape(-1, 1) if it has a single feature"
        )
    for axis, what in enumerate(("sample", "feature")):
        if array.shape[axis] == 0:
            raise ValueError(f"{name} has 0 {what}(s) (shape={array.shape}) while a minimum of 1 is required.")
    if np.isnan(array).any():
        rows = np.flatnonzero(np.isnan(array).any(axis=1))
        raise ValueError(f"{name} contains NaN in {rows.size} sample(s), first at row {rows[0]}; "
                         "impute or drop them before clustering")
    if not np.isfinite(array).all():
        rows = np.flatnonzero(~np.isfinite(array).all(axis=1))
        raise ValueError(f"{name} contains infinite values in {rows.size} sample(s), first at row {rows[0]}")
    return array


def check_features_match(estimator, X):
    """Validate new samples against the number of features seen in ``fit``."""
    array = check_samples(X)
    if array.shape[1] != estimator.n_features_in_:
        raise ValueError(f"X has {array.shape[1]} features, but {type(estimator).__name__} is expecting "
                         f"{estimator.n_features_in_} features as input")
    return array


def check_tol(value, name="tol"):
    """``None`` (run every iteration) or a positive number."""
    if value is None:
        return None
    return check_real(value, name, low=0.0, low_inclusive=False)


def check_cluster_count(n_clusters, n_samples, name="n_clusters"):
    if n_clusters > n_samples:
        raise ValueError(f"{name}={n_clusters} exceeds the number of samples, n_samples={n_samples}; "
                         f"use at most {n_samples} clusters or provide more data")


def check_initial_centers(init, n_clusters, n_features, name="init"):
    centers = check_samples(init, name)
    if centers.shape != (n_clusters, n_features):
        raise ValueError(f"{name} must have shape ({n_clusters}, {n_features}) = (n_clusters, n_features), "
                         f"got {centers.shape}")
    return centers
