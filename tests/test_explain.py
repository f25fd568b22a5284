"""evoskill explain (evoskill.report.explain): why a run chose its groups, states and topology."""

import math
import shutil

import pytest

from evoskill.candidate import Candidate
from evoskill.cli import main
from evoskill.errors import EvoskillError
from evoskill.report.explain import CHANGES, change, contributions, explain


@pytest.fixture(scope="module")
def explained(robonaut_run):
    return explain(robonaut_run[0])


def test_explain_names_the_informative_groups_of_the_robonaut_data(explained, robonaut_run, capsys):
    assert set(explained.groups) == {"SF", "SM", "T"}
    gains = {g.group: g for g in explained.gains}
    assert {g for g, v in gains.items() if v.selected} == {"SF", "SM", "T"}
    assert all(gains["AF"].gain < gains[g].gain for g in ("SF", "SM", "T"))
    assert sum(g.binding for g in explained.gains) == 1
    assert main(["explain", str(robonaut_run[0])]) == 0
    printed = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in printed.splitlines() if line.startswith("  ") and line.split()}
    assert [rows[g][3] for g in ("SF", "SM", "T", "AF")] == ["yes", "yes", "yes", "no"]
    assert explained.key in printed and "<- sets the coherence" in printed


def test_the_contributions_multiply_to_the_fitness(explained):
    assert math.prod(c.factor for c in explained.contributions) == pytest.approx(explained.fitness)
    assert sum(c.term for c in explained.contributions) == pytest.approx(math.log(explained.fitness))
    terms = [c.term for c in explained.contributions]
    assert terms == sorted(terms)  # most costly first


def test_a_zero_weight_drops_a_metric_from_the_contributions():
    parts = contributions({"symmetry": 0.25, "occupancy": 0.5}, {"symmetry": 0.0, "occupancy": 1.0})
    assert [(c.metric, c.factor) for c in parts] == [("occupancy", 0.5)]


def test_runners_up_differ_by_one_change_and_name_the_metric_that_fell(explained, robonaut_run):
    assert explained.runners_up and explained.evaluations == robonaut_run[1]["evaluations"]
    chosen = {c.metric: c.value for c in explained.contributions}
    for runner in explained.runners_up:
        assert runner.fitness <= explained.fitness and runner.change in CHANGES
        if runner.failure is None:
            assert runner.chosen_value == chosen[runner.fell] and runner.value < runner.chosen_value
    groups = [r for r in explained.runners_up if r.change == "group"]
    assert [r.fitness for r in groups] == sorted((r.fitness for r in groups), reverse=True)


def test_the_state_curve_holds_the_chosen_candidate(explained):
    chosen = [p for p in explained.state_curve if p.chosen]
    assert len(chosen) == 1 and chosen[0].key == explained.key and chosen[0].fitness == explained.fitness
    states = [p.states for p in explained.state_curve]
    assert states == sorted(set(states)) and all(p.fitness <= explained.fitness for p in explained.state_curve)
    assert all(p.key.startswith("+".join(explained.groups) + "|") for p in explained.state_curve)


def test_one_change_is_a_group_or_one_gene():
    chosen = Candidate(("SF", "SM"), 4, "ergodic")
    assert change(chosen, Candidate(("SF", "SM", "T"), 4, "ergodic")) == ("group", "+T")
    assert change(chosen, Candidate(("SF",), 4, "ergodic")) == ("group", "-SM")
    assert change(chosen, Candidate(("SM", "SF"), 6, "ergodic")) == ("states", "4 -> 6")
    assert change(chosen, Candidate(("SF", "SM"), 4, "left-right")) == ("topology", "ergodic -> left-right")
    assert change(chosen, Candidate(("SF", "T"), 4, "ergodic")) is None
    assert change(chosen, Candidate(("SF", "SM"), 5, "left-right")) is None
    assert change(chosen, Candidate(("SF", "SM"), 4, "ergodic", drop_threshold=1.0)) == ("drop_threshold", "2.0 -> 1.0")
    assert change(chosen, Candidate(("SF", "SM"), 4, "ergodic", covariance="full")) == ("covariance", "diag -> full")
    assert change(chosen, Candidate(("SF", "T"), 4, "ergodic", covariance="full")) is None
    assert change(chosen, Candidate(("SF", "SM", "T"), 4, "ergodic", covariance="full")) is None
    assert change(chosen, chosen) is None
    assert CHANGES == ("group", "states", "topology", "drop_threshold", "drop_mode", "covariance")


def test_an_automaton_file_in_its_run_folder_explains_the_same(explained, robonaut_run):
    again = explain(robonaut_run[0] / "best" / "automaton.json")
    assert again.as_dict() | {"source": ""} == explained.as_dict() | {"source": ""}


def test_an_automaton_outside_a_run_needs_its_dataset(robonaut_run, tmp_path, capsys):
    alone = tmp_path / "automaton.json"
    alone.write_bytes((robonaut_run[0] / "best" / "automaton.json").read_bytes())
    with pytest.raises(EvoskillError, match="--dataset"):
        explain(alone)
    dataset = robonaut_run[0].parent / "small-robonaut"
    assert main(["explain", str(alone), "--dataset", str(dataset)]) == 0
    printed = capsys.readouterr().out
    assert "0 evaluations of the run read" in printed and "none evaluated" in printed


def test_a_run_without_its_exported_automaton_fits_the_best_candidate_again(explained, robonaut_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(robonaut_run[0], copy)
    shutil.rmtree(copy / "best")
    again = explain(copy)
    assert again.key == explained.key and again.fitness == explained.fitness
    assert [(g.group, g.gain) for g in again.gains] == [(g.group, g.gain) for g in explained.gains]
