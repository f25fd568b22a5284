"""Batch self-organising map (Kohonen 2001) used to seed RCA's prototypes (thesis 3.1.5)."""

from math import isqrt

import numpy as np

from ._distances import squared_euclidean


def near_square_grid(n_units):
    """The largest grid ``rows x cols`` with ``rows*cols <= n_units`` and ``cols - rows`` in {0, 1}."""
    rows = isqrt(n_units)
    return (rows, rows + 1) if rows * (rows + 1) <= n_units else (rows, rows)


def som_prototypes(X, shape, rng, n_epochs=15, max_samples=4000):
    """Unit weights (rows*cols, n_features) of a batch SOM trained on (a seeded subsample of) X.

    Units start on the plane of the two leading principal axes (linear initialisation) and the
    Gaussian neighbourhood shrinks geometrically from half the grid size to 0.5 unit.
    """
    rows, cols = shape
    if X.shape[0] > max_samples:
        X = X[np.sort(rng.choice(X.shape[0], max_samples, replace=False))]
    grid = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1).reshape(-1, 2)
    grid_d2 = ((grid[:, None, :] - grid[None, :, :]) ** 2).sum(axis=-1).astype(np.float64)
    units = _linear_initialisation(X, rows, cols)
    start = max(rows, cols) / 2.0
    end = min(start, 0.5)
    n_units = rows * cols
    for epoch in range(n_epochs):
        width = start * (end / start) ** (epoch / max(n_epochs - 1, 1))
        neighbourhood = np.exp(-grid_d2 / (2.0 * width**2))
        winners = squared_euclidean(X, units).argmin(axis=0)
        hits = np.zeros((n_units, X.shape[0]))
        hits[winners, np.arange(X.shape[0])] = 1.0
        # batch rule: each unit moves to the neighbourhood-weighted mean of the samples won
        # by the units around it
        numerator = neighbourhood @ (hits @ X)
        denominator = neighbourhood @ hits.sum(axis=1)
        reached = denominator > 0.0
        units[reached] = numerator[reached] / denominator[reached, None]
    return units


def _linear_initialisation(X, rows, cols):
    mean = X.mean(axis=0)
    centred = X - mean
    _, singular_values, axes = np.linalg.svd(centred, full_matrices=False)
    spreads = singular_values / np.sqrt(X.shape[0])
    units = np.tile(mean, (rows * cols, 1))
    for n_steps, step_index, k in ((rows, np.repeat(np.arange(rows), cols), 0),
                                   (cols, np.tile(np.arange(cols), rows), 1)):
        if n_steps > 1 and k < len(spreads):
            position = np.linspace(-1.0, 1.0, n_steps)[step_index]
            units += position[:, None] * spreads[k] * axes[k]
    return units
