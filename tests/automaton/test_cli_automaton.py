from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from evoskill.automaton import build
from evoskill.automaton.classify import classify
from evoskill.cli import main
from evoskill.data import Dataset
from evoskill.fitness import Candidate, Settings


@pytest.fixture(scope="module")
def saved(wiping_automaton, tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "automaton.json"
    wiping_automaton.save(path)
    return path


def test_decode_writes_recording_t_state_and_prints_the_sequences(saved, wiping_automaton, wiping_path, tmp_path, capsys):
    out = tmp_path / "states.csv"
    assert main(["decode", str(saved), str(wiping_path), "-o", str(out)]) == 0
    table = pd.read_csv(out)
    assert list(table.columns) == ["recording", "t", "state"]
    for name, states in wiping_automaton.sequences.items():
        rows = table[table["recording"] == name]
        assert rows["t"].tolist() == list(range(len(states)))
        assert rows["state"].tolist() == [wiping_automaton.state_names[s] for s in states]
    printed = capsys.readouterr().out
    assert all(f"  {name}: S" in printed for name in wiping_automaton.sequences)


def test_decode_errors_name_the_automaton_file(tmp_path, wiping_path, capsys):
    (tmp_path / "bad.json").write_text("{}")
    assert main(["decode", str(tmp_path / "bad.json"), str(wiping_path), "-o", str(tmp_path / "s.csv")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill decode: error:") and "bad.json is not an evoskill automaton" in err


def test_classify_accepts_training_recordings_and_rejects_noise(wiping, wiping_automaton):
    position = build(Candidate(("position",), 3, "ergodic"), wiping, Settings(), {"run": "position"})
    rng = np.random.default_rng(0)
    first = wiping.recordings[0]
    noise = replace(first, name="noise", values=first.values + 5 * rng.standard_normal(first.values.shape))
    data = Dataset(wiping.name, wiping.groups, [*wiping.recordings, noise], wiping.preprocess)
    table = classify([wiping_automaton, position], ["force", "position"], data)
    assert list(table.columns) == ["recording", "explained_by", "force", "position"]
    assert table["recording"].tolist() == ["demo01", "demo02", "demo03", "demo04", "noise"]
    training = table.iloc[:4]
    assert set(training["explained_by"]) <= {"force", "position"}
    # Every training recording passes both thresholds (they are calibrated on it) ...
    thresholds = [wiping_automaton.classification["threshold"], position.classification["threshold"]]
    assert (training[["force", "position"]].to_numpy() >= thresholds).all()
    # ... and the winner is the automaton it exceeds the threshold of by more.
    above = training[["force", "position"]].to_numpy() - thresholds
    assert training["explained_by"].tolist() == [["force", "position"][i] for i in above.argmax(axis=1)]
    assert table["explained_by"].iloc[4] == "rejected"


def test_classify_command_prints_one_line_per_recording(saved, wiping_path, tmp_path, capsys):
    copy = tmp_path / "copy.json"
    copy.write_bytes(saved.read_bytes())
    assert main(["classify", str(saved), str(copy), str(wiping_path)]) == 0
    out = capsys.readouterr().out
    assert out.count(str(saved)) >= 2 and out.count(str(copy)) >= 2  # same names: told apart by their paths
    assert all(name in out for name in ["demo01", "demo02", "demo03", "demo04"]) and "rejected 0" in out


def test_evaluate_needs_labels(saved, wiping, tmp_path, capsys):
    from evoskill.data import write_dataset

    unlabelled = Dataset(wiping.name, wiping.groups, [replace(r, labels=None) for r in wiping.recordings], wiping.preprocess)
    write_dataset(unlabelled, tmp_path / "unlabelled")
    assert main(["evaluate", str(saved), str(tmp_path / "unlabelled")]) == 1
    assert "recording 'demo01' has no reference labels" in capsys.readouterr().err


def test_evaluate_prints_every_metric(saved, wiping_path, capsys):
    assert main(["evaluate", str(saved), str(wiping_path), "--tolerance", "10"]) == 0
    out = capsys.readouterr().out
    for text in ["accuracy", "NMI", "ARI", "transition F1 (within 10 samples)", "states 3"]:
        assert text in out


def test_classify_prefers_the_larger_margin_over_the_larger_raw_likelihood(wiping, wiping_automaton):
    position = build(Candidate(("position",), 3, "ergodic"), wiping, Settings(), {"run": "position"})
    one = Dataset(wiping.name, wiping.groups, wiping.recordings[:1], wiping.preprocess)
    raw = classify([wiping_automaton, position], ["force", "position"], one)
    higher, lower = sorted(["force", "position"], key=lambda name: -raw[name].iloc[0])
    automata = {"force": wiping_automaton, "position": position}
    # the higher raw score clears its threshold by 0.1 nats per sample, the lower one by 1
    margins = {higher: 0.1, lower: 1.0}
    moved = {
        name: replace(automaton, classification={**automaton.classification,
                                                  "threshold": raw[name].iloc[0] - margins[name]})
        for name, automaton in automata.items()
    }
    table = classify([moved["force"], moved["position"]], ["force", "position"], one)
    assert raw[higher].iloc[0] > raw[lower].iloc[0] and table["explained_by"].iloc[0] == lower
