"""QS sequences from memberships or HMM paths, their runs, and empirical transitions.

A *QS sequence* (thesis 2.1.5) is the state label of every sample of one repetition; its
*visit sequence* collapses repeated labels (6,6,4,4,4,5,... -> 6,4,5,...).  Arrays that hold
several repetitions back to back come with ``lengths`` (samples per repetition), as in the
HMM engine: runs, fills and transition counts never cross from one repetition into the next.
"""

from __future__ import annotations

import numpy as np

from ._checks import (check_lengths, check_level_margin, check_min_dwell, check_n_states,
                      check_scores, check_sequences, check_states)


def split(states, lengths) -> list[np.ndarray]:
    """Per-sequence arrays of a concatenated array."""
    states = np.asarray(states)
    lengths = check_lengths(lengths, len(states))
    return np.split(states, np.cumsum(lengths)[:-1])


def harden_memberships(U, level=0.5, margin=0.1, lengths=None):
    """Crisp QS sequence from fuzzy memberships or possibilistic typicalities (thesis 4.4).

    The largest membership of a sample wins.  A sample is *indeterminate* where that
    maximum ``u_max < level`` or ``u_max - u_runner_up < margin``; it then keeps the state of
    the last determinate sample of its sequence ("retaining the last known good cluster");
    indeterminate samples at the start of a sequence take its first determinate state.  A
    sequence without any determinate sample keeps the plain argmax.

    Parameters
    ----------
    U : (n_samples, n_clusters) array
        Rows sum to about 1 (FCM, RCA) or not (PCM typicalities).
    level, margin : float
        Indeterminacy thresholds; with one cluster the runner-up counts as 0.
    lengths : sequence of int, optional
        Samples per sequence of a concatenated U.

    Returns
    -------
    states : (n_samples,) int array
    indeterminate : (n_samples,) bool array, before filling
    """
    U = check_scores(U, "U")
    level, margin = check_level_margin(level, margin)
    lengths = check_lengths(lengths, len(U))
    indeterminate = _indeterminate(U, level, margin)
    source = _fill_index(~indeterminate, np.repeat(np.arange(lengths.size), lengths))
    source = np.where(source >= 0, source, np.arange(len(U)))
    return U.argmax(axis=1)[source], indeterminate


def harden_posteriors(gamma, path, level=0.5, margin=0.1):
    """QS sequence and indeterminacy of an HMM decoding.

    The Viterbi ``path`` already is a decision over the whole sequence, so it is returned
    as the state sequence unchanged (no filling).  ``indeterminate`` applies the rule of
    :func:`harden_memberships` to the state posteriors ``gamma``: ``g_max < level`` or
    ``g_max - g_runner_up < margin``.  Both rules are per sample, so no ``lengths`` is needed.

    Returns
    -------
    states : (n_samples,) int array, a copy of ``path``
    indeterminate : (n_samples,) bool array
    """
    gamma = check_scores(gamma, "gamma")
    level, margin = check_level_margin(level, margin)
    path = check_states(path, "path")
    if path.size != len(gamma):
        raise ValueError(f"path has {path.size} samples but gamma has {len(gamma)}")
    if path.max() >= gamma.shape[1]:
        raise ValueError(f"path state {path.max()} is out of range for "
                         f"{gamma.shape[1]} posterior columns")
    return path.copy(), _indeterminate(gamma, level, margin)


def runs(states, lengths=None):
    """Run-length encoding: ``(values, starts, dwell)`` of every run of equal labels.

    ``starts`` index the (concatenated) input; a sequence boundary always starts a run.
    """
    values, starts, dwell, _ = _run_table(states, lengths)
    return values, starts, dwell


def collapse(states) -> np.ndarray:
    """Visit sequence of one sequence: its labels with repeats removed."""
    return runs(states)[0]


def transition_points(states, lengths=None) -> np.ndarray:
    """Indices of the samples where a sequence changes state (sequence starts excluded)."""
    _, starts, _, sequence = _run_table(states, lengths)
    return starts[~_first_of_group(sequence)]


def dwell_times(states, lengths=None) -> np.ndarray:
    """Samples spent in each run, in order."""
    return runs(states, lengths)[2]


def filter_short_runs(states, min_dwell, lengths=None) -> np.ndarray:
    """Absorb runs shorter than ``min_dwell`` samples into their neighbours.

    One pass over the runs of each sequence: a short run takes the label of the nearest
    preceding run of at least ``min_dwell`` samples; short runs before the first such run
    take its label.  The final run is treated like any other.  A sequence with no run of
    ``min_dwell`` samples is returned unchanged: there is nothing stable to absorb into, and
    the metrics should see the jitter.  ``min_dwell=1`` changes nothing.
    """
    min_dwell = check_min_dwell(min_dwell)
    values, _, dwell, sequence = _run_table(states, lengths)
    source = _fill_index(dwell >= min_dwell, sequence)
    source = np.where(source >= 0, source, np.arange(values.size))
    return np.repeat(values[source], dwell)


def transition_matrix(states_list, n_states, include_self=True) -> np.ndarray:
    """Empirical transition matrix ``A[i, j] = n(i -> j) / sum_k n(i -> k)``.

    ``n(i -> j)`` counts consecutive sample pairs inside each sequence of ``states_list``;
    ``include_self=False`` drops ``i -> i`` before normalising.  Rows without data are zero.
    """
    sequences = check_sequences(states_list, n_states)
    n_states = check_n_states(n_states)
    source = np.concatenate([s[:-1] for s in sequences])
    target = np.concatenate([s[1:] for s in sequences])
    counts = np.bincount(source * n_states + target, minlength=n_states * n_states)
    counts = counts.reshape(n_states, n_states).astype(float)
    if not include_self:
        np.fill_diagonal(counts, 0.0)
    totals = counts.sum(axis=1, keepdims=True)
    return np.divide(counts, totals, out=np.zeros_like(counts), where=totals > 0)


def _indeterminate(scores, level, margin) -> np.ndarray:
    if scores.shape[1] == 1:
        best, runner_up = scores[:, 0], np.zeros(len(scores))
    else:
        top_two = np.partition(scores, -2, axis=1)[:, -2:]
        runner_up, best = top_two[:, 0], top_two[:, 1]
    return (best < level) | (best - runner_up < margin)


def _run_table(states, lengths):
    """Values, starts, dwell and sequence index of every run; runs end at sequence ends."""
    states = check_states(states)
    lengths = check_lengths(lengths, states.size)
    new_run = np.empty(states.size, dtype=bool)
    new_run[0] = True
    new_run[1:] = states[1:] != states[:-1]
    sequence_starts = np.cumsum(lengths)[:-1]
    new_run[sequence_starts] = True
    starts = np.flatnonzero(new_run)
    dwell = np.diff(np.append(starts, states.size))
    sequence = np.searchsorted(sequence_starts, starts, side="right")
    return states[starts], starts, dwell, sequence


def _first_of_group(group) -> np.ndarray:
    first = np.ones(group.size, dtype=bool)
    first[1:] = group[1:] != group[:-1]
    return first


def _fill_index(valid, group) -> np.ndarray:
    """For every item, the index of the last valid item at or before it in its group.

    Items before their group's first valid item get that item; items of a group with no
    valid item get -1.  ``group`` is non-decreasing (items of a group are contiguous).
    """
    n = valid.size
    index = np.arange(n)
    first = _first_of_group(group)
    group_first = np.maximum.accumulate(np.where(first, index, 0))
    last = np.append(first[1:], True)
    group_last = np.minimum.accumulate(np.where(last, index, n)[::-1])[::-1]
    previous = np.maximum.accumulate(np.where(valid, index, -1))
    following = np.minimum.accumulate(np.where(valid, index, n)[::-1])[::-1]
    return np.where(previous >= group_first, previous,
                    np.where(following <= group_last, following, -1))
