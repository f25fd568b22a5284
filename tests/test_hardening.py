"""Bad input and hostile files through the CLI: each case ends in one line naming the file (or a
usage error), and writes nothing, or succeeds; no traceback unless evoskill has a bug
(docs/policy.md)."""

import json
import os
import shutil
import stat
from pathlib import Path

import pytest

from dataset_helpers import csv_text, make_folder
from evoskill.data import load_dataset
from evoskill.errors import DatasetError
from hardening_helpers import cli, copy_run, snapshot


# -- what a dataset may read ---------------------------------------------------------------------
def _referencing(tmp_path, reference: str):
    """A dataset whose second recording is ``reference``, and a CSV beside (outside) the folder."""
    (tmp_path / "other").mkdir(exist_ok=True)
    (tmp_path / "other" / "demo01.csv").write_text(csv_text(seed=5))
    folder = make_folder(tmp_path / "data")
    toml = folder / "dataset.toml"
    toml.write_text(toml.read_text().replace('"rec2.csv"', json.dumps(reference)))
    return folder


@pytest.mark.parametrize("reference, expected", [
    ("{outside}/other/demo01.csv", "is an absolute path"),
    ("../other/demo01.csv", "leads outside the dataset folder"),
    ("../other/missing.csv", "leads outside the dataset folder"),
    ("sub/../../other/demo01.csv", "leads outside the dataset folder"),
    (".", "leads outside the dataset folder"),
])
def test_a_table_outside_the_dataset_folder_is_refused(tmp_path, tiny_automaton, reference, expected):
    folder = _referencing(tmp_path, reference.format(outside=tmp_path))
    result = cli("evaluate", tiny_automaton, folder)
    assert result.code == 1
    assert f"{folder / 'dataset.toml'}: recording 2: file " in result.error_line and expected in result.error_line


def test_a_symlink_may_point_inside_the_folder_only(tmp_path, tiny_automaton):
    folder = _referencing(tmp_path, "rec2.csv")
    (folder / "rec2.csv").unlink()
    (folder / "rec2.csv").symlink_to(tmp_path / "other" / "demo01.csv")
    result = cli("evaluate", tiny_automaton, folder)
    assert result.code == 1 and "file 'rec2.csv' leads outside the dataset folder" in result.error_line
    (folder / "rec2.csv").unlink()
    (folder / "copy.csv").write_text(csv_text(seed=2))
    (folder / "rec2.csv").symlink_to("copy.csv")
    assert len(load_dataset(folder).recordings) == 2


def test_a_symlinked_dataset_folder_loads(tmp_path):
    folder = make_folder(tmp_path / "real")
    (tmp_path / "link").symlink_to(folder)
    assert len(load_dataset(tmp_path / "link").recordings) == 2


def test_a_duplicated_header_column_is_refused(tmp_path):
    text = csv_text(seed=1).replace("time,fx,fy,fz", "time,fx,fx,fz")
    folder = make_folder(tmp_path / "data", files={"rec1.csv": text, "rec2.csv": csv_text(seed=2)})
    with pytest.raises(DatasetError, match=r"^rec1.csv: column 'fx' appears twice in the header$"):
        load_dataset(folder)


def test_messages_print_plain_numbers(tmp_path):
    text = csv_text(seed=1).replace("\n0.0200,", "\n0.0000,", 1)
    folder = make_folder(tmp_path / "data", files={"rec1.csv": text, "rec2.csv": csv_text(seed=2)})
    with pytest.raises(DatasetError, match=r"time 0.0 does not increase \(previous row has 0.0\)"):
        load_dataset(folder)


# -- what a command writes -----------------------------------------------------------------------
def test_decode_never_writes_over_an_input(tmp_path, tiny_automaton, tiny_dataset):
    automaton = tmp_path / "a.json"
    shutil.copy(tiny_automaton, automaton)
    before = snapshot(automaton, tiny_dataset)
    for target in (automaton, tiny_dataset / "rec1.csv", tiny_dataset / "dataset.toml"):
        result = cli("decode", automaton, tiny_dataset, "-o", target, "--force")
        assert result.code == 1 and f"{target} is an input of this command" in result.error_line
    assert snapshot(automaton, tiny_dataset) == before


def test_existing_outputs_are_replaced_only_with_force(tmp_path, tiny_automaton, tiny_dataset, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    commands = {
        "decode": ["decode", tiny_automaton, tiny_dataset, "-o"],
        "export": ["export", run, "-o"],
        "report": ["report", run, "-o"],
    }
    for name, command in commands.items():
        out = tmp_path / f"{name}.out"
        out.write_text("keep")
        result = cli(*command, out)
        assert result.code == 1 and result.error_line == f"evoskill {name}: error: {out} already exists; pass --force to replace it"
        assert out.read_text() == "keep"
    assert cli("decode", tiny_automaton, tiny_dataset, "-o", tmp_path / "decode.out", "--force").code == 0
    assert (tmp_path / "decode.out").read_text().startswith("recording,t,state")


def test_export_refuses_to_replace_the_default_output_without_force(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    before = snapshot(run)
    result = cli("export", run)
    assert result.code == 1 and f"{run / 'best' / 'automaton.json'} already exists" in result.error_line
    assert snapshot(run) == before
    assert cli("export", run, "--force").code == 0


def test_landscape_refuses_an_input_or_existing_table_before_evaluating(tmp_path, tiny_run):
    search = tiny_run.parent / "small.toml"
    table = sorted((tiny_run.parent / "small-robonaut" / "recordings").glob("*.csv"))[0]
    before = snapshot(tiny_run.parent)
    for out in (search, table):
        result = cli("landscape", search, "--out", out, "--force")
        assert result.code == 1 and f"{out} is an input of this command" in result.error_line
    assert snapshot(tiny_run.parent) == before


@pytest.mark.parametrize("make", ["folder", "file"])
def test_simulate_force_replaces_only_a_dataset_folder(tmp_path, make):
    target = tmp_path / "target"
    if make == "folder":
        target.mkdir()
        (target / "precious.txt").write_text("keep")
    else:
        target.write_text("keep")
    before = snapshot(tmp_path)
    result = cli("simulate", target, "--force")
    assert result.code == 1 and f"{target} is not a dataset folder (no dataset.toml)" in result.error_line
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("where, expected", [
    ("folder", "is a folder; give the name of the file to write"),
    ("under-file", "is a file, not a folder"),
    ("missing-parent", "does not exist; create it first"),
])
def test_a_bad_output_path_is_refused_before_any_work(tmp_path, tiny_automaton, tiny_dataset, where, expected):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("keep")
    out = {"folder": tmp_path / "folder", "under-file": tmp_path / "file" / "s.csv",
           "missing-parent": tmp_path / "new" / "s.csv"}[where]
    before = snapshot(tmp_path)
    result = cli("decode", tiny_automaton, tiny_dataset, "-o", out)
    assert result.code == 1 and expected in result.error_line
    assert snapshot(tmp_path) == before


@pytest.fixture
def read_only(tmp_path):
    """A folder nobody may write to: chmod for a user; /sys (sysfs refuses new files) for root."""
    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir()
        folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
        yield folder
        folder.chmod(0o755)
        return
    try:
        (os.close(os.open("/sys/evoskill-probe", os.O_CREAT | os.O_WRONLY)), os.unlink("/sys/evoskill-probe"))
    except OSError:
        yield Path("/sys")
    else:
        pytest.skip("no read-only folder for root on this machine")


def test_a_read_only_folder_is_one_line_naming_the_output(read_only, tmp_path, tiny_automaton, tiny_dataset, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    cases = {
        "decode": (["decode", tiny_automaton, tiny_dataset, "-o"], "s.csv"),
        "export": (["export", run, "-o"], "a.json"),
        "report": (["report", run, "-o"], "r.html"),
        "run": (["run", tiny_run.parent / "small.toml", "--quiet", "--out"], "run"),
        "simulate": (["simulate"], "sim"),
    }
    before = snapshot(run)
    for name, (command, out) in cases.items():
        result = cli(*command, read_only / out)
        assert result.code == 1, name
        line = result.error_line
        assert line.startswith(f"evoskill {name}: error: {read_only / out}: ") and line.endswith(
            ("Permission denied", "Operation not permitted", "Read-only file system")), line
        assert not (read_only / out).exists()
    assert snapshot(run) == before
    assert not [p for p in read_only.iterdir() if p.name.startswith(".")]  # no temporary file left behind


# -- run folders -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["missing", "empty"])
def test_resume_of_a_folder_that_is_no_run_writes_nothing(tmp_path, kind):
    folder = tmp_path / "run"
    if kind == "empty":
        folder.mkdir()
    result = cli("resume", folder, "--generations", "2", "--quiet")
    expected = f"run folder {folder} does not exist" if kind == "missing" else f"{folder} is not a run folder (no run.json)"
    assert result.code == 1 and result.error_line == f"evoskill resume: error: {expected}"
    assert list(tmp_path.rglob("*")) == ([] if kind == "missing" else [folder])  # no run.lock


def test_run_into_an_existing_folder_that_is_no_run_does_not_suggest_resume(tmp_path, tiny_run):
    (tmp_path / "notes").mkdir()
    result = cli("run", tiny_run.parent / "small.toml", "--out", tmp_path / "notes", "--quiet")
    assert result.code == 1 and "is not a run folder; choose another --out" in result.error_line
    assert "resume" not in result.err


def _edit_a_fitness(run):
    path = run / "evaluations.csv"
    lines = path.read_text().splitlines()
    header, cells = lines[0].split(","), lines[1].split(",")
    cells[header.index("fitness")] = "99.0"
    lines[1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_the_report_refuses_a_hand_edited_evaluations_table(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    _edit_a_fitness(run)
    result = cli("report", run, "-o", tmp_path / "page.html")
    assert result.code == 1 and f"{run / 'evaluations.csv'} does not match the checkpoint" in result.error_line
    assert not (tmp_path / "page.html").exists()


def test_a_failed_resume_leaves_the_limits_in_run_json_unchanged(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    _edit_a_fitness(run)
    before = snapshot(run)
    result = cli("resume", run, "--generations", "3", "--quiet")
    assert result.code == 1 and "does not match the checkpoint" in result.error_line
    assert snapshot(run) == before


def _another_dataset(run, tmp_path):
    """run.json pointed at a copy of the run's dataset with one value changed."""
    info = json.loads((run / "run.json").read_text())
    other = shutil.copytree(info["dataset"], tmp_path / "other-data")
    table = sorted((other / "recordings").glob("*.csv"))[0]
    lines = table.read_text().splitlines()
    cells = lines[1].split(",")
    cells[1] = repr(float(cells[1]) + 1.0)
    lines[1] = ",".join(cells)
    table.write_text("\n".join(lines) + "\n")
    return info, other


def test_resume_export_report_and_explain_refuse_another_dataset(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    info, other = _another_dataset(run, tmp_path)
    original = info["dataset"]
    info["dataset"] = str(other)
    (run / "run.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    before = snapshot(run)
    expected = f"dataset {other} is not the dataset of run {run}: its recordings differ"
    for command in (["resume", run, "--generations", "2", "--quiet"], ["export", run, "-o", tmp_path / "a.json"],
                    ["report", run, "-o", tmp_path / "r.html"], ["explain", run]):
        result = cli(*command)
        assert result.code == 1 and expected in result.error_line
    assert snapshot(run) == before and not (tmp_path / "a.json").exists() and not (tmp_path / "r.html").exists()
    # the report's --dataset is checked the same way; the run's own dataset passes
    info["dataset"] = original
    (run / "run.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    for command in (["report", run, "--dataset", other, "-o", tmp_path / "r.html"], ["explain", run, "--dataset", other]):
        result = cli(*command)
        assert result.code == 1 and f"dataset {other} is not the dataset of run" in result.error_line
    assert cli("export", run, "-o", tmp_path / "a.json").code == 0


def test_an_absurd_state_count_is_refused_before_allocating(tmp_path, tiny_automaton, tiny_dataset):
    doc = json.loads(tiny_automaton.read_text())
    doc["hmm"]["n_states"] = 10**9
    path = tmp_path / "big.json"
    path.write_text(json.dumps(doc))
    result = cli("evaluate", path, tiny_dataset)
    assert result.code == 1 and result.error_line.startswith(f"evoskill evaluate: error: {path}: hmm: ")
    assert "n_states must be at most 1000, got 1000000000" in result.error_line


@pytest.mark.parametrize("key, value, expected", [
    ("unit_vector", ["force"], "preprocess.unit_vector must be a JSON object, got list"),
    ("zscore", "yes", "preprocess.zscore must be true or false, got 'yes'"),
    ("smoothing_window", 2.5, "preprocess.smoothing_window must be an integer 1..10000000, got 2.5"),
    ("scale", [0.0, 1.0, 1.0, 1.0, 1.0], "preprocess.scale must hold positive numbers"),
    ("resample_length", None, None),  # null is allowed; a missing key is not
])
def test_the_automatons_preprocessing_is_checked_before_use(tmp_path, tiny_automaton, tiny_dataset, key, value, expected):
    doc = json.loads(tiny_automaton.read_text())
    doc["preprocess"][key] = value
    path = tmp_path / "a.json"
    path.write_text(json.dumps(doc))
    result = cli("evaluate", path, tiny_dataset)
    if expected is None:
        assert result.code == 0
        del doc["preprocess"][key]
        path.write_text(json.dumps(doc))
        result, expected = cli("evaluate", path, tiny_dataset), f"preprocess: missing key '{key}'"
    assert result.code == 1 and result.error_line.startswith(f"evoskill evaluate: error: {path}: preprocess")
    assert expected in result.error_line


# -- arguments ---------------------------------------------------------------------------------------
def test_classify_refuses_the_same_file_twice_and_tells_a_rejected_name_apart(tmp_path, tiny_automaton, tiny_dataset):
    result = cli("classify", tiny_automaton, tiny_automaton, tiny_dataset)
    assert result.code == 1 and f"automaton file {tiny_automaton} is given twice" in result.error_line
    doc = json.loads(tiny_automaton.read_text())
    doc["name"] = "rejected"
    named = tmp_path / "named.json"
    named.write_text(json.dumps(doc))
    result = cli("classify", named, tiny_dataset)
    assert result.code == 0
    assert result.out.strip().splitlines()[-1].startswith(f"explained: {named} ")


def test_classify_without_an_automaton_says_what_is_missing(tiny_dataset):
    result = cli("classify", tiny_dataset)
    assert result.code == 2 and "give one or more AUTOMATON files, then the DATASET" in result.err


@pytest.mark.parametrize("command, expected", [
    (["evaluate", "{automaton}", "{dataset}", "--tolerance", "-3"], "argument --tolerance: expected an integer >= 0, got -3"),
    (["landscape", "{search}", "--top", "-1"], "argument --top: expected an integer >= 0, got -1"),
])
def test_negative_counts_are_usage_errors(command, expected, tiny_automaton, tiny_dataset, tiny_run):
    paths = {"automaton": tiny_automaton, "dataset": tiny_dataset, "search": tiny_run.parent / "small.toml"}
    result = cli(*(a.format(**paths) for a in command))
    assert result.code == 2 and expected in result.err


def test_a_scheduler_without_the_dask_backend_is_refused(tmp_path, tiny_run):
    result = cli("run", tiny_run.parent / "small.toml", "--out", tmp_path / "run", "--scheduler", "tcp://10.0.0.5:8786")
    assert result.code == 1 and "used only with --backend dask" in result.error_line
    assert not (tmp_path / "run").exists()
    run = copy_run(tiny_run, tmp_path / "copy")
    before = snapshot(run)
    assert cli("resume", run, "--generations", "2", "--scheduler", "tcp://10.0.0.5:8786").code == 1
    assert snapshot(run) == before


# -- messages ------------------------------------------------------------------------------------------
def test_status_prints_warnings_on_stderr(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    (run / "checkpoint.json").write_text("garbage")
    result = cli("status", run)
    assert result.code == 0 and "warning:" not in result.out
    assert result.err.startswith(f"evoskill status: warning: {run / 'checkpoint.json'} is not valid JSON")


def test_a_dataset_warning_is_one_line_once_and_silent_under_quiet(tmp_path, tiny_run):
    data = shutil.copytree(json.loads((tiny_run / "run.json").read_text())["dataset"], tmp_path / "data")
    for table in (data / "recordings").glob("*.csv"):
        lines = table.read_text().splitlines()
        lines[1:] = [",".join([*row.split(",")[:1], "1.0", *row.split(",")[2:]]) for row in lines[1:]]
        table.write_text("\n".join(lines) + "\n")
    column = lines[0].split(",")[1]
    search = tmp_path / "search.toml"
    search.write_text((tiny_run.parent / "small.toml").read_text().replace('dataset = "small-robonaut"', 'dataset = "data"'))
    result = cli("run", search, "--out", tmp_path / "run")
    assert result.code == 0
    warning = f"evoskill run: warning: dataset 'small-robonaut': channel '{column}' is constant (1.0) in every recording"
    assert [line for line in result.err.splitlines() if "warning" in line] == [
        f"{warning}; it carries no information"]
    assert "1 generation," in result.out and "1 generations" not in result.out
    quiet = cli("resume", tmp_path / "run", "--quiet")
    assert quiet.code == 0 and quiet.out == quiet.err == ""


def test_an_internal_error_is_a_traceback_and_one_line_asking_for_a_report(monkeypatch, tiny_automaton, tiny_dataset):
    from evoskill.automaton import Automaton

    def broken(cls, path):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(Automaton, "load", classmethod(broken))
    result = cli("classify", tiny_automaton, tiny_dataset)
    lines = result.err.strip().splitlines()
    assert result.code == 70 and lines[0] == "Traceback (most recent call last):"
    assert lines[-1] == ("evoskill classify: internal error, please report it with the traceback above "
                         "(ZeroDivisionError: division by zero)")


# -- writes ----------------------------------------------------------------------------------------------
def test_write_atomic_fsyncs_the_folder_and_never_touches_the_umask(tmp_path, monkeypatch):
    from evoskill.atomic import write_atomic

    previous = os.umask(0o027)
    try:
        synced = []
        real_fsync = os.fsync

        def fsync(descriptor):
            synced.append("folder" if stat.S_ISDIR(os.fstat(descriptor).st_mode) else "file")
            real_fsync(descriptor)

        def umask(mask):
            raise AssertionError("write_atomic changed the process umask")

        monkeypatch.setattr(os, "fsync", fsync)
        monkeypatch.setattr(os, "umask", umask)
        write_atomic(tmp_path / "a.txt", "text")
        monkeypatch.undo()
    finally:
        os.umask(previous)
    assert synced == ["file", "folder"]
    assert (tmp_path / "a.txt").read_text() == "text"
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o640  # 0o666 less the umask
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_resume_refuses_a_run_started_by_another_evoskill_version(tmp_path, tiny_run):
    run = copy_run(tiny_run, tmp_path / "run")
    info = json.loads((run / "run.json").read_text())
    info["evoskill_version"] = "0.0.1"
    (run / "run.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    before = snapshot(run)
    result = cli("resume", run, "--generations", "3", "--quiet")
    assert result.code == 1
    assert "started with evoskill 0.0.1" in result.error_line and "mix the fitness of two scorers" in result.error_line
    assert snapshot(run) == before
