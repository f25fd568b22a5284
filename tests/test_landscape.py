import csv
from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest

from evoskill.search import landscape
from evoskill.cli import main
from evoskill.data import Dataset, load_dataset, write_dataset
from evoskill.errors import EvoskillError
from evoskill.fitness import AUTO, DEFAULT_WEIGHTS, Candidate, Score
from evoskill.search import GenomeSpace, SearchSpec, with_overrides

TINY_SPACE = GenomeSpace(groups=("SF", "SM", "T"), states=(3, 4), auto_states=False, topologies=("left-right",))
TINY_SEARCH = """
dataset = "tiny-robonaut"
[genome]
groups = ["SF", "SM", "T"]
states = [3, 4]
auto_states = false
topologies = ["left-right"]
"""


@pytest.fixture(scope="module")
def tiny() -> Dataset:
    """Locations 1-2, repetitions 1-2 of the simulated data: four recordings."""
    full = load_dataset("builtin:robonaut")
    keep = [r for r in full.recordings if r.location <= 2 and r.repetition <= 2]
    return Dataset(full.name, full.groups, keep, full.preprocess, full.metadata)


@pytest.fixture(scope="module")
def tiny_search(tiny, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("landscape")
    write_dataset(tiny, folder / "tiny-robonaut")
    path = folder / "tiny.toml"
    path.write_text(TINY_SEARCH)
    return path


def read_table(path: Path, drop=("seconds",)) -> list[dict]:
    with open(path, newline="") as file:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(file)]


# -- the grid ---------------------------------------------------------------------------
def test_the_grid_is_every_subset_times_every_setting():
    space = GenomeSpace(
        groups=("a", "b", "c"), states=(3, 5), auto_states=True,
        topologies=("ergodic", "cyclic"), drop_thresholds=(1.0, 2.0), drop_modes=("harsh",),
    )
    candidates = landscape.grid(space)
    assert landscape.grid_size(space) == len(candidates) == 7 * 4 * 2 * 2
    assert len({c.key() for c in candidates}) == len(candidates)
    subsets = Counter(c.groups for c in candidates)
    assert len(subsets) == 7 and set(subsets.values()) == {4 * 2 * 2}
    assert ("a", "b", "c") in subsets and () not in subsets
    assert Counter(c.n_states for c in candidates) == {3: 28, 4: 28, 5: 28, AUTO: 28}
    assert {c.drop_threshold for c in candidates} == {1.0, 2.0}


def test_grid_indices_outside_the_grid_are_refused():
    with pytest.raises(IndexError):
        landscape.candidate_at(TINY_SPACE, landscape.grid_size(TINY_SPACE))


def test_a_sample_is_seeded_distinct_and_drawn_from_the_grid():
    space = replace(TINY_SPACE, states=(2, 8), auto_states=True, topologies=("ergodic", "bakis"))
    full = set(landscape.grid(space))
    first = landscape.grid(space, sample=10, seed=1)
    assert first == landscape.grid(space, sample=10, seed=1)
    assert first != landscape.grid(space, sample=10, seed=2)
    assert len(set(first)) == 10 and set(first) <= full
    assert landscape.grid(space, sample=10_000, seed=1) == landscape.grid(space)


# -- evaluation and the table -----------------------------------------------------------
def test_the_table_does_not_depend_on_the_number_of_workers(tiny, tmp_path):
    spec = SearchSpec(path=tmp_path / "tiny.toml", name="tiny", dataset="memory", genome=TINY_SPACE, workers=1)
    one = landscape.run(spec, tiny)
    two = landscape.run(with_overrides(spec, workers=2), tiny)
    landscape.write_csv(one, tmp_path / "one.csv")
    landscape.write_csv(two, tmp_path / "two.csv")
    rows = read_table(tmp_path / "one.csv")
    assert rows == read_table(tmp_path / "two.csv")

    assert len(rows) == 7 * 2
    fitness = [float(r["fitness"]) for r in rows]
    assert fitness == sorted(fitness, reverse=True) and fitness[0] > 0
    assert set(DEFAULT_WEIGHTS) <= set(rows[0]) and rows[0]["failure"] == ""
    best = one[0]
    assert rows[0]["key"] == best.candidate.key() and float(rows[0]["fitness"]) == best.fitness
    assert int(rows[0]["fitted_states"]) == best.n_states and int(rows[0]["rca_clusters"]) == best.n_clusters
    assert sorted(tmp_path.iterdir()) == [tmp_path / "one.csv", tmp_path / "two.csv"]  # no temporary left


def test_failed_candidates_sink_and_keep_their_reason(tmp_path):
    good = Score(Candidate(("a",), 3), 0.4, {"symmetry": 0.5}, 3, 5, 0.1)
    failed = Score(Candidate(("b",), 3), 0.0, {}, None, None, 0.1, "degenerate: one state")
    scores = landscape.ranked([failed, good])
    landscape.write_csv(scores, tmp_path / "t.csv")
    rows = read_table(tmp_path / "t.csv")
    assert [r["groups"] for r in rows] == ["a", "b"]
    assert rows[1]["failure"] == "degenerate: one state" and rows[1]["symmetry"] == ""
    assert rows[1]["fitted_states"] == "" and rows[0]["symmetry"] == "0.5"
    text = landscape.format_top(scores, 1).splitlines()
    assert len(text) == 2 and text[1].split()[:3] == ["1", "0.4000", "a"]


def test_an_existing_table_is_refused_unless_overwriting(tmp_path):
    from evoskill.cli.outputs import check_output

    path = tmp_path / "landscape.csv"
    path.write_text("old")
    with pytest.raises(EvoskillError, match="already exists"):
        check_output(path, force=False)
    check_output(path, force=True)


def test_the_top_entries_are_aligned():
    scores = [
        Score(Candidate(("SF", "SM", "T"), 4, "left-right"), 0.75, {m: 0.5 for m in DEFAULT_WEIGHTS}, 4, 9, 0.3),
        Score(Candidate(("T",), AUTO, "ergodic"), 0.125, {m: 0.25 for m in DEFAULT_WEIGHTS}, 11, 11, 0.3),
    ]
    lines = landscape.format_top(scores, 5).splitlines()
    assert len(lines) == 3 and lines[0].split()[:3] == ["rank", "fitness", "groups"]
    assert lines[1].index("left-right") == lines[2].index("ergodic") == lines[0].index("topology")
    assert lines[0].rstrip().endswith("failure") and "sparsity" in lines[0]
    assert "covariance" not in lines[0]  # every shown candidate has the default


def test_the_top_entries_show_the_covariance_when_one_is_not_the_default():
    scores = [
        Score(Candidate(("T",), 4, covariance="full"), 0.75, {m: 0.5 for m in DEFAULT_WEIGHTS}, 4, 9, 0.3),
        Score(Candidate(("T",), 4), 0.5, {m: 0.25 for m in DEFAULT_WEIGHTS}, 4, 9, 0.3),
    ]
    lines = landscape.format_top(scores, 5).splitlines()
    assert lines[0].split()[6:8] == ["drop", "covariance"]
    assert lines[1].split()[7:9] == ["full", "0.500"] and lines[2].split()[7:9] == ["diag", "0.250"]


# -- the command ------------------------------------------------------------------------
def test_the_command_writes_the_table_prints_the_top_and_refuses_to_overwrite(tiny_search, tmp_path, capsys):
    out = tmp_path / "table.csv"
    command = ["landscape", str(tiny_search), "--out", str(out), "--workers", "1", "--sample", "3", "--top", "2"]
    assert main(command) == 0
    printed = capsys.readouterr().out
    rows = read_table(out)
    assert len(rows) == 3
    assert "evaluating 3 of 14 candidates" in printed and f"to {out}" in printed
    table = printed.splitlines()[1:-1]  # between the "evaluating" and the "wrote" lines
    assert [line.split()[0] for line in table] == ["rank", "1", "2"]
    assert table[1].split()[2] == rows[0]["groups"]

    assert main(command) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill landscape: error:") and "already exists" in err and "--force" in err
    assert read_table(out) == rows

    assert main([*command, "--sample", "1", "--force"]) == 0
    assert len(read_table(out)) == 1


def test_the_command_defaults_to_the_results_folder_and_applies_flags(tiny_search, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["landscape", str(tiny_search), "--sample", "2", "--workers", "1", "--states", "3", "3", "--seed", "5"]) == 0
    rows = read_table(tmp_path / "results" / "tiny" / "landscape.csv")
    assert len(rows) == 2 and {r["states"] for r in rows} == {"3"}
    assert "of 7 candidates" in capsys.readouterr().out


def test_search_file_errors_print_cleanly(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('dataset = "builtin:robonaut"\n[genome]\ntopologies = ["ergodik"]\n')
    assert main(["landscape", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill landscape: error:") and str(path) in err and "did you mean 'ergodic'?" in err


def test_atomic_writes_get_ordinary_permissions_and_leave_no_temporary(tmp_path):
    import os
    import stat

    from evoskill.atomic import write_atomic

    previous = os.umask(0o022)
    try:
        write_atomic(tmp_path / "table.csv", "a,b\n1,2\n")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "table.csv").stat().st_mode) == 0o644
    assert (tmp_path / "table.csv").read_text() == "a,b\n1,2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]
