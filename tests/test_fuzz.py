"""Fuzzing the files the CLI reads: dataset.toml, recording tables, search files, automaton JSON
and run folders, mutated by truncating, flipping bytes, deleting and duplicating lines (keys,
rows), and replacing numbers (huge, negative, NaN) and strings (paths with '..', absolute paths).

Every mutated input goes through the CLI in process and must end in success or in one line
``evoskill CMD: error: ...`` (exit 1) naming the file or its folder; never a traceback, never a
partial output, never a changed input. Derandomized, so CI sees the same examples every time.
"""

import re
import shutil
import tempfile
from pathlib import Path
from textwrap import dedent

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dataset_helpers import csv_text, make_folder
from hardening_helpers import Result, cli, snapshot

NUMBERS = ("1e308", "-1e308", "-3", "0", "-0.0", "1000000000000", "nan", "NaN", "inf", "-inf", "1e-320", "2.5")
STRINGS = ('"../outside.csv"', '"/etc/hostname"', '""', '"sub/../../rec1.csv"', '"rec1.csv"', '"ergodic"', '"x\\u0000y"')
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE]-?\d+)?")
STRING = re.compile(rb'"[^"\n]*"')
FUZZ = settings(deadline=None, derandomize=True, suppress_health_check=list(HealthCheck), database=None)

SEARCH = """
name = "fuzz"
dataset = "data"
seed = 1
workers = 1
[search]
algorithm = "ga"
population = 3
generations = 1
[genome]
states = [2, 3]
auto_states = false
topologies = ["ergodic", "left-right"]
[hmm]
max_iter = 10
[rca]
max_clusters = 5
"""


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` with one mutation."""
    kind = draw(st.sampled_from(["truncate", "flip", "delete line", "duplicate line", "number", "string"]))
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data) - 1))]
    if kind == "flip":
        at = draw(st.integers(0, len(data) - 1))
        return data[:at] + bytes([data[at] ^ (1 << draw(st.integers(0, 7)))]) + data[at + 1:]
    if kind in ("delete line", "duplicate line"):
        lines = data.splitlines(keepends=True)
        at = draw(st.integers(0, len(lines) - 1))
        return b"".join(lines[:at] + ([] if kind == "delete line" else [lines[at]] * 2) + lines[at + 1:])
    pattern, values = (NUMBER, NUMBERS) if kind == "number" else (STRING, STRINGS)
    matches = list(pattern.finditer(data))
    if not matches:
        return data
    match = draw(st.sampled_from(matches))
    return data[: match.start()] + draw(st.sampled_from(values)).encode() + data[match.end():]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    """A folder with a 60-sample dataset (data/), a search file on it, a run of it and its automaton."""
    root = tmp_path_factory.mktemp("fuzz")
    make_folder(root / "data", files={"rec1.csv": csv_text(n=60, seed=1), "rec2.csv": csv_text(n=60, seed=2)})
    (root / "search.toml").write_text(dedent(SEARCH))
    assert cli("run", root / "search.toml", "--out", root / "run", "--quiet").code == 0
    shutil.copy(root / "run" / "best" / "automaton.json", root / "automaton.json")
    (root / "run" / "run.lock").unlink()
    return root


def check(result: Result, command: str, mutated_file: Path, inputs: Path, before: dict, out: Path | None) -> None:
    """Success, or one line naming the file; no traceback, no partial output, no changed input."""
    assert result.code in (0, 1), result.err
    assert "Traceback" not in result.err
    if result.code == 1:
        line = result.error_line
        assert line.startswith(f"evoskill {command}: error: ")
        names = (mutated_file.name, mutated_file.stem, str(mutated_file.parent))
        assert any(name in line for name in names), line
    assert snapshot(inputs) == before
    if out is not None:
        assert out.exists() == (result.code == 0)
        assert not list(out.parent.glob(".*.tmp"))


def fuzz(pristine: Path, relative: str, data, command: list, out: str | None = None) -> None:
    """Copy ``pristine``, mutate ``relative`` in the copy, run ``command`` (``{root}`` is the copy,
    ``{out}`` a new file ``out`` beside it)."""
    with tempfile.TemporaryDirectory() as temporary:
        root = Path(temporary) / "inputs"
        shutil.copytree(pristine, root)
        target = root / relative
        target.write_bytes(data.draw(mutated(target.read_bytes()), label=relative))
        before = snapshot(root)
        output = None if out is None else Path(temporary) / out
        argv = [str(a).format(root=root, out=output) for a in command]
        check(cli(*argv), command[0], target, root, before, output)


@settings(FUZZ, max_examples=60)
@given(data=st.data(), relative=st.sampled_from(["data/dataset.toml", "data/rec1.csv"]))
def test_fuzzed_datasets(pristine, data, relative):
    fuzz(pristine, relative, data, ["decode", "{root}/automaton.json", "{root}/data", "-o", "{out}"], "states.csv")


@settings(FUZZ, max_examples=60)
@given(data=st.data(), command=st.sampled_from(["decode", "evaluate"]))
def test_fuzzed_automata(pristine, data, command):
    if command == "decode":
        fuzz(pristine, "automaton.json", data, ["decode", "{root}/automaton.json", "{root}/data", "-o", "{out}"], "states.csv")
    else:
        fuzz(pristine, "automaton.json", data, ["evaluate", "{root}/automaton.json", "{root}/data"])


@settings(FUZZ, max_examples=40)
@given(data=st.data())
def test_fuzzed_search_files(pristine, data):
    argv = ["landscape", "{root}/search.toml", "--sample", "1", "--workers", "1", "--top", "1", "--out", "{out}"]
    fuzz(pristine, "search.toml", data, argv, "landscape.csv")


@settings(FUZZ, max_examples=60)
@given(data=st.data(), relative=st.sampled_from(
    ["run/run.json", "run/checkpoint.json", "run/evaluations.csv", "run/generations.csv", "run/search.toml"]),
    command=st.sampled_from(["status", "export"]))
def test_fuzzed_run_folders(pristine, data, relative, command):
    if command == "export":
        fuzz(pristine, relative, data, ["export", "{root}/run", "-o", "{out}"], "automaton.json")
    else:
        fuzz(pristine, relative, data, ["status", "{root}/run"])
