"""Input validation shared by the QS functions: one clear ValueError at the boundary."""

from __future__ import annotations

import numpy as np

from evoskill.validation import check_int, check_lengths  # noqa: F401 (the QS functions import it from here)


def check_states(states, name="states") -> np.ndarray:
    """A non-empty 1-D array of non-negative integer state labels (as ``intp``)."""
    states = np.asarray(states)
    if states.ndim != 1 or states.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {states.shape}")
    if states.dtype.kind not in "iu":
        raise ValueError(f"{name} must hold integer state labels, got dtype {states.dtype}")
    if states.min() < 0:
        raise ValueError(f"{name} must hold non-negative state labels, got {states.min()}")
    return states.astype(np.intp, copy=False)


def check_n_states(n_states) -> int:
    return check_int(n_states, "n_states", 1)


def check_sequences(sequences, n_states=None) -> list[np.ndarray]:
    """A non-empty list of per-sequence state arrays, labels below ``n_states`` if given."""
    if isinstance(sequences, np.ndarray) and sequences.ndim == 1 and sequences.dtype != object:
        raise ValueError("sequences must be a list of per-sequence state arrays, "
                         "not one array (wrap it in a list, or split it by lengths)")
    sequences = [check_states(s, f"sequence {i}") for i, s in enumerate(sequences)]
    if not sequences:
        raise ValueError("sequences must hold at least one sequence")
    if n_states is not None:
        n_states = check_n_states(n_states)
        largest = max(int(s.max()) for s in sequences)
        if largest >= n_states:
            raise ValueError(f"state label {largest} is out of range for n_states={n_states}")
    return sequences


def check_min_dwell(min_dwell) -> int:
    return check_int(min_dwell, "min_dwell", 1)


def check_scores(scores, name) -> np.ndarray:
    """A finite (n_samples, n_states) float array with at least one row and column."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or 0 in scores.shape:
        raise ValueError(f"{name} must be a non-empty 2-D array (n_samples, n_states), "
                         f"got shape {scores.shape}")
    if not np.isfinite(scores).all():
        raise ValueError(f"{name} must be finite")
    return scores


def check_level_margin(level, margin) -> tuple[float, float]:
    level, margin = float(level), float(margin)
    if not 0.0 <= level <= 1.0:
        raise ValueError(f"level must lie in [0, 1], got {level}")
    if not margin >= 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    return level, margin
