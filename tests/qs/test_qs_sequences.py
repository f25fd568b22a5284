"""QS sequences: hardening, run-length views, short-run filtering, transition matrices."""

import numpy as np
import pytest

from evoskill import qs

# Rows: determinate 0; indeterminate (max 0.48 < level); determinate 2;
# indeterminate (max 0.4 < level); determinate 1.
MEMBERSHIPS = np.array([
    [0.80, 0.10, 0.10],
    [0.48, 0.47, 0.05],
    [0.10, 0.20, 0.70],
    [0.40, 0.30, 0.30],
    [0.30, 0.60, 0.10],
])


def test_indeterminate_samples_keep_the_last_determinate_state():
    states, indeterminate = qs.harden_memberships(MEMBERSHIPS, level=0.5, margin=0.1)
    np.testing.assert_array_equal(states, [0, 0, 2, 2, 1])
    np.testing.assert_array_equal(indeterminate, [False, True, False, True, False])


def test_indeterminate_region_gives_its_determinacy():
    _, indeterminate = qs.harden_memberships(MEMBERSHIPS)
    assert qs.determinacy([indeterminate]) == pytest.approx(1 - 2 / 5)


def test_margin_to_runner_up_makes_a_sample_indeterminate():
    # Possibilistic typicalities: both high (0.9 vs 0.85, margin 0.05 < 0.1) is indeterminate.
    U = np.array([[0.2, 0.9], [0.9, 0.85], [0.95, 0.1]])
    states, indeterminate = qs.harden_memberships(U, level=0.5, margin=0.1)
    np.testing.assert_array_equal(indeterminate, [False, True, False])
    np.testing.assert_array_equal(states, [1, 1, 0])


def test_leading_indeterminate_samples_take_the_first_determinate_state():
    U = np.array([[0.40, 0.35, 0.25], [0.45, 0.30, 0.25], [0.10, 0.80, 0.10]])
    states, indeterminate = qs.harden_memberships(U)
    np.testing.assert_array_equal(states, [1, 1, 1])
    np.testing.assert_array_equal(indeterminate, [True, True, False])


def test_no_determinate_sample_falls_back_to_argmax():
    U = np.array([[0.40, 0.35, 0.25], [0.20, 0.45, 0.35]])
    states, indeterminate = qs.harden_memberships(U)
    np.testing.assert_array_equal(states, [0, 1])
    assert indeterminate.all()


def test_hardening_does_not_fill_across_sequences():
    # Sequence 1: determinate 0, indeterminate.  Sequence 2: indeterminate, determinate 2.
    U = np.array([[0.9, 0.05, 0.05], [0.4, 0.3, 0.3], [0.4, 0.3, 0.3], [0.1, 0.1, 0.8]])
    states, _ = qs.harden_memberships(U, lengths=[2, 2])
    np.testing.assert_array_equal(states, [0, 0, 2, 2])
    joined, _ = qs.harden_memberships(U)
    np.testing.assert_array_equal(joined, [0, 0, 0, 2])


def test_a_sequence_without_determinate_samples_keeps_argmax_next_to_others():
    U = np.array([[0.9, 0.1], [0.52, 0.48], [0.47, 0.53]])
    states, _ = qs.harden_memberships(U, lengths=[1, 2])
    np.testing.assert_array_equal(states, [0, 0, 1])


def test_one_cluster_counts_the_runner_up_as_zero():
    states, indeterminate = qs.harden_memberships(np.array([[0.9], [0.3]]))
    np.testing.assert_array_equal(states, [0, 0])
    np.testing.assert_array_equal(indeterminate, [False, True])


def test_posteriors_keep_the_viterbi_path_and_flag_small_margins():
    gamma = np.array([[0.9, 0.1], [0.52, 0.48], [0.2, 0.8]])
    path = np.array([0, 1, 1])
    states, indeterminate = qs.harden_posteriors(gamma, path)
    np.testing.assert_array_equal(states, path)
    np.testing.assert_array_equal(indeterminate, [False, True, False])
    states[0] = 1
    assert path[0] == 0


@pytest.mark.parametrize("call, message", [
    (lambda: qs.harden_memberships(MEMBERSHIPS, lengths=[2, 2]), "lengths sum to 4"),
    (lambda: qs.harden_memberships(MEMBERSHIPS, lengths=[5, 0]), "at least 1"),
    (lambda: qs.harden_memberships(MEMBERSHIPS, level=1.5), "level"),
    (lambda: qs.harden_memberships(MEMBERSHIPS, margin=-0.1), "margin"),
    (lambda: qs.harden_memberships(np.full((2, 2), np.nan)), "finite"),
    (lambda: qs.harden_memberships(np.ones(3)), "2-D"),
    (lambda: qs.harden_posteriors(MEMBERSHIPS, [0, 1]), "path has 2 samples"),
    (lambda: qs.harden_posteriors(MEMBERSHIPS, [0, 1, 2, 3, 0]), "out of range"),
    (lambda: qs.runs([0.0, 1.0]), "integer"),
    (lambda: qs.runs([0, -1]), "non-negative"),
    (lambda: qs.runs([]), "non-empty"),
    (lambda: qs.filter_short_runs([0, 1], 0), "min_dwell"),
    (lambda: qs.transition_matrix([[0, 3]], 3), "out of range"),
])
def test_bad_input_is_rejected_with_a_message(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_runs_encode_values_starts_and_dwell():
    values, starts, dwell = qs.runs([5, 5, 3, 3, 3, 5])
    np.testing.assert_array_equal(values, [5, 3, 5])
    np.testing.assert_array_equal(starts, [0, 2, 5])
    np.testing.assert_array_equal(dwell, [2, 3, 1])


def test_runs_end_at_sequence_boundaries():
    values, starts, dwell = qs.runs([5, 5, 3, 3, 3, 5], lengths=[3, 3])
    np.testing.assert_array_equal(values, [5, 3, 3, 5])
    np.testing.assert_array_equal(starts, [0, 2, 3, 5])
    np.testing.assert_array_equal(dwell, [2, 1, 2, 1])
    np.testing.assert_array_equal(qs.dwell_times([5, 5, 3, 3, 3, 5], [3, 3]), [2, 1, 2, 1])


def test_collapse_gives_the_thesis_visit_sequence():
    visits = [6, 4, 5, 3, 1, 2, 1, 3, 5, 4, 6]
    states = np.repeat(visits, [3, 1, 4, 2, 2, 5, 2, 2, 4, 1, 3])
    np.testing.assert_array_equal(qs.collapse(states), visits)


def test_sequence_starts_are_not_transition_points():
    states = [5, 5, 3, 3, 3, 5]
    np.testing.assert_array_equal(qs.transition_points(states), [2, 5])
    np.testing.assert_array_equal(qs.transition_points(states, lengths=[2, 4]), [5])


def test_split_cuts_by_lengths():
    parts = qs.split(np.arange(5), [2, 3])
    assert [p.tolist() for p in parts] == [[0, 1], [2, 3, 4]]


@pytest.mark.parametrize("states, expected", [
    ([0, 0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0]),           # blip absorbed by preceding run
    ([1, 0, 0, 0, 2, 2, 2], [0, 0, 0, 0, 2, 2, 2]),           # first run absorbed by following
    ([1, 2, 0, 0, 0], [0, 0, 0, 0, 0]),                       # several leading short runs
    ([0, 0, 0, 1, 2, 3, 3, 3], [0, 0, 0, 0, 0, 3, 3, 3]),     # chain of short runs
    ([0, 0, 1, 1, 2], [0, 0, 1, 1, 1]),                       # short final run
    ([0, 1, 0], [0, 1, 0]),                                   # nothing long: unchanged
])
def test_filter_short_runs(states, expected):
    np.testing.assert_array_equal(qs.filter_short_runs(states, 2), expected)


def test_filter_short_runs_min_dwell_one_changes_nothing():
    states = np.array([0, 1, 0, 2, 2, 1])
    np.testing.assert_array_equal(qs.filter_short_runs(states, 1), states)


def test_filter_short_runs_respects_sequence_boundaries():
    # Joined, the two samples of state 1 form a run of 2; per sequence each is a run of 1.
    states = [0, 0, 0, 1, 1, 2, 2, 2]
    np.testing.assert_array_equal(qs.filter_short_runs(states, 2, [4, 4]),
                                  [0, 0, 0, 0, 2, 2, 2, 2])
    np.testing.assert_array_equal(qs.filter_short_runs(states, 2), states)


def test_transition_matrix_rows_and_sequence_boundaries():
    # Pairs 0-0, 0-1, 1-1, 1-2 and 2-2, 2-0; the 2 -> 2 across the boundary must not count.
    A = qs.transition_matrix([[0, 0, 1, 1, 2], [2, 2, 0]], n_states=4)
    np.testing.assert_allclose(A, [[0.5, 0.5, 0, 0], [0, 0.5, 0.5, 0],
                                   [0.5, 0, 0.5, 0], [0, 0, 0, 0]])


def test_transition_matrix_without_self_transitions():
    A = qs.transition_matrix([[0, 0, 1, 1, 2], [2, 2, 0]], n_states=4, include_self=False)
    np.testing.assert_allclose(A, [[0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 0]])


def test_transition_matrix_of_single_samples_is_all_zero():
    np.testing.assert_array_equal(qs.transition_matrix([[1], [0]], 2), np.zeros((2, 2)))


def test_lengths_are_checked_as_the_hmm_checks_them():
    """One check_lengths (evoskill.validation) for QS and HMM: whole floats are lengths, half samples are not."""
    from evoskill.validation import check_lengths

    assert check_lengths([2.0, 1.0], 3).tolist() == [2, 1]
    with pytest.raises(ValueError, match="integers"):
        check_lengths([2.5, 0.5], 3)
    with pytest.raises(ValueError, match="at least one sample"):
        check_lengths([3, 0], 3)
