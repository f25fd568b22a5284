"""Group gains (how well the states explain each group), the selection coherence and support."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evoskill.qs.explained import VARIANCE_FLOOR, group_gains, selection_coherence, selection_support


def test_gain_of_a_column_the_states_separate_and_one_they_do_not():
    states = np.array([0, 0, 1, 1])
    X = np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 0.0], [2.0, 2.0]])
    gains = group_gains(states, X, {"separated": [0], "independent": [1], "both": [0, 1]})
    # Column 0: total variance 1, within-state variance 0 (floored); column 1: 1 and 1.
    assert gains["separated"] == pytest.approx(0.5 * (math.log(1.0) - math.log(VARIANCE_FLOOR)))
    assert gains["independent"] == pytest.approx(0.0)
    assert gains["both"] == pytest.approx(gains["separated"] / 2)


def test_gain_is_the_mean_log_variance_reduction():
    rng = np.random.default_rng(0)
    states = rng.integers(0, 3, 500)
    X = rng.normal(size=(500, 3)) + np.array([0.0, 1.0, 3.0])[states][:, None] * [1, 0, 2]
    gains = group_gains(states, X, {"g": slice(0, 3)})
    expected = []
    for d in range(3):
        within = sum((states == q).mean() * math.log(X[states == q, d].var()) for q in range(3))
        expected.append(0.5 * (math.log(X[:, d].var()) - within))
    assert gains["g"] == pytest.approx(np.mean(expected))


def test_gains_ignore_state_labels():
    rng = np.random.default_rng(1)
    states = rng.integers(0, 4, 200)
    X = rng.normal(size=(200, 2)) + states[:, None]
    groups = {"a": [0], "b": [1]}
    assert group_gains(states, X, groups) == pytest.approx(group_gains((states + 2) % 4 * 3, X, groups))


def test_gains_reject_mismatched_shapes():
    with pytest.raises(ValueError, match="shape"):
        group_gains(np.array([0, 1, 1]), np.zeros((4, 2)), {"a": [0]})


@pytest.mark.parametrize("selected, expected", [
    ({"a", "b"}, 0.95),  # b explained almost as well as a; c hardly: a clean selection
    ({"a"}, 0.05),       # b belongs to the skill but is left out
    ({"a", "b", "c"}, 0.05),  # c is a passenger
    ({"c"}, 0.0),        # the selected group is the worst explained, a is left out
])
def test_selection_coherence(selected, expected):
    gains = {"a": 2.0, "b": 1.9, "c": 0.1}
    assert selection_coherence(gains, selected) == pytest.approx(expected)


def test_selection_coherence_without_any_explained_group_is_zero():
    assert selection_coherence({"a": 0.0, "b": 0.0}, {"a"}) == 0.0


@pytest.mark.parametrize("score", [selection_coherence, lambda gains, selected: selection_support(gains, {}, selected)])
def test_selection_scores_reject_unknown_groups(score):
    with pytest.raises(ValueError, match=r"\['z'\] have no gain"):
        score({"a": 1.0}, {"a", "z"})


@settings(max_examples=80, deadline=None)
@given(st.dictionaries(st.sampled_from("abcdef"), st.floats(0, 10), min_size=1),
       st.data())
def test_selection_coherence_stays_in_unit_interval(gains, data):
    selected = data.draw(st.sets(st.sampled_from(sorted(gains)), min_size=1))
    assert 0.0 <= selection_coherence(gains, selected) <= 1.0


GAINS = {"a": 2.0, "b": 1.9, "c": 0.1}
SHARES = {"a": 0.9, "b": 1.0, "c": 0.0}  # of each group's gain, what the other selected groups keep


@pytest.mark.parametrize("selected, t", [
    ({"a", "b"}, 0.9 + 1.0 + 0.1 / 2.0),  # each explains the other; c is hardly explained
    ({"a"}, 1.9 / 2.0 + 0.1 / 2.0),  # one group: only the left-out groups count
    ({"a", "b", "c"}, 0.9 + 1.0),  # the passenger c is explained by nothing else
    ({"c"}, 1.0 + 1.0),  # ratios to the selection's own best are capped at 1
])
def test_selection_support(selected, t):
    shares = {name: SHARES[name] for name in selected} if len(selected) > 1 else {}
    assert selection_support(GAINS, shares, selected) == pytest.approx((1 + t) / (2 + t))


def test_a_passenger_lowers_the_selection_support():
    both = selection_support(GAINS, {"a": 0.9, "b": 1.0}, {"a", "b"})
    assert selection_support(GAINS, SHARES, {"a", "b", "c"}) < both


def test_selection_support_without_any_explained_group_is_one_half():
    assert selection_support({"a": 0.0, "b": 1.0}, {}, {"a"}) == 0.5


@settings(max_examples=80, deadline=None)
@given(st.dictionaries(st.sampled_from("abcdef"), st.floats(0, 10), min_size=1), st.data())
def test_selection_support_stays_in_its_interval(gains, data):
    selected = data.draw(st.sets(st.sampled_from(sorted(gains)), min_size=1))
    shares = {name: data.draw(st.floats(-1, 3)) for name in selected} if len(selected) > 1 else {}
    assert 0.5 <= selection_support(gains, shares, selected) < 1.0
