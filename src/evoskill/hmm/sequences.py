"""Validation of observation sequences and their padded layout for the batched kernels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import padded_length


@dataclass(frozen=True, eq=False)
class Sequences:
    """Concatenated sequences ``X`` (n, D) split by ``lengths``, with a padded layout.

    Sample i of sequence s (time t) sits at ``flat_index = s * padded + t`` of a
    ``(S, padded)`` grid.
    """

    X: np.ndarray
    lengths: np.ndarray
    padded: int
    flat_index: np.ndarray
    valid_pair: np.ndarray  # (S, padded - 1): steps t and t + 1 inside the sequence

    @property
    def n_sequences(self) -> int:
        return self.lengths.size

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate(([0], np.cumsum(self.lengths)[:-1]))

    def pad(self, values):
        """(K, n, H) per-sample values -> (K, S, padded, H), zeros on padding."""
        K, _, H = values.shape
        out = np.zeros((K, self.n_sequences * self.padded, H))
        out[:, self.flat_index] = values
        return out.reshape(K, self.n_sequences, self.padded, H)

    def unpad(self, values):
        """(K, S, padded, H) -> (K, n, H) in the order of X."""
        K, _, _, H = values.shape
        return values.reshape(K, -1, H)[:, self.flat_index]

    def sum_per_sequence(self, values):
        """(K, n) per-sample values -> (K, S) sums over each sequence."""
        return np.add.reduceat(values, self.starts, axis=1)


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


def check_lengths(lengths, n_samples):
    """Sequence lengths as positive integers summing to ``n_samples``."""
    if lengths is None:
        return np.array([n_samples])
    raw = np.asarray(lengths)
    if raw.ndim != 1 or raw.size == 0:
        raise ValueError("lengths must be a non-empty 1-D sequence of integers")
    if not (np.issubdtype(raw.dtype, np.integer)
            or (np.issubdtype(raw.dtype, np.floating) and np.all(raw == np.round(raw)))):
        raise ValueError(f"lengths must be integers, got dtype {raw.dtype}")
    lengths = raw.astype(np.intp)
    if lengths.min() < 1:
        raise ValueError("every sequence needs at least one sample (a length < 1 was given)")
    if lengths.sum() != n_samples:
        raise ValueError(f"lengths sum to {lengths.sum()} but X has {n_samples} samples")
    return lengths


def prepare(X, lengths=None, n_features=None) -> Sequences:
    """Validate X and lengths and build the padded layout."""
    X = check_X(X, n_features)
    lengths = check_lengths(lengths, X.shape[0])
    padded = padded_length(int(lengths.max()))
    sequence = np.repeat(np.arange(lengths.size), lengths)
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1]))
    time = np.arange(X.shape[0]) - np.repeat(starts, lengths)
    valid_pair = np.arange(padded - 1)[None, :] < (lengths[:, None] - 1)
    return Sequences(X, lengths, padded, sequence * padded + time, valid_pair)
