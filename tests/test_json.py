"""--json of every command that reports something: it parses, and holds what the human output
shows (docs/json.md documents the fields)."""

import json
import shutil

import pytest
from search_helpers import write_search

from evoskill.candidate import GENES
from evoskill.cli import main
from evoskill.search.store import RunFolder


def run_both(capsys, command: list[str]) -> tuple[str, dict]:
    """(human output, parsed --json output) of one command."""
    assert main(command) == 0
    human = capsys.readouterr().out
    assert main([*command, "--json"]) == 0
    return human, json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def automaton(robonaut_run):
    return robonaut_run[0] / "best" / "automaton.json"


@pytest.fixture(scope="module")
def dataset(robonaut_run):
    return robonaut_run[0].parent / "small-robonaut"


def test_run_json_is_the_final_summary(robonaut_run):
    run, summary = robonaut_run
    body, _ = RunFolder(run).checkpoint()
    assert summary["run"] == str(run) and summary["state"] == "finished" and summary["finished"] == "generations"
    assert summary["stopped"] is None and summary["exported"] == str(run / "best")
    assert summary["generations"] == summary["generations_planned"] == 5
    assert summary["best"]["key"] == body["best"]["key"] and summary["best"]["fitness"] == body["best"]["fitness"]
    assert summary["evaluations"] == len(RunFolder(run).evaluations())
    assert set(summary["best"]["metrics"]) >= {"symmetry", "selection_coherence"}
    assert set(summary["best"]) >= {g.column for g in GENES} and summary["best"]["covariance"] == "diag"


def test_resume_json_prints_the_summary_and_nothing_else(robonaut_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(robonaut_run[0], copy)
    assert main(["resume", str(copy), "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["best"] == robonaut_run[1]["best"] and summary["run"] == str(copy)
    assert "finished (generations)" in captured.err  # the human lines moved to stderr


def test_status_json_holds_what_status_prints(robonaut_run, capsys):
    human, summary = run_both(capsys, ["status", str(robonaut_run[0])])
    best = summary["best"]
    assert f"{summary['name']} ({summary['algorithm']}, seed {summary['seed']})" in human
    assert f"finished ({summary['finished']})" in human
    assert f"generations  {summary['generations']}/{summary['generations_planned']}" in human
    assert (f"evaluations  {summary['evaluations']} ({summary['failed']} failed), "
            f"cache hits {summary['cache_hits']}") in human
    assert f"best         {best['fitness']:.4f}  {best['key']}" in human
    assert all(f"{m} {v:.3f}" in human for m, v in best["metrics"].items())
    assert f"mean {summary['last_generation']['mean_fitness']:.4f}" in human


def test_explain_json_holds_what_explain_prints(robonaut_run, capsys):
    human, doc = run_both(capsys, ["explain", str(robonaut_run[0])])
    assert doc["key"] in human and f"fitness {doc['fitness']:.4f}" in human
    lines = human.splitlines()
    for c in doc["contributions"]:
        assert any(line.split()[:2] == [c["metric"], f"{c['value']:.4f}"] for line in lines if line.split())
    for g in doc["gains"]:
        assert any(line.split()[:4] == [g["group"], f"{g['gain']:.4f}", f"{g['ratio']:.4f}",
                                        "yes" if g["selected"] else "no"] for line in lines if line.split())
    assert all(r["key"] in human for r in doc["runners_up"]) and all(p["key"] in human for p in doc["state_curve"])
    assert f"selection coherence {doc['selection_coherence']:.4f}" in human


def test_decode_json_holds_the_visit_sequences(automaton, dataset, tmp_path, capsys):
    out = tmp_path / "states.csv"
    # the --json run replaces the table the first run wrote: --force
    human, doc = run_both(capsys, ["decode", str(automaton), str(dataset), "-o", str(out), "--force"])
    assert doc["out"] == str(out) and out.exists()
    assert all(f"  {key}: {' '.join(visits)}" in human for key, visits in doc["visits"].items())
    assert f"wrote {doc['samples']} decoded samples of {doc['recordings']} recordings" in human
    assert doc["recordings"] == len(doc["visits"]) == 4


def test_classify_json_holds_the_table_and_the_counts(automaton, dataset, capsys):
    human, doc = run_both(capsys, ["classify", str(automaton), str(dataset)])
    (name,) = doc["thresholds"]
    assert f"explained: {name} {doc['explained'][name]}, rejected {doc['explained']['rejected']}" in human
    assert f"thresholds: {name} {doc['thresholds'][name]:.3f}" in human
    for row in doc["recordings"]:
        assert f"{row['recording']} {row['explained_by']} {row['loglik'][name]:.3f}" in " ".join(human.split())


def test_landscape_json_holds_the_top_entries(tmp_path, capsys):
    search = write_search(tmp_path)
    command = ["landscape", str(search), "--sample", "3", "--workers", "1", "--top", "2", "--quiet"]
    assert main([*command, "--out", str(tmp_path / "a.csv")]) == 0
    human = capsys.readouterr().out
    assert main([*command, "--out", str(tmp_path / "b.csv"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["evaluated"] == 3 and doc["grid_size"] == 60 and doc["table"] == str(tmp_path / "b.csv")
    assert f"evaluating 3 of {doc['grid_size']} candidates" in human
    table = human.splitlines()[2:4]
    assert [line.split()[1] for line in table] == [f"{e['fitness']:.4f}" for e in doc["top"]]
    assert [line.split()[2] for line in table] == ["+".join(e["groups"]) for e in doc["top"]]


def test_a_stopped_run_still_prints_its_summary(robonaut_run, tmp_path, monkeypatch, capsys):
    import signal

    from evoskill.search.run import Search
    from evoskill.search.signals import Stopped

    def stopped(self, *args):
        raise Stopped(signal.SIGINT)

    monkeypatch.setattr(Search, "run", stopped)
    copy = tmp_path / "copy"
    shutil.copytree(robonaut_run[0], copy)
    assert main(["resume", str(copy), "--json", "--quiet"]) == 130
    summary = json.loads(capsys.readouterr().out)
    assert summary["stopped"] == "SIGINT" and summary["exported"] is None
    assert summary["best"] == robonaut_run[1]["best"]
