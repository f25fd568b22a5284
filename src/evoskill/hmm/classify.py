"""Classification of sequences by competing HMMs, with rejection (thesis 3.1.7 (1), Table 4.5).

A sequence is accepted by a model that explains it about as well as it explains its own
training sequences (its per-sample log-likelihood reaches the model's threshold). Among the
models that accept it, the sequence goes to the one whose threshold it exceeds by the most;
with no model accepting it, it is rejected (-1). Likelihoods are compared per sample
(log-likelihood / length) so that sequences of different lengths, and sub-sequences, are
judged alike; the margin over each model's own threshold also compares models over feature
spaces of different dimension, whose raw log-likelihoods are not comparable.

Calibration: ``threshold = quantile(per-sample log-likelihoods of the training sequences)
- margin``.  With the defaults (minimum, 1 nat) a sequence is accepted when the model
explains each of its samples at most e times worse, on average, than its worst-explained
training sequence.  Reordered or random data typically fall several nats per sample below.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .sequences import check_lengths, check_X


class Classification(NamedTuple):
    labels: np.ndarray  # (n_sequences,) index of the chosen model, -1 when rejected
    per_sample_loglik: np.ndarray  # (n_sequences, n_models)


def per_sample_loglik(model, X, lengths=None):
    """Log-likelihood of each sequence divided by its length, (n_sequences,)."""
    X = check_X(X)
    lengths = check_lengths(lengths, X.shape[0])
    return model.score_sequences(X, lengths) / lengths


def calibrate_threshold(model, X, lengths=None, *, quantile=0.0, margin=1.0):
    """Rejection threshold on the per-sample log-likelihood, from training sequences.

    Parameters
    ----------
    model : fitted GaussianHMM
    X, lengths : the sequences the model was trained on (or held-out accepted examples)
    quantile : float in [0, 1]
        Quantile of their per-sample log-likelihoods taken as reference (0 = the worst).
    margin : float >= 0
        Nats per sample below the reference still accepted.
    """
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile must lie in [0, 1], got {quantile!r}")
    if not margin >= 0.0:
        raise ValueError(f"margin must be non-negative, got {margin!r}")
    return float(np.quantile(per_sample_loglik(model, X, lengths), quantile) - margin)


def classify(models, X, lengths=None, thresholds=None) -> Classification:
    """The model each sequence exceeds the threshold of by the most, or -1 (see the module).

    Parameters
    ----------
    models : sequence of fitted models with ``score_sequences``
    X, lengths : sequences to classify
    thresholds : None (no rejection: the most likely model) or one per-sample log-likelihood
        threshold per model, e.g. from :func:`calibrate_threshold`
    """
    models = list(models)
    if not models:
        raise ValueError("classify needs at least one model")
    scores = np.column_stack([per_sample_loglik(model, X, lengths) for model in models])
    if thresholds is None:
        return Classification(scores.argmax(axis=1), scores)
    thresholds = np.asarray(thresholds, dtype=float)
    if thresholds.shape != (len(models),):
        raise ValueError(f"need one threshold per model ({len(models)}), got shape "
                         f"{thresholds.shape}")
    return Classification(choose(scores, thresholds), scores)


def choose(scores, thresholds) -> np.ndarray:
    """Per row of ``scores`` (sequences x models): the model whose threshold the score exceeds
    by the most among those it reaches, or -1 when it reaches none."""
    above = np.asarray(scores) - np.asarray(thresholds)
    accepted = above >= 0
    return np.where(accepted.any(axis=1), np.where(accepted, above, -np.inf).argmax(axis=1), -1)
