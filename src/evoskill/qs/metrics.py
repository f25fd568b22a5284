"""Scores of QS sequences (thesis 4.4, 4.5), each in [0, 1] with 1 = good.

Every metric takes a list of per-sequence integer state arrays and depends on the labels only
through equality, so relabelling the states never changes a score.  Degenerate segmentations
(one state, unvisited states, constant features) are not judged here: the metrics return
their neutral value for them and :func:`degenerate_reason` names the problem.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.special import expit
from sklearn.metrics import mutual_info_score

from evoskill.suggest import did_you_mean

from ._checks import check_min_dwell, check_n_states, check_sequences
from .sequences import _first_of_group, _run_table, collapse, filter_short_runs, split

#: Metric values are floored here before the logarithm of :func:`combine`.
FLOOR = 1e-6


def edit_distance(a, b) -> int:
    """Levenshtein distance: fewest insertions, deletions and substitutions from a to b."""
    return int(_edit_distances([np.asarray(a)], [np.asarray(b)])[0])


def transition_sparsity(sequences, n_states, min_dwell) -> float:
    """Few transitions that matter and no sporadic back-and-forth: ``(1 - f_sporadic) * c``.

    ``f_sporadic`` = (transitions entering a run shorter than ``min_dwell`` samples that
    returns to the state before it, ``a -> b -> a``, not counting the final run of each
    sequence, which the recording may cut short) / (all transitions).  A short run between two
    different states is a passage, not back-and-forth: the trail from one posture to a distant
    one crosses the states between them for a few samples (a cycle's return from its last
    state to its first), and charging it made the true count of cycle and mirrored tasks lose
    to a coarser model (docs/scorer.md, 0.13.0).

    ``c`` is chain-likeness, by frequency: of the transitions between ``S`` distinct visited
    states over all sequences, ``p`` is the share carried by the ``D_free = 2 (S - 1)`` most
    frequent ordered pairs ``i -> j`` (``i != j``; a chain walked both ways, as a reach and its
    mirrored withdraw do; a cycle needs only ``S``), and ``c = max(p - p0, 0) / (1 - p0)`` with
    ``p0 = D_free / D_max``, the share they would carry if all ``D_max = S (S - 1)`` pairs were
    equally frequent.  ``c = 1`` when at most ``D_free`` pairs occur.  A stray pair costs in
    proportion to how often it occurs, so ``c`` settles as recordings grow, where a count of
    distinct pairs falls with every rare pair that more data brings (with three states it fell
    to 0 once all six pairs had occurred once).  Counted on the unfiltered sequences.  No
    transitions at all gives 1.
    """
    sequences = check_sequences(sequences, n_states)
    min_dwell = check_min_dwell(min_dwell)
    values, _, dwell, sequence = _run_table(*_concatenate(sequences))
    entered = ~_first_of_group(sequence)
    if not entered.any():
        return 1.0
    final = np.append(sequence[1:] != sequence[:-1], True)
    # a -> b -> a; a run entered and not final has both its neighbours in its sequence
    returns = np.zeros(values.size, dtype=bool)
    returns[1:-1] = values[:-2] == values[2:]
    back_and_forth = entered & ~final & returns & (dwell < min_dwell)
    sporadic = np.count_nonzero(back_and_forth) / np.count_nonzero(entered)
    pair_codes = values[:-1][entered[1:]] * (values.max() + 1) + values[1:][entered[1:]]
    counts = np.unique(pair_codes, return_counts=True)[1]
    S = np.unique(values).size
    D_free, D_max = 2 * (S - 1), S * (S - 1)
    if counts.size <= D_free:
        return float(1.0 - sporadic)
    core = np.sort(counts)[::-1][:D_free].sum() / counts.sum()
    chance = D_free / D_max  # the core's share if every pair were equally frequent
    return float((1.0 - sporadic) * max(core - chance, 0.0) / (1.0 - chance))


def symmetry(sequences, min_dwell) -> float:
    """Reach/withdraw mirror (thesis 4.5): mean over sequences of ``1 - lev(v, v[::-1]) / |v|``.

    ``v`` is the visit sequence after :func:`filter_short_runs` with ``min_dwell``; ``lev`` is
    the Levenshtein distance, at most ``|v|``.  A palindrome (6,4,5,3,1,2,1,3,5,4,6) scores 1.
    """
    visits = _filtered_visits(sequences, min_dwell)
    distances = _edit_distances(visits, [v[::-1] for v in visits])
    return float(np.mean(1.0 - distances / [v.size for v in visits]))


def determinacy(indeterminate_masks) -> float:
    """``1 - (indeterminate samples) / (all samples)`` over all sequences (thesis 4.4)."""
    masks = [np.asarray(mask) for mask in indeterminate_masks]
    if any(mask.dtype != bool for mask in masks):
        raise ValueError("indeterminate masks must be boolean arrays")
    total = sum(mask.size for mask in masks)
    if total == 0:
        raise ValueError("indeterminate masks hold no samples")
    return float(1.0 - sum(np.count_nonzero(mask) for mask in masks) / total)


def likelihood_gain_score(gain_nats_per_sample_dim) -> float:
    """The logistic ``1 / (1 + exp(-g))`` of a held-out log-likelihood gain ``g``.

    ``g`` is the HMM's gain over a one-state Gaussian on the same features, in nats per
    sample per dimension (so subsets of different size compare); it is computed by the
    evaluation.  No gain scores 0.5, 1 nat 0.73, 3 nats 0.95; a loss of 1 nat 0.27.  The
    score is soft below 0: with few recordings an HMM may generalise worse than one Gaussian
    for every candidate, and the metric then still ranks them instead of vetoing all.
    """
    gain = float(gain_nats_per_sample_dim)
    if math.isnan(gain):
        raise ValueError("the likelihood gain is NaN")
    return float(expit(gain))


def consistency(sequences, min_dwell) -> float:
    """Agreement between repetitions: mean over pairs of ``1 - lev(a, b) / max(|a|, |b|)``.

    ``a, b`` are the visit sequences after :func:`filter_short_runs` with ``min_dwell``; all
    unordered pairs of distinct sequences count.  One sequence gives 1.
    """
    visits = _filtered_visits(sequences, min_dwell)
    n = len(visits)
    if n == 1:
        return 1.0
    counts = Counter(tuple(v.tolist()) for v in visits)
    unique = [np.array(v) for v in counts]
    weight = np.array(list(counts.values()), dtype=float)
    first, second = np.triu_indices(len(unique), 1)
    similarity = np.eye(len(unique))
    if first.size:
        distances = _edit_distances([unique[i] for i in first], [unique[j] for j in second])
        longest = np.maximum([unique[i].size for i in first], [unique[j].size for j in second])
        similarity[first, second] = similarity[second, first] = 1.0 - distances / longest
    # w @ S @ w sums over ordered pairs of sequences, including the n pairs of a sequence
    # with itself (similarity 1); the mean is over the n (n - 1) ordered distinct pairs.
    return float(np.clip((weight @ similarity @ weight - n) / (n * (n - 1)), 0.0, 1.0))


def common_start(sequences, min_dwell) -> float:
    """Share of the sequences that begin in the most common first state.

    First states are taken from the visit sequences after :func:`filter_short_runs` with
    ``min_dwell``.  Demonstrations of one skill begin from one situation (a rest pose, the
    tool at its start): every Robonaut, wiping and all but one mocap6 recording begin with
    the same labelled state.  An unrelated periodic signal begins at a random phase, and
    with many recordings scores near ``1 / states`` (docs/scorer.md).  One sequence gives 1.
    """
    firsts = [int(v[0]) for v in _filtered_visits(sequences, min_dwell)]
    return Counter(firsts).most_common(1)[0][1] / len(firsts)


def recording_independence(sequences) -> float:
    """``1 - NMI(state, sequence id)`` over all samples (arithmetic-mean normalisation).

    States that tell which recording a sample came from segment recordings, not the skill
    (docs/scorer.md).  One sequence gives 1.
    """
    sequences = check_sequences(sequences)
    if len(sequences) == 1:
        return 1.0
    states, lengths = _concatenate(sequences)
    width = int(states.max()) + 1
    if width > states.size:  # sparse labels: number them densely first
        states = np.unique(states, return_inverse=True)[1]
        width = int(states.max()) + 1
    # scikit-learn's NMI from the dense contingency table: its own label encoding sorts the
    # samples twice, 4.9 ms on 21,000 samples against 0.3 (measured).
    recording = np.repeat(np.arange(lengths.size), lengths)
    table = np.bincount(recording * width + states, minlength=lengths.size * width).reshape(-1, width)
    table = table[:, table.any(axis=0)]  # as scikit-learn's: only the labels present
    mi = mutual_info_score(None, None, contingency=table)
    if mi == 0.0:
        return 1.0
    nmi = mi / ((_entropy(table.sum(axis=1)) + _entropy(table.sum(axis=0))) / 2.0)
    return float(np.clip(1.0 - nmi, 0.0, 1.0))


def _entropy(counts) -> float:
    """Entropy (nats) of the labels with these counts, as scikit-learn's NMI computes it."""
    counts = counts[counts > 0].astype(np.float64)
    if counts.size == 1:
        return 0.0
    total = counts.sum()
    return float(-np.sum((counts / total) * (np.log(counts) - np.log(total))))


def n_visited(sequences) -> int:
    """Number of distinct states visited over all sequences."""
    return int(np.unique(np.concatenate(check_sequences(sequences))).size)


def occupancy(sequences, n_states) -> float:
    """Fraction of the ``n_states`` declared states that some sequence visits."""
    check_sequences(sequences, n_states)
    return n_visited(sequences) / check_n_states(n_states)


def distinctness(n_states, pairs, separated) -> float:
    """Fraction of the declared states that the data can tell apart: a merge test.

    ``pairs`` (P, 2) are the pairs of states tested and ``separated`` (P,) whether the data
    tell the two apart (the evaluation's test: merging their emissions costs likelihood, see
    ``evoskill.fitness.distinctness``).  Pairs not separated join their states; the count of
    the joined groups (connected components) over ``n_states`` is the score.  A left-right
    chain that walks through one qualitative state twice, as two positions with the same
    emission, scores below 1; so do states split from one another only by noise.
    """
    n_states = check_n_states(n_states)
    pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    separated = np.asarray(separated, dtype=bool).reshape(-1)
    if separated.shape[0] != pairs.shape[0]:
        raise ValueError(f"separated must have one value per pair ({pairs.shape[0]}), got {separated.shape[0]}")
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n_states):
        raise ValueError(f"pairs must hold states 0..{n_states - 1}")
    joined = pairs[~separated]
    graph = coo_matrix((np.ones(len(joined)), (joined[:, 0], joined[:, 1])), shape=(n_states, n_states))
    return connected_components(graph, directed=False)[0] / n_states


def degenerate_reason(sequences, n_states, features=None) -> str | None:
    """Why a segmentation must not score well, or None.

    Checked in this order (the first that applies is returned): ``"no features"`` or
    ``"features constant"`` (every column's range within 1e-12 of its magnitude — the
    root cause of the others), ``"one state"`` (fewer than 2 distinct states visited),
    ``"state k never visited"`` (the smallest unvisited label k below ``n_states``).
    """
    sequences = check_sequences(sequences, n_states)
    if features is not None:
        features = np.asarray(features, dtype=float)
        if features.ndim == 1:
            features = features[:, None]
        if features.size == 0:
            return "no features"
        scale = np.maximum(np.abs(features).max(axis=0, initial=0.0), 1.0)
        if (np.ptp(features, axis=0) <= 1e-12 * scale).all():
            return "features constant"
    visited = np.unique(np.concatenate(sequences))
    if visited.size < 2:
        return "one state"
    unvisited = np.setdiff1d(np.arange(check_n_states(n_states)), visited)
    if unvisited.size:
        return f"state {unvisited[0]} never visited"
    return None


@dataclass(frozen=True)
class QSMetrics:
    """All metrics of one segmentation; field names are the weight names of :func:`combine`."""

    transition_sparsity: float
    symmetry: float
    determinacy: float
    likelihood: float
    consistency: float
    recording_independence: float
    occupancy: float
    common_start: float

    @classmethod
    def compute(cls, sequences, n_states, *, min_dwell, indeterminate_masks, likelihood_gain):
        """Every metric from per-sequence states, their indeterminacy and the held-out gain."""
        return cls(
            transition_sparsity=transition_sparsity(sequences, n_states, min_dwell),
            symmetry=symmetry(sequences, min_dwell),
            determinacy=determinacy(indeterminate_masks),
            likelihood=likelihood_gain_score(likelihood_gain),
            consistency=consistency(sequences, min_dwell),
            recording_independence=recording_independence(sequences),
            occupancy=occupancy(sequences, n_states),
            common_start=common_start(sequences, min_dwell),
        )

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def combine(metrics: dict[str, float], weights: dict[str, float]) -> float:
    """Weighted geometric mean ``exp(sum w_i log max(m_i, FLOOR) / sum w_i)`` over ``w_i > 0``.

    A weight of 0 (or a metric left out of ``weights``) drops that metric, e.g. symmetry for a
    task without mirror structure.  Any weighted metric near 0 pulls the result towards 0.
    """
    for name, weight in weights.items():
        if name not in metrics:
            raise ValueError(f"unknown metric '{name}' in weights{did_you_mean(name, metrics)} "
                             f"(metrics: {', '.join(metrics)})")
        if not (math.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight of '{name}' must be finite and >= 0, got {weight}")
    used = {name: float(weight) for name, weight in weights.items() if weight > 0}
    if not used:
        raise ValueError("all metric weights are zero")
    for name in used:
        if not 0.0 <= metrics[name] <= 1.0:
            raise ValueError(f"metric '{name}' must lie in [0, 1], got {metrics[name]}")
    log_sum = sum(w * math.log(max(metrics[name], FLOOR)) for name, w in used.items())
    return math.exp(log_sum / sum(used.values()))


def _concatenate(sequences):
    return np.concatenate(sequences), np.array([s.size for s in sequences])


def _filtered_visits(sequences, min_dwell) -> list[np.ndarray]:
    sequences = check_sequences(sequences)
    states, lengths = _concatenate(sequences)
    filtered = filter_short_runs(states, check_min_dwell(min_dwell), lengths)
    return [collapse(s) for s in split(filtered, lengths)]


def _edit_distances(firsts, seconds) -> np.ndarray:
    """Levenshtein distance of every pair ``(firsts[p], seconds[p])``, all pairs at once.

    Row recursion ``d[i, j] = min(d[i-1, j] + 1, d[i-1, j-1] + [a_i != b_j], d[i, j-1] + 1)``;
    the last term is a running minimum: with ``t`` the first two terms (``t_0 = i``),
    ``d[i, j] = j + min_{k <= j} (t_k - k)``.  The shorter sequence of a pair indexes the
    rows; pairs are sorted by it, longest first, so a pair leaves the batch once its row
    ``|a|`` is done.  Columns are padded to one width: column j only depends on columns <= j,
    so padding never reaches ``d[|a|, |b|]``.
    """
    pairs = [(a, b) if a.size <= b.size else (b, a) for a, b in zip(firsts, seconds)]
    order = sorted(range(len(pairs)), key=lambda p: -pairs[p][0].size)
    rows_a = _pad([pairs[p][0] for p in order])
    cols_b = _pad([pairs[p][1] for p in order])
    len_a = np.array([pairs[p][0].size for p in order])
    len_b = np.array([pairs[p][1].size for p in order])
    columns = np.arange(cols_b.shape[1] + 1, dtype=np.int32)
    d = np.tile(columns, (len(pairs), 1))
    distances = len_b.copy()  # pairs with an empty first sequence
    for i in range(1, rows_a.shape[1] + 1):
        active = np.count_nonzero(len_a >= i)
        d = d[:active]
        t = np.empty_like(d)
        t[:, 0] = i
        cost = cols_b[:active] != rows_a[:active, i - 1:i]
        t[:, 1:] = np.minimum(d[:, 1:] + 1, d[:, :-1] + cost)
        d = np.minimum.accumulate(t - columns, axis=1) + columns
        done = np.flatnonzero(len_a[:active] == i)
        distances[done] = d[done, len_b[done]]
    result = np.empty(len(pairs), dtype=np.intp)
    result[order] = distances
    return result


def _pad(sequences) -> np.ndarray:
    padded = np.full((len(sequences), max(s.size for s in sequences)), -1)
    for row, s in enumerate(sequences):
        padded[row, :s.size] = s
    return padded
