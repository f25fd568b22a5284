"""Multi-fidelity evaluation ([search] prune): the rule, the run folder's rows, determinism, old folders."""

import csv
import hashlib
import json
import math
import shutil
from pathlib import Path

import pytest
from search_helpers import outcome, read_csv, write_search

from evoskill.candidate import Candidate
from evoskill.cli import main
from evoskill.errors import SearchFileError
from evoskill.fitness import Score
from evoskill.search import parallel, parse_search
from evoskill.search.checkpoint import decode, encode
from evoskill.search.fidelity import promoted
from evoskill.search.store import RunFolder


def pruning_search(folder: Path, name: str = "prune.toml", generations: int = 4, extra: str = "") -> Path:
    path = write_search(folder, generations=generations, name=name)
    path.write_text(path.read_text().replace("[search]", f"[search]\nprune = true\n{extra}"))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fidelity")
    pruning_search(root)
    return root


@pytest.fixture(scope="module")
def reference(folder) -> Path:
    out = folder / "reference"
    assert main(["run", str(folder / "prune.toml"), "--out", str(out), "--quiet"]) == 0
    return out


def score(key: str, fitness: float, ok: bool = True) -> Score:
    return Score(Candidate((key,)), fitness, {}, None, None, 0.0, None if ok else "degenerate: one state")


def test_the_best_fraction_and_whatever_beats_the_best_are_promoted():
    cheap = [score("A", 0.2), score("B", 0.9), score("C", 0.5), score("D", 0.5), score("E", 0.7), score("F", 0.8, ok=False)]
    assert promoted(cheap, 0.5, None) == [False, True, False, False, True, True]  # F: 0.8 ranks, even failed
    assert promoted(cheap, 0.3, None) == [False, True, False, False, False, True]  # ceil(1.8) = 2
    # ties to the smaller key: C before D
    assert promoted(cheap, 0.6, None) == [False, True, True, False, True, True]
    # beating the best's cheap fitness promotes beyond the fraction; a failed cheap score never beats it
    assert promoted(cheap, 0.1, 0.45) == [False, True, True, True, True, False]


def test_a_pruning_run_marks_its_pruned_rows_and_keeps_their_cheap_fitness_apart(reference, capsys):
    everything = read_csv(reference / "evaluations.csv")
    generations, _, best, _, _ = outcome(reference)
    # the final sweep's rows come under the generation after the last, all full, without a cheap pass
    swept = [e for e in everything if int(e["generation"]) == len(generations)]
    assert swept and all(e["fidelity"] == "full" and e["fitness"] != "" and e["cheap_fitness"] == "" for e in swept)
    evaluations = [e for e in everything if int(e["generation"]) < len(generations)]
    pruned = [e for e in evaluations if e["fidelity"] == "pruned"]
    full = [e for e in evaluations if e["fidelity"] == "full"]
    assert pruned and full and len(pruned) + len(full) == len(evaluations)
    assert all(e["fitness"] == "" and e["cheap_fitness"] != "" for e in pruned)
    assert all(e["transition_sparsity"] == "" for e in pruned)  # no cheap metric poses as a full one
    assert all(e["fitness"] != "" and e["cheap_fitness"] != "" for e in full)
    assert len({e["key"] for e in evaluations}) == len(evaluations)  # the generations evaluate a candidate once
    pruned_keys = {e["key"] for e in pruned}
    assert best["key"] not in pruned_keys and not pruned_keys & {g["best_key"] for g in generations}
    assert best["fitness"] == max(float(e["fitness"]) for e in full + swept)
    folder = RunFolder(reference)
    assert folder.best().key() == best["key"]
    # a pruned candidate the sweep scores fully keeps its pruned row, read as missing, never as a number
    assert folder.evaluations()["fitness"].isna().sum() == len(pruned)
    for generation in {e["generation"] for e in evaluations}:  # the halving rule, per generation
        batch = [e for e in evaluations if e["generation"] == generation]
        assert sum(e["fidelity"] == "full" for e in batch) >= math.ceil(0.25 * len(batch))
    assert main(["status", str(reference)]) == 0
    assert f"{len(pruned)} pruned" in capsys.readouterr().out
    assert main(["status", str(reference), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["pruned"] == len(pruned) and summary["evaluations"] == len(everything)
    # explain reads full evaluations only: a pruned row is neither a runner-up nor a point of the state curve
    assert main(["explain", str(reference), "--json"]) == 0
    explained = json.loads(capsys.readouterr().out)
    assert explained["evaluations"] == len(full) + len(swept)
    only_pruned = pruned_keys - {e["key"] for e in swept}
    assert not {r["key"] for r in explained["runners_up"]} & only_pruned
    assert not {p["key"] for p in explained["state_curve"]} & only_pruned


def test_a_pruned_candidate_never_becomes_the_best_however_well_it_would_score(folder, monkeypatch):
    """A candidate that is poor cheaply and the best fully is pruned, and stays out of the best."""
    def fake(candidate, dataset, settings):
        cheap = settings.hmm["max_iter"] == 10
        value = int(hashlib.sha256(candidate.key().encode()).hexdigest(), 16) % 1000 / 2000
        if "T" in candidate.groups:
            value = 0.0 if cheap else 0.99
        return Score(candidate, value, {"symmetry": value}, 3, 3, 0.0)

    monkeypatch.setattr(parallel, "evaluate", fake)
    out = folder / "hidden-best"
    assert main(["run", str(folder / "prune.toml"), "--out", str(out), "--generations", "6", "--quiet"]) == 0
    evaluations = read_csv(out / "evaluations.csv")
    pruned = {e["key"] for e in evaluations if e["fidelity"] == "pruned"}
    assert any("T" in key.split("|")[0].split("+") for key in pruned)  # it would have scored 0.99
    best = outcome(out)[2]
    assert best["key"] not in pruned and RunFolder(out).best().key() == best["key"]
    assert best["fitness"] == max(float(e["fitness"]) for e in evaluations if e["fidelity"] == "full")


def test_two_workers_give_the_same_pruning_run(folder, reference):
    out = folder / "two-workers"
    assert main(["run", str(folder / "prune.toml"), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert outcome(out) == outcome(reference)


def test_a_pruning_run_resumed_from_an_earlier_checkpoint_ends_the_same(folder, reference):
    out = folder / "rolled-back"
    shutil.copytree(reference, out)
    shutil.copy(out / "checkpoint.prev.json", out / "checkpoint.json")  # as if killed in the last generation
    with open(out / "evaluations.csv", "a") as file:
        file.write("3,bogus,row\n")
    assert main(["resume", str(out), "--quiet"]) == 0
    assert outcome(out) == outcome(reference)


def without_fidelity_columns(run: Path) -> None:
    """Make ``run`` look like a folder written before the fidelity columns (its checkpoints follow)."""
    path = run / "evaluations.csv"
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    header = rows[0]
    keep = [i for i, c in enumerate(header) if c not in ("fidelity", "cheap_fitness")]
    kept = [",".join(row[i] for i in keep) + "\n" for row in rows]
    for name in ("checkpoint.json", "checkpoint.prev.json"):
        body = decode((run / name).read_bytes(), run / name)
        old = path.read_bytes()[:body["evaluations"]["bytes"]].decode()
        data = "".join(kept[:old.count("\n")]).encode()
        body["evaluations"] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        (run / name).write_text(encode(body))
    path.write_text("".join(kept))


def test_a_run_folder_without_the_fidelity_columns_still_resumes(tmp_path):
    write_search(tmp_path)
    reference = tmp_path / "reference"
    assert main(["run", str(tmp_path / "small.toml"), "--out", str(reference), "--quiet"]) == 0
    old = tmp_path / "old"
    shutil.copytree(reference, old)
    shutil.copy(old / "checkpoint.prev.json", old / "checkpoint.json")
    without_fidelity_columns(old)
    assert main(["resume", str(old), "--quiet"]) == 0
    with open(old / "evaluations.csv") as file:
        assert "fidelity" not in next(csv.reader(file))  # new rows follow the old header
    drop = ("seconds", "fidelity", "cheap_fitness")
    assert read_csv(old / "evaluations.csv", drop) == read_csv(reference / "evaluations.csv", drop)
    assert outcome(old)[2] == outcome(reference)[2]
    assert RunFolder(old).best() == RunFolder(reference).best()
    assert main(["status", str(old)]) == 0


@pytest.mark.parametrize(
    "text, expected",
    [
        ("prune = 1", "[search] prune must be true or false, got 1"),
        ("keep_fraction = 0", "[search] keep_fraction must lie in (0, 1)"),
        ("keep_fraction = 1", "[search] keep_fraction must lie in (0, 1)"),
        ('keep_fraction = "half"', "[search] keep_fraction must be a finite number, got 'half'"),
        ("cheap_max_iter = 0", "[search] cheap_max_iter must be an integer >= 1"),
        ("cheap_max_iter = 50", "cheap_max_iter 50 must be smaller than the full evaluation's [hmm] max_iter 50"),
        ("cheap_max_iters = 5", "unknown key 'cheap_max_iters'; did you mean 'cheap_max_iter'"),
    ],
)
def test_the_pruning_keys_are_validated(tmp_path, text, expected):
    path = tmp_path / "job.toml"
    path.write_text(f'dataset = "data"\n[search]\nprune = true\n{text}\n'.replace("prune = true\nprune", "prune"))
    with pytest.raises(SearchFileError) as error:
        parse_search(path)
    assert str(path) in str(error.value) and expected in str(error.value)


def test_the_cheap_settings_cut_only_the_baum_welch_iterations(tmp_path):
    path = tmp_path / "job.toml"
    path.write_text('dataset = "data"\n[search]\nprune = true\ncheap_max_iter = 7\n[hmm]\nmax_iter = 30\nn_restarts = 2\n')
    spec = parse_search(path)
    assert spec.search.prune and spec.search.keep_fraction == 0.25
    full, cheap = spec.settings(), spec.cheap_settings()
    assert cheap.hmm == {**full.hmm, "max_iter": 7} and full.hmm["max_iter"] == 30
    assert cheap.rca == full.rca and cheap.seed == full.seed and cheap.weights == full.weights
    path.write_text('dataset = "data"\n')
    assert parse_search(path).cheap_settings() is None  # off by default
    path.write_text('dataset = "data"\n[hmm]\nmax_iter = 5\n')  # fewer than cheap_max_iter: fine without pruning
    assert parse_search(path).settings().hmm["max_iter"] == 5


def test_the_pareto_front_of_a_pruning_nsga2_run_holds_full_evaluations_only(tmp_path):
    path = write_search(tmp_path, algorithm="nsga2", generations=3, name="nsga2.toml")
    path.write_text(path.read_text().replace("[search]", "[search]\nprune = true"))
    out = tmp_path / "nsga2"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    evaluations, pareto = RunFolder(out).evaluations(), RunFolder(out).pareto()
    assert (evaluations["fidelity"] == "pruned").any()
    assert len(pareto) >= 1 and (pareto["fidelity"] == "full").all() and pareto["fitness"].notna().all()
    assert set(pareto["key"]) <= set(evaluations.loc[evaluations["fidelity"] == "full", "key"])
