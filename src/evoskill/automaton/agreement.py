"""Agreement between decoded QS sequences and reference labels (``evoskill evaluate``).

- **Accuracy after optimal matching**: states and labels are paired one to one so that the most
  samples agree (Hungarian algorithm, ``scipy.optimize.linear_sum_assignment`` on the
  contingency table). With more states than labels, the states left unpaired count as wrong for
  every sample they hold, so splitting a labelled segment into two states costs accuracy; with
  more labels than states, the unpaired labels' samples are wrong.
- **NMI** and **ARI**: ``sklearn.metrics.normalized_mutual_info_score`` (arithmetic mean) and
  ``adjusted_rand_score`` on the pooled samples.
- **Transition-point F1**: the samples where a sequence changes state, against those where its
  labels change. Each reference transition is matched to at most one predicted transition, and
  each predicted one to at most one reference, when they are at most ``tolerance`` samples apart;
  the matching is a maximum one (``scipy.sparse.csgraph.maximum_bipartite_matching``), per
  recording, and the counts are pooled over recordings. Precision = matched / predicted,
  recall = matched / reference; either is 1 when its denominator is 0, so two sequences without
  transitions agree perfectly.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score
from sklearn.metrics.cluster import contingency_matrix

from evoskill import qs


@dataclass(frozen=True)
class Agreement:
    accuracy: float
    nmi: float
    ari: float
    transition_precision: float
    transition_recall: float
    transition_f1: float
    tolerance: int  # samples
    n_states: int  # of the automaton
    n_states_used: int  # states that occur in the decoded sequences
    n_labels: int
    n_samples: int

    def as_dict(self) -> dict:
        return asdict(self)


def matched_accuracy(labels, states) -> float:
    """Fraction of samples whose state is paired with their label by the best one-to-one map."""
    table = contingency_matrix(labels, states)
    rows, columns = linear_sum_assignment(table, maximize=True)
    return float(table[rows, columns].sum() / table.sum())


def matched_transitions(reference, predicted, tolerance: int) -> int:
    """Size of a maximum one-to-one matching of points at most ``tolerance`` apart."""
    reference, predicted = np.asarray(reference), np.asarray(predicted)
    if reference.size == 0 or predicted.size == 0:
        return 0
    close = np.abs(reference[:, None] - predicted[None, :]) <= tolerance
    matching = maximum_bipartite_matching(csr_matrix(close), perm_type="column")
    return int(np.count_nonzero(matching >= 0))


def transition_scores(reference: list, predicted: list, tolerance: int) -> tuple[float, float, float]:
    """Pooled (precision, recall, F1) of per-recording transition points."""
    matched = sum(matched_transitions(r, p, tolerance) for r, p in zip(reference, predicted, strict=True))
    n_reference, n_predicted = sum(len(r) for r in reference), sum(len(p) for p in predicted)
    precision = matched / n_predicted if n_predicted else 1.0
    recall = matched / n_reference if n_reference else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return precision, recall, f1


def change_points(sequence, t) -> np.ndarray:
    """``t`` at the samples where ``sequence`` differs from the previous sample."""
    codes = np.unique(np.asarray(sequence), return_inverse=True)[1]
    return np.asarray(t)[qs.transition_points(codes)]


def agreement(states: list, labels: list, t: list, tolerance: int, n_states: int) -> Agreement:
    """Compare per-recording state sequences with label sequences; ``t`` places each sample in
    its recording's own sampling (transition points and the tolerance are measured there)."""
    pooled_states, pooled_labels = np.concatenate(states), np.concatenate(labels)
    precision, recall, f1 = transition_scores(
        [change_points(s, ts) for s, ts in zip(labels, t)],
        [change_points(s, ts) for s, ts in zip(states, t)],
        tolerance,
    )
    return Agreement(
        accuracy=matched_accuracy(pooled_labels, pooled_states),
        nmi=float(normalized_mutual_info_score(pooled_labels, pooled_states)),
        ari=float(adjusted_rand_score(pooled_labels, pooled_states)),
        transition_precision=precision,
        transition_recall=recall,
        transition_f1=f1,
        tolerance=int(tolerance),
        n_states=int(n_states),
        n_states_used=int(np.unique(pooled_states).size),
        n_labels=int(np.unique(pooled_labels).size),
        n_samples=int(pooled_states.size),
    )
