"""Search runs in this process: the run folder, resume, refusals, failures, limits, export."""

import csv
import json
import shutil
import signal
from dataclasses import replace
from pathlib import Path

import pytest
from search_helpers import GROUPS, outcome, read_csv, write_search

from evoskill.candidate import Candidate
from evoskill.cli import main
from evoskill.fitness import DEFAULT_WEIGHTS, Score, coherent_groups
from evoskill.search import parallel
from evoskill.search.config import load_search
from evoskill.search.genome import GenomeCodec, GenomeSpace
from evoskill.search.run import (
    SWEPT_SUBSETS, Search, forward_selection, subset_leaders, sweep_around, with_selection,
)
from evoskill.search.signals import Stopped
from evoskill.search.store import EVALUATION_COLUMNS, GENERATION_COLUMNS, RunFolder


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A folder with the small dataset and a GA search file (6 x 4)."""
    root = tmp_path_factory.mktemp("runs")
    write_search(root)
    return root


@pytest.fixture(scope="module")
def reference(folder) -> Path:
    """The uninterrupted run with one worker."""
    out = folder / "reference"
    assert main(["run", str(folder / "small.toml"), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def interrupted(folder) -> Path:
    """The same run stopped (as by SIGTERM) with 3 of its 4 generations checkpointed."""
    out = folder / "interrupted"
    generation = Search._generation

    def stop_before_the_fourth(self, evaluator, signals):
        if self.state.generation == 3:
            raise Stopped(signal.SIGTERM)
        generation(self, evaluator, signals)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Search, "_generation", stop_before_the_fourth)
        assert main(["run", str(folder / "small.toml"), "--out", str(out), "--quiet"]) == 130
    return out


def test_a_run_writes_the_documented_folder(folder, reference):
    assert (reference / "search.toml").read_bytes() == (folder / "small.toml").read_bytes()
    generations, everything, best, _, finished = outcome(reference)
    assert finished == "generations" and len(generations) == 4
    evaluations = [e for e in everything if int(e["generation"]) < 4]
    with open(reference / "evaluations.csv") as file:
        assert tuple(next(csv.reader(file))) == EVALUATION_COLUMNS
    with open(reference / "generations.csv") as file:
        assert tuple(next(csv.reader(file))) == GENERATION_COLUMNS
    assert [int(g["evaluations"]) for g in generations] == [
        sum(e["generation"] == g["generation"] for e in evaluations) for g in generations
    ]
    assert all(int(g["evaluations"]) + int(g["cache_hits"]) == 6 for g in generations)
    assert sum(int(g["cache_hits"]) for g in generations) > 0  # the elite is never evaluated twice
    assert len({e["key"] for e in everything}) == len(everything)
    fitness = [float(e["fitness"]) for e in evaluations]
    assert float(generations[-1]["best_fitness"]) == max(fitness)
    best_fitness = [float(g["best_fitness"]) for g in generations]
    assert best_fitness == sorted(best_fitness)
    # the final sweep, under generation 4: first the forward selection of groups at the
    # generations' best genes (replayed here from the recorded fitness values), then every
    # state count x topology of the best candidate of each of the three best group subsets
    # of all that (every gene but those two is fixed here)
    recorded = {e["key"]: e for e in everything}
    best_genes = generations[-1]["best_key"].split("|", 1)[1]
    forward = []

    def score(candidates):
        forward.extend(c.key() for c in candidates)
        rows = [recorded[c.key()] for c in candidates]
        return [Score(c, float(r["fitness"]), {}, 0, 0, 0.0, r["failure"] or None) for c, r in zip(candidates, rows)]

    template = Candidate(("SF",), int(best_genes.split("|")[0].split("=")[1]), best_genes.split("|")[1].split("=")[1])
    spec, dataset = load_search(folder / "small.toml")
    best_candidate = replace(template, groups=tuple(generations[-1]["best_key"].split("|")[0].split("+")))
    coherent = []

    def explained(candidate):
        coherent.append(coherent_groups(candidate, dataset, spec.settings()))
        return coherent[-1]

    # the first round: every group alone, and the groups their clusters (and the best's) explain
    selected = forward_selection(best_candidate, GROUPS, score, explained)
    assert len(coherent) == len(GROUPS) + 1 and ("SF", "SM", "T") in coherent
    assert {f"{g}|{best_genes}" for g in GROUPS} <= set(forward)
    ranked = sorted((e for e in evaluations if not e["failure"]), key=lambda e: (-float(e["fitness"]), e["key"]))
    subsets = list(dict.fromkeys(e["groups"] for e in ranked))[:SWEPT_SUBSETS]
    assert len(subsets) == SWEPT_SUBSETS
    subsets += ["+".join(selected.candidate.groups)]
    around = {f"{groups}|states={k}|topology={t}|drop=2/harsh"
              for groups in subsets for k in (3, 4) for t in ("ergodic", "left-right")}
    swept = {e["key"] for e in everything if e["generation"] == "4"}
    assert swept == (around | set(forward)) - {e["key"] for e in evaluations} and swept
    assert best["fitness"] == max(float(e["fitness"]) for e in everything)
    assert best["key"] in around | set(forward)
    assert (reference / "checkpoint.prev.json").exists() and (reference / "best" / "automaton.json").exists()
    assert not [p for p in reference.iterdir() if p.name.endswith(".tmp")]


def test_the_sweep_takes_the_best_candidate_of_each_of_the_best_group_subsets():
    def score(groups, k, fitness, failure=None, **genes):
        return Score(Candidate(groups, k, **genes), fitness, {}, k, 5, 0.0, failure)

    scores = [
        score(("A",), 4, 0.80), score(("A",), 5, 0.90), score(("B",), 3, 0.85),
        score(("A", "B"), 2, 0.95, failure="degenerate: one state"),  # failed: never a leader
        score(("C",), 2, 0.70), score(("C",), 6, 0.85, topology="symmetric"),  # ties B, larger key
        score(("B",), 3, 0.88, covariance="full"),  # another gene: another subset
        score(("D",), 2, 0.60),
    ]
    leaders = subset_leaders(scores)
    assert [c.key() for c in leaders] == [
        "A|states=5|topology=ergodic|drop=2/harsh",
        "B|states=3|topology=ergodic|drop=2/harsh|covariance=full",
        "B|states=3|topology=ergodic|drop=2/harsh",
    ]
    assert [c.key() for c in subset_leaders(scores, 5)][3:] == [
        "C|states=6|topology=symmetric|drop=2/harsh", "D|states=2|topology=ergodic|drop=2/harsh"]
    assert subset_leaders([scores[3]]) == []
    codec = GenomeCodec(GenomeSpace(groups=("A", "B", "C", "D"), states=(2, 3), auto_states=False,
                                   topologies=("ergodic", "symmetric")))
    around = sweep_around(leaders[:2], codec)
    assert len(around) == 2 * 2 * 2 and {c.covariance for c in around[4:]} == {"full"}
    assert {(c.n_states, c.topology) for c in around[:4]} == {(k, t) for k in (2, 3) for t in ("ergodic", "symmetric")}


def test_forward_selection_adds_the_best_group_while_a_round_improves():
    fitness = {("A",): 0.90, ("B",): 0.50, ("C",): 0.40, ("D",): 0.92,
               ("A", "D"): 0.95, ("B", "D"): 0.93, ("C", "D"): 0.60,
               ("A", "B", "D"): 0.94, ("A", "C", "D"): 0.95}  # ties A+D: no gain, so it stops
    rounds = []

    def score(candidates):
        rounds.append([c.groups for c in candidates])
        return [Score(c, fitness[c.groups], {}, 3, 5, 0.0, "failed" if c.groups == ("C",) else None)
                for c in candidates]

    template = Candidate(("B", "C"), 6, "symmetric")
    best = forward_selection(template, ("A", "B", "C", "D"), score)
    assert best.candidate == Candidate(("A", "D"), 6, "symmetric")
    assert rounds == [[("A",), ("B",), ("C",), ("D",)], [("A", "D"), ("B", "D"), ("C", "D")],
                      [("A", "B", "D"), ("A", "C", "D")]]
    assert forward_selection(template, ("C",), score) is None  # every candidate failed


def test_forward_selection_starts_from_the_selections_single_groups_explain_too():
    # the skill shows in A, B and C together: each alone, or any two, are charged for what they
    # leave out and score below the distractor D, so no one-group step reaches all three
    fitness = {("A",): 0.60, ("B",): 0.58, ("C",): 0.57, ("D",): 0.85, ("A", "D"): 0.70,
               ("B", "D"): 0.69, ("C", "D"): 0.68, ("A", "B", "C"): 0.95,
               ("A", "B", "C", "D"): 0.80}
    explained = {("A",): ("C", "A", "B"), ("B",): ("A", "B", "C"), ("C",): ("A", "C", "B"), ("D",): ("D",)}
    rounds, asked = [], []

    def score(candidates):
        rounds.append([c.groups for c in candidates])
        return [Score(c, fitness[c.groups], {}, 3, 5, 0.0) for c in candidates]

    def coherent(candidate):
        asked.append(candidate.groups)
        return explained[candidate.groups]

    template = Candidate(("D",), 4, "left-right")
    assert forward_selection(template, ("A", "B", "C", "D"), score).candidate.groups == ("D",)
    rounds.clear()
    best = forward_selection(template, ("A", "B", "C", "D"), score, coherent)
    assert best.candidate == Candidate(("A", "B", "C"), 4, "left-right")
    # the template first, then every group alone; each selection scored once, in group order
    assert asked == [("D",), ("A",), ("B",), ("C",), ("D",)]
    assert rounds == [[("A",), ("B",), ("C",), ("D",), ("A", "B", "C")], [("A", "B", "C", "D")]]


def test_the_forward_selections_pick_joins_the_swept_subsets_without_displacing_one():
    leaders = [Candidate(("A",), 5), Candidate(("B",), 3), Candidate(("A", "B"), 4, "symmetric")]
    pick = Score(Candidate(("C",), 5), 0.99, {}, 5, 5, 0.0)
    assert with_selection(leaders, pick) == leaders + [pick.candidate]
    again = Score(Candidate(("B",), 7, "left-right"), 0.99, {}, 7, 7, 0.0)  # B is swept already
    assert with_selection(leaders, again) == leaders
    assert with_selection(leaders, None) == leaders


def test_without_the_final_sweep_the_generations_best_is_the_answer(folder, reference, tmp_path, capsys):
    path = tmp_path / "no-sweep.toml"
    path.write_text((folder / "small.toml").read_text().replace("[search]", "[search]\nfinal_sweep = false"))
    shutil.copytree(folder / "small-robonaut", tmp_path / "small-robonaut")
    out = tmp_path / "no-sweep"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    generations, evaluations, best, log, finished = outcome(out)
    swept_generations, swept_evaluations, *_ = outcome(reference)
    assert generations == swept_generations and evaluations == [e for e in swept_evaluations if e["generation"] != "4"]
    assert best["key"] == generations[-1]["best_key"] and log[-1] == {} and finished == "generations"
    assert main(["status", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["state"] == "finished" and summary["sweep"] is None
    path.write_text(path.read_text().replace("final_sweep = false", 'final_sweep = "yes"'))
    assert main(["run", str(path), "--out", str(tmp_path / "refused")]) == 1
    assert "[search] final_sweep must be true or false, got 'yes'" in capsys.readouterr().err


def test_two_workers_give_the_same_run(folder, reference):
    out = folder / "two-workers"
    assert main(["run", str(folder / "small.toml"), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert outcome(out) == outcome(reference)


def test_rows_written_after_the_last_checkpoint_do_not_change_the_result(folder, reference, capsys):
    out = folder / "rolled-back"
    shutil.copytree(reference, out)
    # As if killed after writing the final sweep's rows but before its checkpoint:
    shutil.copy(out / "checkpoint.prev.json", out / "checkpoint.json")
    with open(out / "evaluations.csv", "a") as file:
        file.write("4,bogus,row\n")
    assert main(["resume", str(out)]) == 0
    assert outcome(out) == outcome(reference)
    assert "sweep    evaluations" in capsys.readouterr().out


def test_a_run_resumed_from_its_last_generation_ends_as_the_uninterrupted_run(folder, reference, interrupted, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(interrupted, out)
    assert main(["resume", str(out), "--quiet"]) == 0
    assert outcome(out) == outcome(reference)


def test_a_truncated_latest_checkpoint_falls_back_to_the_previous_one(folder, reference, capsys):
    out = folder / "truncated"
    shutil.copytree(reference, out)
    latest = out / "checkpoint.json"
    latest.write_bytes(latest.read_bytes()[:100])
    assert main(["resume", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "warning:" in printed and "not valid JSON" in printed and "checkpoint.prev.json" in printed
    assert outcome(out) == outcome(reference)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda text: "garbage", "not valid JSON"),
        (lambda text: text.replace('"version": 1', '"version": 2'), "checkpoint version 2"),
        (lambda text: text.replace('"elapsed": ', '"elapsed": 1'), "fails its checksum"),
    ],
)
def test_damaged_checkpoints_are_refused_with_a_clear_message(folder, reference, tmp_path, capsys, damage, message):
    out = tmp_path / "damaged"
    shutil.copytree(reference, out)
    for name in ("checkpoint.json", "checkpoint.prev.json"):
        (out / name).write_text(damage((out / name).read_text()))
    assert main(["resume", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill resume: error: no usable checkpoint") and message in err


def test_an_existing_run_folder_is_never_overwritten(folder, reference, capsys):
    before = outcome(reference)
    assert main(["run", str(folder / "small.toml"), "--out", str(reference)]) == 1
    assert f"already holds this run; continue it with `evoskill resume {reference}`" in capsys.readouterr().err
    other = write_search(folder, generations=2, name="other.toml")
    assert main(["run", str(other), "--out", str(reference)]) == 1
    assert "another search file" in capsys.readouterr().err
    assert outcome(reference) == before


def test_a_run_folder_whose_search_file_changed_is_refused(folder, reference, tmp_path, capsys):
    out = tmp_path / "edited"
    shutil.copytree(reference, out)
    (out / "search.toml").write_text((out / "search.toml").read_text().replace("seed = 3", "seed = 4"))
    assert main(["resume", str(out)]) == 1
    assert "was changed since the run started" in capsys.readouterr().err
    # a checkpoint copied in from a run of another search file
    other = write_search(tmp_path, generations=1, name="other.toml")
    assert main(["run", str(other), "--out", str(tmp_path / "other-run"), "--quiet"]) == 0
    shutil.copytree(reference, tmp_path / "mixed")
    shutil.copy(tmp_path / "other-run" / "checkpoint.json", tmp_path / "mixed" / "checkpoint.json")
    shutil.copy(tmp_path / "other-run" / "checkpoint.json", tmp_path / "mixed" / "checkpoint.prev.json")
    assert main(["resume", str(tmp_path / "mixed")]) == 1
    assert "another search file" in capsys.readouterr().err


def test_a_finished_run_resumes_to_the_same_result(reference, capsys):
    before = outcome(reference)
    assert main(["resume", str(reference)]) == 0
    assert outcome(reference) == before
    assert "finished (generations)" in capsys.readouterr().out


def test_raising_the_limits_on_resume_continues_as_if_the_run_had_them_from_the_start(folder, reference, tmp_path):
    longer = tmp_path / "longer"
    assert main(["run", str(folder / "small.toml"), "--out", str(longer), "--generations", "7", "--quiet"]) == 0
    extended = tmp_path / "extended"
    shutil.copytree(reference, extended)
    assert main(["resume", str(extended), "--generations", "7", "--quiet"]) == 0
    assert outcome(extended) == outcome(longer)
    assert RunFolder(extended).spec().search.generations == 7  # kept for later resumes and status
    assert main(["resume", str(extended), "--quiet"]) == 0
    assert outcome(extended) == outcome(longer)


def test_lowering_the_generations_on_resume_finishes_the_run_at_once(interrupted, tmp_path):
    out = tmp_path / "interrupted"
    shutil.copytree(interrupted, out)  # 3 of 4 generations done
    assert main(["resume", str(out), "--generations", "2", "--quiet"]) == 0
    generations, evaluations, best, log, finished = outcome(out)
    assert finished == "generations" and len(generations) == 3 and best is not None
    assert log[-1]["evaluations"] == sum(e["generation"] == "3" for e in evaluations)  # then the sweep ran


def test_invalid_limits_on_resume_change_nothing(reference, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    before = (out / "run.json").read_bytes()
    assert main(["resume", str(out), "--stagnation", "0"]) == 1
    assert "--stagnation must be an integer >= 1" in capsys.readouterr().err
    assert (out / "run.json").read_bytes() == before


def test_failing_and_nan_candidates_are_recorded_and_the_search_goes_on(folder, monkeypatch):
    real = parallel.evaluate

    def flaky(candidate, dataset, settings):
        if "AF" in candidate.groups and "T" not in candidate.groups:
            raise RuntimeError("boom")
        if "T" in candidate.groups:
            return Score(candidate, float("nan"), {}, None, None, 0.0)
        return real(candidate, dataset, settings)

    monkeypatch.setattr(parallel, "evaluate", flaky)
    out = folder / "flaky"
    assert main(["run", str(folder / "small.toml"), "--out", str(out), "--generations", "6", "--quiet"]) == 0
    evaluations = read_csv(out / "evaluations.csv")
    failures = {e["groups"]: e["failure"] for e in evaluations if e["failure"]}
    booms = {g for g in failures if "AF" in g.split("+") and "T" not in g.split("+")}
    assert booms and all(failures[g] == "RuntimeError: boom" for g in booms)
    assert any("T" in g and f == "fitness is not finite" for g, f in failures.items())
    assert all(float(e["fitness"]) == 0.0 for e in evaluations if e["failure"])
    generations = read_csv(out / "generations.csv")
    assert len(generations) == 6 and "T" not in generations[-1]["best_key"].split("|")[0].split("+")


def test_the_time_limit_stops_after_the_generation_that_crosses_it(folder, capsys):
    out = folder / "timed"
    assert main(["run", str(folder / "small.toml"), "--out", str(out), "--time-limit", "0.001"]) == 0
    printed = capsys.readouterr().out
    generations, _, best, _, finished = outcome(out)
    assert finished == "time limit" and len(generations) == 1 and best is not None
    assert "finished (time limit) after 1 generation(s)" in printed
    automaton = json.loads((out / "best" / "automaton.json").read_text())
    assert (out / "best" / "automaton.dot").read_text().startswith("digraph")
    assert best["key"].split("|")[0] == "+".join(automaton["candidate"]["groups"])


def test_stagnation_ends_a_run_early(folder):
    out = folder / "stagnant"
    text = (folder / "small.toml").read_text().replace("generations = 4", "generations = 30\nstagnation = 2")
    (folder / "stagnant.toml").write_text(text)
    assert main(["run", str(folder / "stagnant.toml"), "--out", str(out), "--quiet"]) == 0
    generations, _, _, _, finished = outcome(out)
    assert finished == "stagnation" and len(generations) < 30
    assert generations[-1]["best_key"] == generations[-3]["best_key"]
    assert main(["resume", str(out), "--stagnation", "4", "--quiet"]) == 0
    more, _, _, _, finished = outcome(out)
    assert more[:len(generations)] == generations and len(more) >= len(generations) + 2
    assert finished in ("stagnation", "generations")


def test_status_summarises_a_run(reference, capsys):
    assert main(["status", str(reference)]) == 0
    printed = capsys.readouterr().out
    _, evaluations, best, _, _ = outcome(reference)
    assert "small (ga, seed 3)" in printed and "finished (generations)" in printed
    assert "generations  4/4" in printed and f"evaluations  {len(evaluations)} (0 failed)" in printed
    assert best["key"] in printed


def test_status_of_an_interrupted_run_says_how_to_resume(interrupted, capsys):
    assert main(["status", str(interrupted)]) == 0
    assert f"interrupted; continue with `evoskill resume {interrupted}`" in capsys.readouterr().out


def test_status_of_a_run_stopped_in_its_final_sweep_says_how_to_resume(reference, tmp_path, capsys):
    out = tmp_path / "in-the-sweep"
    shutil.copytree(reference, out)
    shutil.copy(out / "checkpoint.prev.json", out / "checkpoint.json")  # the generations done, not the sweep
    assert main(["status", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["state"] == "interrupted" and summary["finished"] == "generations" and summary["sweep"] is None
    assert main(["status", str(reference), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["state"] == "finished" and summary["sweep"]["evaluations"] >= 1


def test_export_builds_the_best_candidate_with_provenance(reference, tmp_path, monkeypatch, capsys):
    calls = []

    class FakeAutomaton:
        def save(self, path):
            Path(path).write_text("{}")

        def to_dot(self):
            return "digraph fake {}\n"

        def states_summary(self):
            return "2 qualitative states"

    def build(candidate, dataset, settings, provenance):
        calls.append((candidate, dataset, settings, provenance))
        return FakeAutomaton()

    monkeypatch.setattr("evoskill.automaton.export.build", build)
    out = tmp_path / "best.dot"
    assert main(["export", str(reference), "--format", "dot", "-o", str(out)]) == 0
    assert out.read_text() == "digraph fake {}\n"
    assert f"to {out}: 2 qualitative states" in capsys.readouterr().out
    folder = RunFolder(reference)
    candidate, dataset, settings, provenance = calls[0]
    assert candidate == folder.best() and candidate.key() == outcome(reference)[2]["key"]
    assert settings == folder.spec().settings() and dataset.name == "small-robonaut"
    assert set(provenance) == {"search_sha256", "seed", "run"}
    assert provenance["seed"] == 3 and provenance["run"] == "reference"


def test_a_failing_export_at_the_end_of_a_run_says_how_to_retry(folder, monkeypatch, capsys):
    def build(candidate, dataset, settings, provenance):
        raise AttributeError("broken")

    monkeypatch.setattr("evoskill.automaton.export.build", build)
    out = folder / "export-fails"
    assert main(["run", str(folder / "small.toml"), "--out", str(out), "--generations", "1", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "the search finished" in err and "AttributeError: broken" in err and f"evoskill export {out}" in err
    assert outcome(out)[4] == "generations"


def test_export_of_a_folder_that_is_no_run_is_refused(tmp_path, capsys):
    assert main(["export", str(tmp_path)]) == 1
    assert "is not a run folder" in capsys.readouterr().err


def test_the_run_folder_reader(reference):
    folder = RunFolder(reference)
    spec = folder.spec()
    assert spec.name == "small" and spec.seed == 3 and spec.genome.groups == ("AF", "SF", "SM", "T")
    evaluations, generations = folder.evaluations(), folder.generations()
    assert list(evaluations.columns) == list(EVALUATION_COLUMNS) and list(generations.columns) == list(GENERATION_COLUMNS)
    assert len(generations) == 4 and evaluations["fitness"].max() == folder.best_score().fitness
    assert set(DEFAULT_WEIGHTS) <= set(evaluations.columns)
    assert folder.pareto().empty


@pytest.mark.parametrize("algorithm", ["nsga2", "pso"])
def test_nsga2_and_pso_runs(folder, algorithm):
    path = write_search(folder, algorithm=algorithm, generations=3, name=f"{algorithm}.toml")
    out = folder / algorithm
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    generations, evaluations, best, _, finished = outcome(out)
    assert finished == "generations" and len(generations) == 3
    pareto = RunFolder(out).pareto()
    if algorithm == "pso":
        assert pareto.empty
        return
    assert len(pareto) >= 1 and list(pareto.columns) == list(EVALUATION_COLUMNS)
    metrics = pareto[list(DEFAULT_WEIGHTS)].to_numpy()
    others = RunFolder(out).evaluations()
    others = others[others["failure"] == ""][list(DEFAULT_WEIGHTS)].to_numpy()
    for point in metrics:  # nothing evaluated dominates a Pareto point
        assert not any((row >= point).all() and (row > point).any() for row in others)
    assert best["fitness"] == max(float(e["fitness"]) for e in evaluations)


def test_the_runs_exported_automaton_replays_its_best_evaluation(reference):
    from evoskill.automaton import Automaton

    folder = RunFolder(reference)
    automaton = Automaton.load(reference / "best" / "automaton.json")
    best = folder.best_score()
    assert automaton.candidate == best.candidate
    assert automaton.fitness == pytest.approx(best.fitness, rel=1e-12) and automaton.metrics == pytest.approx(best.metrics)
    decoded = automaton.decode(folder.dataset())
    assert decoded.keys == list(automaton.sequences)
    for key, states in zip(decoded.keys, decoded.states):
        assert states.tolist() == automaton.sequences[key].tolist()
