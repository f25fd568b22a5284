"""Property tests: metrics stay in [0, 1] and ignore state labels; fast paths match loops."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from evoskill import qs

FAST = settings(max_examples=60, deadline=None)


@st.composite
def labelled_sequences(draw, max_states=5, max_sequences=5, max_length=30):
    """(sequences, n_states, permutation of the labels)."""
    n_states = draw(st.integers(1, max_states))
    label = st.integers(0, n_states - 1)
    # Runs of random labels and lengths, so that both jitter and long dwells occur.
    run = st.tuples(label, st.integers(1, 6))
    sequences = draw(st.lists(st.lists(run, min_size=1, max_size=max_length // 3),
                              min_size=1, max_size=max_sequences))
    arrays = [np.repeat([v for v, _ in s], [n for _, n in s]) for s in sequences]
    permutation = np.array(draw(st.permutations(range(n_states))))
    return arrays, n_states, permutation


def all_metrics(sequences, n_states, min_dwell):
    return {
        "transition_sparsity": qs.transition_sparsity(sequences, n_states, min_dwell),
        "symmetry": qs.symmetry(sequences, min_dwell),
        "consistency": qs.consistency(sequences, min_dwell),
        "recording_independence": qs.recording_independence(sequences),
        "occupancy": qs.occupancy(sequences, n_states),
    }


@FAST
@given(labelled_sequences(), st.integers(1, 4))
def test_metrics_lie_in_unit_interval_and_ignore_labels(case, min_dwell):
    sequences, n_states, permutation = case
    metrics = all_metrics(sequences, n_states, min_dwell)
    relabelled = all_metrics([permutation[s] for s in sequences], n_states, min_dwell)
    for name, value in metrics.items():
        assert 0.0 <= value <= 1.0, name
        assert math.isclose(value, relabelled[name], abs_tol=1e-12), name
    reason = qs.degenerate_reason(sequences, n_states)
    assert (reason is None) == (qs.degenerate_reason([permutation[s] for s in sequences],
                                                     n_states) is None)


@FAST
@given(st.lists(st.lists(st.booleans(), min_size=1, max_size=20), min_size=1, max_size=4))
def test_determinacy_lies_in_unit_interval(masks):
    assert 0.0 <= qs.determinacy([np.array(m) for m in masks]) <= 1.0


@FAST
@given(st.floats(allow_nan=False))
def test_likelihood_score_lies_in_unit_interval(gain):
    assert 0.0 <= qs.likelihood_gain_score(gain) <= 1.0


@FAST
@given(st.dictionaries(st.sampled_from(["a", "b", "c", "d"]),
                       st.tuples(st.floats(0, 1), st.floats(0.01, 10)), min_size=1))
def test_combine_lies_between_the_weighted_metrics(entries):
    metrics = {name: value for name, (value, _) in entries.items()}
    weights = {name: weight for name, (_, weight) in entries.items()}
    floored = [max(v, qs.FLOOR) for v in metrics.values()]
    combined = qs.combine(metrics, weights)
    assert min(floored) * (1 - 1e-12) <= combined <= max(floored) * (1 + 1e-12)
    assert 0.0 <= combined <= 1.0


# --- fast paths against plain loops --------------------------------------------------------

def loop_edit_distance(a, b):
    previous = list(range(len(b) + 1))
    for i, x in enumerate(a, start=1):
        current = [i]
        for j, y in enumerate(b, start=1):
            current.append(min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (x != y)))
        previous = current
    return previous[-1]


@FAST
@given(st.lists(st.integers(0, 3), max_size=12), st.lists(st.integers(0, 3), max_size=12))
def test_edit_distance_matches_the_textbook_recursion(a, b):
    assert qs.edit_distance(a, b) == loop_edit_distance(a, b)


def loop_harden(U, level, margin):
    """Thesis 4.4 read literally, one sample at a time."""
    best = U.argmax(axis=1)
    top = np.sort(U, axis=1)
    runner_up = top[:, -2] if U.shape[1] > 1 else np.zeros(len(U))
    indeterminate = (top[:, -1] < level) | (top[:, -1] - runner_up < margin)
    if indeterminate.all():
        return best, indeterminate
    states = best.copy()
    last = best[np.flatnonzero(~indeterminate)[0]]
    for t in range(len(U)):
        if not indeterminate[t]:
            last = best[t]
        states[t] = last
    return states, indeterminate


@FAST
@given(st.integers(0, 2 ** 32 - 1), st.lists(st.integers(1, 15), min_size=1, max_size=4),
       st.integers(1, 4), st.floats(0, 1), st.floats(0, 0.5))
def test_hardening_matches_a_loop_per_sequence_and_ignores_column_order(
        seed, lengths, n_clusters, level, margin):
    rng = np.random.default_rng(seed)
    U = rng.dirichlet(np.ones(n_clusters), size=sum(lengths))
    states, indeterminate = qs.harden_memberships(U, level, margin, lengths)
    expected = [loop_harden(u, level, margin) for u in np.split(U, np.cumsum(lengths)[:-1])]
    np.testing.assert_array_equal(states, np.concatenate([s for s, _ in expected]))
    np.testing.assert_array_equal(indeterminate, np.concatenate([i for _, i in expected]))
    # Column j of the shuffled U is column order[j]: cluster k is now called inverse[k].
    order = rng.permutation(n_clusters)
    shuffled_states, shuffled_indeterminate = qs.harden_memberships(U[:, order], level, margin,
                                                                    lengths)
    np.testing.assert_array_equal(shuffled_states, np.argsort(order)[states])
    np.testing.assert_array_equal(shuffled_indeterminate, indeterminate)


@FAST
@given(labelled_sequences(max_length=40), st.integers(1, 5))
def test_filtered_runs_are_long_and_sequences_do_not_bleed(case, min_dwell):
    sequences, _, _ = case
    lengths = [s.size for s in sequences]
    joined = qs.filter_short_runs(np.concatenate(sequences), min_dwell, lengths)
    for original, filtered in zip(sequences, qs.split(joined, lengths)):
        np.testing.assert_array_equal(filtered, qs.filter_short_runs(original, min_dwell))
        if qs.dwell_times(original).max() >= min_dwell:
            assert qs.dwell_times(filtered).min() >= min_dwell
            assert set(filtered) <= set(original)
        else:
            np.testing.assert_array_equal(filtered, original)
        np.testing.assert_array_equal(qs.filter_short_runs(filtered, min_dwell), filtered)


@FAST
@given(labelled_sequences())
def test_transition_matrix_rows_are_distributions_or_empty(case):
    sequences, n_states, _ = case
    for include_self in (True, False):
        A = qs.transition_matrix(sequences, n_states, include_self)
        sums = A.sum(axis=1)
        assert np.all(np.isclose(sums, 1.0) | (sums == 0.0))
        assert np.all(A >= 0)
