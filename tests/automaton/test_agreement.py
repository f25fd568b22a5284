import itertools
import json

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

from evoskill.automaton.agreement import agreement, matched_accuracy, matched_transitions, transition_scores
from evoskill.cli import main
from evoskill.fitness import Settings, segment


def brute_force_accuracy(labels, states) -> float:
    """Try every one-to-one map from states to labels (unmapped states count as wrong)."""
    labels, states = np.asarray(labels), np.asarray(states)
    label_values, state_values = np.unique(labels), np.unique(states)
    counts = {(s, lab): np.count_nonzero((states == s) & (labels == lab)) for s in state_values for lab in label_values}
    slots = list(label_values) + [None] * len(state_values)
    best = max(
        sum(counts.get((s, lab), 0) for s, lab in zip(state_values, image))
        for image in itertools.permutations(slots, len(state_values))
    )
    return best / len(labels)


def test_matched_accuracy_by_hand():
    assert matched_accuracy([0, 0, 1, 1, 2, 2], [5, 5, 3, 3, 3, 4]) == pytest.approx(5 / 6)
    # More states than labels: one state per label, the extra state's samples are wrong.
    assert matched_accuracy([0, 0, 0, 0], [0, 0, 1, 1]) == 0.5
    # More labels than states.
    assert matched_accuracy([1, 2, 3, 3], [7, 7, 7, 7]) == 0.5


def test_matched_accuracy_equals_the_brute_force_maximum():
    rng = np.random.default_rng(3)
    for _ in range(20):
        labels, states = rng.integers(0, 3, 40), rng.integers(0, rng.integers(2, 5), 40)
        assert matched_accuracy(labels, states) == pytest.approx(brute_force_accuracy(labels, states))


def test_transition_matching_is_one_to_one_within_the_tolerance():
    assert matched_transitions([10, 20], [12, 13, 30], 3) == 1  # 12 and 13 cannot both match 10
    assert matched_transitions([10, 20], [13, 17], 3) == 2  # both ends of the tolerance count
    assert matched_transitions([10, 20], [14, 17], 3) == 1  # 14 is 4 away from 10
    # Matching nearest-first would pair 14 with 12 and leave 10 alone; the maximum matching finds 2.
    assert matched_transitions([10, 14], [12, 17], 3) == 2
    assert matched_transitions([], [5], 3) == 0


def test_transition_scores_pool_recordings_and_handle_empty_sides():
    assert transition_scores([[10, 20], [5]], [[11], [5, 50]], 2) == pytest.approx((2 / 3, 2 / 3, 2 / 3))
    assert transition_scores([[]], [[]], 2) == (1.0, 1.0, 1.0)
    assert transition_scores([[10]], [[]], 2) == (1.0, 0.0, 0.0)


def test_transition_points_are_measured_in_the_recordings_own_samples():
    labels = [np.array([1, 1, 2, 2])]
    states = [np.array([0, 1, 1, 1])]
    near = agreement(states, labels, [np.array([0, 1, 2, 3])], tolerance=1, n_states=2)
    far = agreement(states, labels, [np.array([0, 10, 20, 30])], tolerance=1, n_states=2)
    assert near.transition_f1 == 1.0 and far.transition_f1 == 0.0
    assert near.accuracy == far.accuracy == 0.75 and near.n_states_used == 2 and near.n_labels == 2


def independent_transition_f1(labels, states, tolerance):
    matched = n_ref = n_pred = 0
    for lab, st in zip(labels, states):
        ref = np.flatnonzero(np.diff(lab) != 0) + 1
        pred = np.flatnonzero(np.diff(st) != 0) + 1
        n_ref, n_pred = n_ref + len(ref), n_pred + len(pred)
        if len(ref) and len(pred):
            cost = (np.abs(ref[:, None] - pred[None, :]) > tolerance).astype(float)
            rows, cols = linear_sum_assignment(cost)
            matched += int(np.sum(cost[rows, cols] == 0))
    precision, recall = matched / n_pred, matched / n_ref
    return 2 * precision * recall / (precision + recall)


def test_evaluate_on_the_wiping_data_matches_an_independent_computation(
    wiping, wiping_path, wiping_automaton, tmp_path, capsys
):
    path = tmp_path / "automaton.json"
    wiping_automaton.save(path)
    assert main(["evaluate", str(path), str(wiping_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    # Independently: the fitted segmentation's raw states against the raw label column.
    states = segment(wiping_automaton.candidate, wiping, Settings()).states
    labels = np.concatenate([r.labels for r in wiping.recordings])
    boundaries = np.cumsum([len(r) for r in wiping.recordings])[:-1]
    assert result["n_samples"] == len(labels) == len(states)
    assert result["nmi"] == pytest.approx(normalized_mutual_info_score(labels, states), abs=1e-12)
    assert result["ari"] == pytest.approx(adjusted_rand_score(labels, states), abs=1e-12)
    assert result["accuracy"] == pytest.approx(brute_force_accuracy(labels, states), abs=1e-12)
    assert result["tolerance"] == wiping_automaton.min_dwell == 46  # 0.5 s at 91.79 Hz
    expected_f1 = independent_transition_f1(np.split(labels, boundaries), np.split(states, boundaries), 46)
    assert result["transition_f1"] == pytest.approx(expected_f1, abs=1e-12)
    assert result["n_states"] == 3 and result["n_labels"] == len(np.unique(labels))
