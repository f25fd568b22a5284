"""Validation of observation sequences and their padded layout for the batched kernels."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from evoskill.validation import check_lengths


@dataclass(frozen=True, eq=False)
class Grid:
    """Sequences laid out for the kernels: samples in the order of X, recursions time-major.

    Emission densities and moments are computed per sample, in the order of X (no padding);
    the recursions run on a time-major ``(padded, S)`` grid flattened to rows, where row
    ``t * S + s`` holds step t of sequence s and rows past a sequence's end are padding.
    ``padded`` is the longest length.
    """

    lengths: np.ndarray
    rows: np.ndarray  # (n,) grid row of each sample of X
    valid: np.ndarray  # (padded * S,) row holds a sample
    X: np.ndarray  # (n, D)
    pairs: tuple  # two (Q,) feature index arrays: the products of the design

    @functools.cached_property
    def design(self) -> np.ndarray:
        """[X, x_d * x_e for the feature pairs (d, e) of ``pairs``, 1]: Gaussian log-densities
        and moments are linear in it. Built on first use: the compiled kernels of
        single-Gaussian states read X alone."""
        X = self.X
        D = X.shape[1]
        design = np.empty((X.shape[0], D + self.pairs[0].size + 1))
        design[:, :D] = X
        design[:, -1] = 1.0
        if self.products:
            column = D
            for d in range(D):  # the pairs (d, d), (d, d + 1), ..., (d, D - 1): triu order
                np.multiply(X[:, d:d + 1], X[:, d:], out=design[:, column:column + D - d])
                column += D - d
        else:
            np.square(X, out=design[:, D:-1])
        return design

    @property
    def products(self) -> bool:
        """Whether the design holds every product x_d x_e, d <= e (not only the squares)."""
        D = self.X.shape[1]
        return self.pairs[0].size == D * (D + 1) // 2

    @property
    def n_sequences(self) -> int:
        return self.lengths.size

    @property
    def padded(self) -> int:
        return int(self.lengths.max())

    def sum_per_sequence(self, values):
        """(K, rows) -> (K, S), padding ignored (it must hold zeros)."""
        K = values.shape[0]
        # A product: numpy's sum over the middle axis took 15 times longer for 2 sequences.
        return np.ones(self.padded) @ values.reshape(K, self.padded, self.n_sequences)

    def samples_of(self, values):
        """Time-major (padded, K, S, H) -> (K, n, H) in the order of X."""
        padded, K, S, H = values.shape
        # take: 5 times faster than indexing with rows (measured, 26841 of 32580 rows)
        return np.take(values.transpose(1, 0, 2, 3).reshape(K, padded * S, H), self.rows, axis=1)


def make_grid(X, lengths, origin, products=False) -> Grid:
    """Grid of validated X (n, D) minus ``origin`` (D,) and lengths (see :func:`prepare`); its
    design holds the squares of the features, or with ``products`` every product x_d x_e,
    d <= e."""
    S, padded, D = lengths.size, int(lengths.max()), X.shape[1]
    pairs = np.triu_indices(D) if products else (np.arange(D), np.arange(D))
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1]))
    time = np.arange(X.shape[0]) - np.repeat(starts, lengths)
    rows = time * S + np.repeat(np.arange(S), lengths)
    valid = np.zeros(padded * S, dtype=bool)
    valid[rows] = True
    return Grid(lengths, rows, valid, X - origin, pairs)


def check_X(X, n_features=None):
    """X as a finite float (n_samples, n_features) array; clear errors otherwise."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D array (n_samples, n_features), got {X.ndim}-D")
    if X.shape[0] == 0:
        raise ValueError("X has no samples")
    if not np.all(np.isfinite(X)):
        bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
        raise ValueError(f"X contains NaN or infinity (first bad sample at row {bad[0]})")
    if n_features is not None and X.shape[1] != n_features:
        raise ValueError(f"X has {X.shape[1]} features but the model was fitted with "
                         f"{n_features}")
    return X


def prepare(X, lengths=None, n_features=None):
    """Validated X (n, D) and lengths."""
    X = check_X(X, n_features)
    return X, check_lengths(lengths, X.shape[0])
