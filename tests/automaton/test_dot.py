import shutil
import subprocess

import numpy as np
import pytest

from evoskill.automaton.dot import leave_probabilities


def test_leave_probabilities_condition_on_leaving():
    transmat = np.array([[0.9, 0.06, 0.04], [0.0, 1.0, 0.0], [0.5, 0.0, 0.5]])
    expected = np.array([[0.0, 0.6, 0.4], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert np.allclose(leave_probabilities(transmat), expected)


def test_dot_lists_states_and_the_transitions_above_the_threshold(wiping_automaton):
    text = wiping_automaton.to_dot(threshold=0.0)
    leave = leave_probabilities(wiping_automaton.model.transmat_)
    edges = [line for line in text.splitlines() if "->" in line]
    assert len(edges) == np.count_nonzero(leave > 0)
    for name in wiping_automaton.state_names:
        assert f'"{name}\\nstay ' in text
    strict = wiping_automaton.to_dot(threshold=0.5)
    assert sum("->" in line for line in strict.splitlines()) == np.count_nonzero(leave >= 0.5)
    with pytest.raises(ValueError, match="threshold"):
        wiping_automaton.to_dot(threshold=1.5)


def test_the_typical_visit_order_is_highlighted(tiny_robonaut):
    from evoskill.automaton import build
    from evoskill.fitness import Candidate, Settings

    automaton = build(Candidate(("SF", "SM", "T"), 3, "symmetric"), tiny_robonaut, Settings())
    assert automaton.typical_visits == (0, 1, 2, 1, 0)
    chain = [line for line in automaton.to_dot().splitlines() if "->" in line]
    assert len(chain) == 4 and all("penwidth" in line for line in chain)  # h0 -> h1 -> ... -> h4


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz's dot is not installed (CI installs it)")
def test_graphviz_accepts_the_dot_output(wiping_automaton):
    result = subprocess.run(["dot", "-Tsvg"], input=wiping_automaton.to_dot(), capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count('class="node"') == wiping_automaton.n_states
    assert "<svg" in result.stdout
