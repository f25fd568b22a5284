"""QS metrics on hand-made sequences; expected values worked out by hand from the formulas."""

import dataclasses
import math

import numpy as np
import pytest

from evoskill import qs

THESIS_VISITS = [6, 4, 5, 3, 1, 2, 1, 3, 5, 4, 6]  # thesis figure 4.5
THESIS = np.repeat(np.array(THESIS_VISITS) - 1, [4, 3, 5, 3, 3, 6, 3, 3, 5, 3, 4])
CLEAN = np.repeat([0, 1, 2], 4)
JITTERY = np.array([0, 0, 0, 0, 1, 0, 1, 1, 1, 1, 2, 2, 2, 2])


# --- transition sparsity -----------------------------------------------------------------

def test_clean_chain_is_perfectly_sparse():
    # One transition into a 4-sample run (not sporadic), the other into the final run;
    # D = 2 pairs <= D_free = 2 (S - 1).
    assert qs.transition_sparsity([CLEAN], 3, min_dwell=3) == 1.0


def test_jittery_sequence_scores_clearly_below_the_clean_one():
    # Runs 0(4) 1(1) 0(1) 1(4) 2(4): 4 transitions, the ones into 1(1) and 0(1) are sporadic
    # -> 1 - 2/4 = 0.5.  Pairs 0>1, 1>0, 1>2: D = 3 <= D_free = 4 -> chain-likeness 1.
    assert qs.transition_sparsity([JITTERY], 3, min_dwell=3) == pytest.approx(0.5)


def test_thesis_palindrome_uses_each_chain_edge_both_ways_at_no_cost():
    # No short runs; D = 10 (5 edges, both directions) = D_free = 2 (6 - 1).
    assert qs.transition_sparsity([THESIS], 6, min_dwell=3) == 1.0


def test_pairs_beyond_a_two_way_chain_cost_chain_likeness():
    # S = 3, all six pairs once each: the D_free = 4 most frequent carry 4/6 of the transitions,
    # the share every pair being equally frequent gives -> 0.  S = 4: 8 transitions over 7 pairs
    # (0 > 1 twice), the core of 6 carries 7/8 against a chance share of 6/12 -> 3/4.
    every_pair = np.repeat([0, 1, 2, 0, 2, 1, 0], 3)
    assert qs.transition_sparsity([every_pair], 3, min_dwell=3) == 0.0
    seven = np.repeat([0, 1, 2, 3, 0, 2, 0, 1, 3], 3)
    assert qs.transition_sparsity([seven], 4, min_dwell=3) == pytest.approx((7 / 8 - 1 / 2) / (1 - 1 / 2))


def test_a_rare_stray_pair_costs_in_proportion_to_how_rare_it_is():
    # A 3-state cycle walked 20 times (60 transitions over 3 pairs) and each of the other three
    # pairs once: the core of 4 pairs carries 61 of 63 -> (61/63 - 2/3) / (1 - 2/3).  Counting
    # distinct pairs would score this the same as every pair equally frequent (0).
    cycles = [0, 1, 2] * 20 + [0, 2, 1, 0]
    sequence = np.repeat(cycles, 3)
    expected = (61 / 63 - 2 / 3) / (1 - 2 / 3)
    assert qs.transition_sparsity([sequence], 3, min_dwell=3) == pytest.approx(expected)
    assert expected > 0.9


def test_short_final_run_is_not_sporadic():
    assert qs.transition_sparsity([[0, 0, 0, 1]], 2, min_dwell=3) == 1.0
    # The same short run followed by a return: 1 sporadic of 2 transitions; D = D_min = 2.
    assert qs.transition_sparsity([[0, 0, 0, 1, 0, 0, 0]], 2, min_dwell=3) == pytest.approx(0.5)


def test_a_short_run_on_the_way_to_another_state_is_a_passage_not_sporadic():
    # 0(3) 1(1) 2(3): the trail from 0 to 2 crosses 1 for one sample, as a return of a cycle
    # from its last state to its first crosses the states between them. No back-and-forth.
    assert qs.transition_sparsity([[0, 0, 0, 1, 2, 2, 2, 2]], 3, min_dwell=3) == 1.0
    # 0(3) 1(1) 0(3) 2(3): the short run returns to 0, and costs 1 of 3 transitions.
    assert qs.transition_sparsity([[0, 0, 0, 1, 0, 0, 0, 2, 2, 2]], 3, min_dwell=3) == pytest.approx(2 / 3)


def test_sparsity_pools_transitions_and_pairs_over_sequences():
    # Sequence 1 runs 0(3) 1(1) 0(3) 2(3): 3 transitions, 1 sporadic; sequence 2 runs 0(3) 2(3):
    # 1 transition -> 1 - 1/4.  Pairs 0>1, 1>0, 0>2: D = 3 <= D_free = 4.
    sequences = [[0, 0, 0, 1, 0, 0, 0, 2, 2, 2], [0, 0, 0, 2, 2, 2]]
    assert qs.transition_sparsity(sequences, 3, min_dwell=2) == pytest.approx(0.75)


def test_two_state_return_trip_is_a_two_way_chain():
    # S = 2: 0 > 1 > 0 has D = 2 = D_free = D_max.
    assert qs.transition_sparsity([[0, 0, 0, 1, 1, 1, 0, 0, 0]], 2, min_dwell=2) == 1.0


def test_fewer_pairs_than_a_chain_clip_to_one():
    # S = 3 over both sequences but only the pair 1 > 2: D = 1 < D_free = 4.
    assert qs.transition_sparsity([[0, 0], [1, 2]], 3, min_dwell=1) == 1.0


def test_no_transitions_is_neutral():
    assert qs.transition_sparsity([[1, 1, 1], [1]], 2, min_dwell=3) == 1.0


# --- symmetry ------------------------------------------------------------------------------

def test_palindrome_is_perfectly_symmetric():
    assert qs.symmetry([THESIS], min_dwell=1) == 1.0


def test_chain_without_return_and_the_mean_over_sequences():
    # v = 0,1,2 against 2,1,0: two substitutions -> 1 - 2/3.
    one_way = [0, 0, 1, 1, 2, 2]
    assert qs.symmetry([one_way], 1) == pytest.approx(1 / 3)
    assert qs.symmetry([[0, 0, 1, 1, 1, 2, 2, 1, 1, 0, 0, 0], one_way], 1) == pytest.approx(2 / 3)


def test_symmetry_is_judged_after_filtering_short_runs():
    states = [0, 0, 0, 1, 0, 0, 0, 2, 2, 2, 0, 0, 0]
    # min_dwell 2: the single 1 joins the 0s -> 0,2,0.  min_dwell 1: 0,1,0,2,0 against
    # 0,2,0,1,0 differs in 2 of 5 places (equal lengths, so no cheaper alignment).
    assert qs.symmetry([states], 2) == 1.0
    assert qs.symmetry([states], 1) == pytest.approx(0.6)


# --- consistency ----------------------------------------------------------------------------

def test_consistency_is_the_mean_over_pairs():
    # Visits 0,1,2 / 0,1,2 / 0,2: pair similarities 1, 1 - 1/3, 1 - 1/3.
    sequences = [[0, 0, 1, 1, 2, 2], [0, 1, 1, 1, 2], [0, 0, 0, 2, 2]]
    assert qs.consistency(sequences, 1) == pytest.approx((1 + 2 / 3 + 2 / 3) / 3)


def test_consistency_after_filtering_short_runs():
    sequences = [[0, 0, 0, 1, 0, 0, 2, 2, 2], [0, 0, 2, 2]]
    assert qs.consistency(sequences, 2) == 1.0
    # Visits 0,1,0,2 and 0,2: two deletions over max length 4.
    assert qs.consistency(sequences, 1) == pytest.approx(0.5)


def test_repetitions_visiting_states_in_opposite_order_disagree():
    assert qs.consistency([[0, 0, 1, 1], [1, 1, 0, 0]], 1) == 0.0


def test_one_sequence_is_consistent():
    assert qs.consistency([JITTERY], 1) == 1.0


@pytest.mark.parametrize("a, b, distance", [
    ("kitten", "sitting", 3), ("flaw", "lawn", 2), ("abc", "", 3), ("", "ab", 2),
    ("abc", "abc", 0),
])
def test_edit_distance_classics(a, b, distance):
    assert qs.edit_distance([ord(c) for c in a], [ord(c) for c in b]) == distance


# --- common start ---------------------------------------------------------------------------

@pytest.mark.parametrize("sequences, expected", [
    ([[0, 0, 1, 1], [0, 0, 2, 2], [0, 1, 1, 1]], 1.0),  # every repetition begins in state 0
    ([[0, 0, 1, 1], [1, 1, 0, 0], [2, 2, 0, 0], [0, 0, 2, 2]], 0.5),  # two of four begin in 0
    ([[2, 1, 1]], 1.0),                                   # one sequence
])
def test_common_start_is_the_share_beginning_in_the_most_common_state(sequences, expected):
    assert qs.common_start(sequences, 1) == pytest.approx(expected)


def test_common_start_ignores_a_short_first_run():
    # A one-sample flicker into state 2 is filtered out with min_dwell 2: both begin in 0.
    assert qs.common_start([[2, 0, 0, 0, 1, 1], [0, 0, 0, 1, 1]], 2) == 1.0
    assert qs.common_start([[2, 0, 0, 0, 1, 1], [0, 0, 0, 1, 1]], 1) == 0.5


def test_a_signal_at_random_phase_rarely_starts_in_common():
    # A sine cut into 4 states by quadrant, each recording at its own random phase.
    rng = np.random.default_rng(0)
    t = np.arange(400)
    phases = rng.uniform(0, 2 * np.pi, size=12)
    sequences = [(np.floor((2 * np.pi * t / 50 + phase) / (np.pi / 2)) % 4).astype(int)
                 for phase in phases]
    assert qs.common_start(sequences, 3) < 0.5


# --- determinacy, likelihood, recording independence, occupancy ----------------------------

def test_determinacy_is_one_minus_the_pooled_indeterminate_fraction():
    masks = [np.array([False, False, True, True]), np.array([False] * 5 + [True])]
    assert qs.determinacy(masks) == pytest.approx(1 - 3 / 10)


@pytest.mark.parametrize("masks, message", [([np.array([0, 1])], "boolean"),
                                            ([np.array([], dtype=bool)], "no samples")])
def test_determinacy_rejects_bad_masks(masks, message):
    with pytest.raises(ValueError, match=message):
        qs.determinacy(masks)


@pytest.mark.parametrize("gain, score", [(0.0, 0.5), (math.log(3), 0.75), (-math.log(3), 0.25),
                                         (math.inf, 1.0), (-math.inf, 0.0)])
def test_likelihood_gain_score(gain, score):
    assert qs.likelihood_gain_score(gain) == pytest.approx(score)


def test_likelihood_gain_nan_is_an_error():
    with pytest.raises(ValueError, match="NaN"):
        qs.likelihood_gain_score(float("nan"))


def test_recording_independence_of_partly_recording_specific_states():
    # Joint p(state, recording): 3/8, 1/8 / 1/8, 3/8; both marginals uniform (1 bit).
    # MI = 1 - H2(1/4) bits, NMI = MI / 1 bit, so 1 - NMI = H2(1/4).
    h = -(0.25 * math.log2(0.25) + 0.75 * math.log2(0.75))
    assert qs.recording_independence([[0, 0, 0, 1], [1, 1, 1, 0]]) == pytest.approx(h)


@pytest.mark.parametrize("sequences, expected", [
    ([[0, 0, 1, 1], [0, 0, 1, 1]], 1.0),  # same states in every recording
    ([[0, 0], [1, 1]], 0.0),              # each recording its own state
    ([[1, 1, 1], [1, 1]], 1.0),           # constant states say nothing about the recording
    ([[0, 1, 1]], 1.0),                   # one recording
])
def test_recording_independence_extremes(sequences, expected):
    assert qs.recording_independence(sequences) == pytest.approx(expected)


@pytest.mark.parametrize("seed", range(40))
def test_recording_independence_equals_scikit_learns_nmi_to_the_bit(seed):
    """The metric builds scikit-learn's NMI from a dense contingency table; labels sparse,
    constant or shared by every recording included."""
    from sklearn.metrics import normalized_mutual_info_score

    rng = np.random.default_rng(seed)
    n_states = int(rng.integers(1, 9))
    sequences = [rng.integers(0, n_states, int(rng.integers(1, 300))) for _ in range(int(rng.integers(2, 6)))]
    if seed % 4 == 1:
        sequences = [1000 * s for s in sequences]
    if seed % 4 == 2:
        sequences = [np.full(len(s), 2) for s in sequences]
    recording = np.concatenate([np.full(len(s), i) for i, s in enumerate(sequences)])
    nmi = normalized_mutual_info_score(recording, np.concatenate(sequences), average_method="arithmetic")
    assert qs.recording_independence(sequences) == float(np.clip(1.0 - nmi, 0.0, 1.0))


def test_occupancy_and_visited_count():
    assert qs.n_visited([[0, 1, 0], [1]]) == 2
    assert qs.occupancy([[0, 1, 0], [1]], n_states=4) == 0.5


# --- degeneracy guard -----------------------------------------------------------------------

# --- distinctness (the merge test) -----------------------------------------------------------
@pytest.mark.parametrize("pairs, separated, expected", [
    ([[0, 1], [1, 2], [2, 3]], [True, True, True], 1.0),  # every tested pair told apart
    ([[0, 1], [1, 2], [2, 3]], [False, True, True], 3 / 4),  # 0 and 1 count as one
    ([[0, 1], [1, 2], [2, 3]], [False, False, True], 2 / 4),  # 0, 1, 2 joined through 1
    ([[0, 3], [1, 2]], [False, False], 2 / 4),  # two joined pairs
    (np.empty((0, 2)), [], 1.0),  # nothing tested: every state counts
])
def test_distinctness_counts_the_groups_of_states_not_told_apart(pairs, separated, expected):
    assert qs.distinctness(4, pairs, separated) == pytest.approx(expected)


@pytest.mark.parametrize("pairs, separated, message", [
    ([[0, 4]], [True], "states 0..3"),
    ([[0, 1]], [True, False], "one value per pair"),
])
def test_distinctness_rejects_bad_pairs(pairs, separated, message):
    with pytest.raises(ValueError, match=message):
        qs.distinctness(4, pairs, separated)


@pytest.mark.parametrize("sequences, n_states, features, reason", [
    ([[2, 2, 2], [2, 2]], 3, None, "one state"),
    ([[0, 1, 0]], 3, None, "state 2 never visited"),
    ([[0, 2, 2], [2, 0]], 3, None, "state 1 never visited"),
    ([[0, 1]], 2, np.ones((5, 3)), "features constant"),
    ([[0, 0]], 2, np.ones((2, 1)), "features constant"),  # the root cause comes first
    ([[0, 1]], 2, 1e3 + 1e-13 * np.arange(4.0)[:, None], "features constant"),
    ([[0, 1]], 2, np.ones((4, 0)), "no features"),
])
def test_degenerate_segmentations_are_named(sequences, n_states, features, reason):
    assert qs.degenerate_reason(sequences, n_states, features) == reason


def test_healthy_segmentation_has_no_degeneracy():
    features = np.column_stack([np.ones(6), np.arange(6.0)])
    assert qs.degenerate_reason([CLEAN, JITTERY], 3, features) is None
    assert qs.degenerate_reason([CLEAN], 3) is None


# --- combining ------------------------------------------------------------------------------

METRICS = {"transition_sparsity": 0.5, "consistency": 0.8, "symmetry": 0.0}


def test_combine_is_a_weighted_geometric_mean():
    weights = {"transition_sparsity": 2, "consistency": 1}
    assert qs.combine(METRICS, weights) == pytest.approx((0.5 ** 2 * 0.8) ** (1 / 3))


def test_zero_weight_ignores_symmetry():
    weights = {"transition_sparsity": 1, "consistency": 1, "symmetry": 0}
    assert qs.combine(METRICS, weights) == pytest.approx(math.sqrt(0.5 * 0.8))


def test_a_weighted_zero_metric_is_floored_not_fatal():
    weights = {"consistency": 1, "symmetry": 1}
    assert qs.combine(METRICS, weights) == pytest.approx(math.sqrt(0.8 * qs.FLOOR))


def test_misspelt_weight_name_suggests_the_metric():
    with pytest.raises(ValueError, match="unknown metric 'symetry'.*did you mean 'symmetry'"):
        qs.combine(METRICS, {"symetry": 1})


@pytest.mark.parametrize("metrics, weights, message", [
    (METRICS, {"symmetry": 0, "consistency": 0}, "all metric weights are zero"),
    (METRICS, {"consistency": -1}, "finite and >= 0"),
    (METRICS, {"consistency": math.nan}, "finite and >= 0"),
    ({"consistency": 1.5}, {"consistency": 1}, r"\[0, 1\]"),
    ({"consistency": math.nan}, {"consistency": 1}, r"\[0, 1\]"),
])
def test_combine_rejects_bad_weights_and_metrics(metrics, weights, message):
    with pytest.raises(ValueError, match=message):
        qs.combine(metrics, weights)


def test_qs_metrics_holds_every_metric_and_combines():
    sequences = [CLEAN, JITTERY]
    masks = [np.zeros(CLEAN.size, bool), np.arange(JITTERY.size) < 7]
    metrics = qs.QSMetrics.compute(sequences, 4, min_dwell=3, indeterminate_masks=masks,
                                   likelihood_gain=0.0)
    values = metrics.as_dict()
    assert list(values) == [f.name for f in dataclasses.fields(qs.QSMetrics)]
    assert values["determinacy"] == pytest.approx(1 - 7 / 26)
    assert values["likelihood"] == pytest.approx(0.5)
    assert values["occupancy"] == pytest.approx(3 / 4)
    # Runs 0(4) 1(4) 2(4) and 0(4) 1(1) 0(1) 1(4) 2(4): 6 transitions, 2 sporadic; D = 3 <= D_free = 4.
    assert values["transition_sparsity"] == pytest.approx(1 - 2 / 6)
    assert values["consistency"] == 1.0  # both filter to 0,1,2
    assert qs.combine(values, {"likelihood": 1, "determinacy": 1}) == pytest.approx(
        math.sqrt(0.5 * (1 - 7 / 26)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        metrics.symmetry = 1.0


@pytest.mark.parametrize("call, message", [
    (lambda: qs.symmetry(np.array([0, 1, 0]), 1), "list of per-sequence"),
    (lambda: qs.consistency([], 1), "at least one sequence"),
    (lambda: qs.transition_sparsity([[0, 5]], 3, 1), "out of range for n_states=3"),
    (lambda: qs.transition_sparsity([[0, 1]], 0, 1), "n_states"),
    (lambda: qs.symmetry([[0, 1]], 1.5), "min_dwell"),
    (lambda: qs.occupancy([[0.5, 1]], 2), "integer"),
])
def test_metrics_reject_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()
