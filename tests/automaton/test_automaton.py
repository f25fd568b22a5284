import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from evoskill import __version__, qs
from evoskill.automaton import SCHEMA_VERSION, Automaton, build
from evoskill.data import Dataset, Recording, load_dataset
from evoskill.errors import AutomatonError
from evoskill.fitness import Candidate, Settings, segment

from dataset_helpers import ramp_walks


@pytest.fixture(scope="module")
def saved(wiping_automaton, tmp_path_factory):
    path = tmp_path_factory.mktemp("automaton") / "automaton.json"
    wiping_automaton.save(path)
    return path


def test_export_load_decode_reproduces_the_runs_qs_sequences(wiping, wiping_automaton, saved):
    seg = segment(wiping_automaton.candidate, wiping, Settings())
    expected = qs.split(seg.states, seg.features.lengths)
    loaded = Automaton.load(saved)
    decoded = loaded.decode(wiping)
    assert decoded.keys == [r.name for r in wiping.recordings] == list(loaded.sequences)
    for mine, theirs, stored in zip(decoded.states, expected, loaded.sequences.values()):
        assert np.array_equal(mine, theirs) and np.array_equal(mine, stored)
    assert np.array_equal(np.concatenate(decoded.indeterminate), seg.indeterminate)


def test_the_document_is_plain_versioned_json_with_provenance(saved):
    doc = json.loads(saved.read_text())
    assert doc["format"] == "evoskill-automaton" and doc["version"] == SCHEMA_VERSION == 1
    assert doc["candidate"]["groups"] == ["force", "angvel"]
    assert doc["groups"] == {"force": ["fx", "fy", "fz"], "angvel": ["wx", "wy", "wz"]}
    assert doc["preprocess"]["columns"] == ["fx", "fy", "fz", "wx", "wy", "wz"]
    assert doc["states"] == ["S1", "S2", "S3"] and len(doc["hmm"]["transmat"]) == 3
    assert [s["name"] for s in doc["training"]["sequences"]] == ["demo01", "demo02", "demo03", "demo04"]
    assert set(doc["score"]["metrics"]) >= {"transition_sparsity", "determinacy", "consistency"}
    assert doc["provenance"] == {
        "search_sha256": "0" * 64, "seed": 0, "run": "wiping-test", "dataset": "wiping-circular",
        "evoskill": __version__, "numpy": np.__version__,
    }
    assert doc["settings"]["level"] == 0.5 and doc["name"] == "wiping-test"


def test_load_then_save_writes_the_same_bytes(saved, tmp_path):
    again = tmp_path / "again.json"
    Automaton.load(saved).save(again)
    assert again.read_bytes() == saved.read_bytes()


def test_a_tied_symmetric_model_with_auto_states_round_trips(tiny_robonaut, tmp_path):
    automaton = build(Candidate(("SF", "SM", "T"), "auto", "symmetric"), tiny_robonaut, Settings(max_states=3))
    automaton.save(tmp_path / "a.json")
    loaded = Automaton.load(tmp_path / "a.json")
    assert loaded.candidate.n_states == "auto" and loaded.candidate.key() == automaton.candidate.key()
    assert loaded.model.topology_.emission_of.tolist() == [0, 1, 2, 1, 0]
    assert loaded.rate_hz == (10.0,)
    for decoded, stored in zip(loaded.decode(tiny_robonaut).states, automaton.sequences.values()):
        assert np.array_equal(decoded, stored)


def test_a_degenerate_candidate_gives_a_clear_error(tiny_robonaut):
    with pytest.raises(AutomatonError, match=r"SF\|states=1.* gives no automaton: one state"):
        build(Candidate(("SF",), 1, "ergodic"), tiny_robonaut, Settings())


def _edit(doc, dotted, value):
    *parents, last = dotted.split(".")
    target = doc
    for key in parents:
        target = target[int(key)] if isinstance(target, list) else target[key]
    if value is KeyError:
        del target[last]
    else:
        target[last] = value


@pytest.mark.parametrize(
    "dotted, value, message",
    [
        ("format", "other", r'not an evoskill automaton: expected "format": "evoskill-automaton"'),
        ("version", 2, r"schema version 2; this evoskill reads version 1"),
        ("hmm.trasnmat", 1, r"hmm: unknown key 'trasnmat'; did you mean 'transmat'\?"),
        ("qs.level", KeyError, r"qs: missing key 'level'"),
        ("hmm.means", [[0.0, 0.0]] * 3, r"hmm.means has shape \(3, 2\); the preprocessing gives 6 features"),
        ("hmm.transmat", [[0.5, 0.4, 0.0]] * 3, r"hmm parameters are invalid: transmat_ must sum to 1"),
        ("hmm.topology", "spiral", r"hmm: unknown topology 'spiral'"),
        ("hmm.emission_of", [0, 1, 1], r"hmm.emission_of is \[0, 1, 1\], but the ergodic topology"),
        ("states", ["A", "A", "B"], r"states must list 3 distinct names"),
        ("training.sequences.0.states", [0, 3], r"training.sequences\[0\].states must hold state ids 0..2"),
        ("preprocess.scale", [1.0], r"preprocess: .*'scale' has 1 values for 6 columns"),
        ("score.fitness", "high", r"score.fitness must be a finite number"),
        ("candidate.n_states", "many", r'candidate.n_states must be a positive integer or "auto", got \'many\''),
    ],
)
def test_load_rejects_a_malformed_document_naming_file_and_key(saved, tmp_path, dotted, value, message):
    doc = json.loads(saved.read_text())
    _edit(doc, dotted, value)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(AutomatonError, match=message) as error:
        Automaton.load(path)
    assert str(path) in str(error.value)


def test_load_rejects_files_that_are_not_json(tmp_path):
    path = tmp_path / "model.pkl"
    path.write_bytes(b"\x80\x04\x95 pickled")
    with pytest.raises(AutomatonError, match=r"model.pkl is not valid JSON|cannot read automaton file"):
        Automaton.load(path)
    with pytest.raises(AutomatonError, match=r"nowhere.json does not exist"):
        Automaton.load(tmp_path / "nowhere.json")


# -- decoding new recordings ------------------------------------------------------------
def _first(wiping: Dataset, **changes):
    return [replace(wiping.recordings[0], **changes)]


def test_decoding_a_recording_without_a_column_names_it(wiping_automaton, wiping):
    recording = wiping.recordings[0]
    keep = [i for i, c in enumerate(recording.columns) if c != "wy"]
    data = _first(wiping, columns=tuple(recording.columns[i] for i in keep), values=recording.values[:, keep])
    with pytest.raises(AutomatonError, match=r"recording 'demo01' has no column 'wy'.*needs the columns fx, fy"):
        wiping_automaton.decode(data)


def test_decoding_nan_values_is_an_error_naming_column_and_sample(wiping_automaton, wiping):
    values = wiping.recordings[0].values.copy()
    values[17, list(wiping.recordings[0].columns).index("fz")] = np.nan
    with pytest.raises(AutomatonError, match=r"recording 'demo01': column 'fz' is nan at sample 17.*interpolate"):
        wiping_automaton.decode(_first(wiping, values=values))


def test_another_sampling_rate_is_an_error_unless_the_dataset_resamples(wiping_automaton, wiping, wiping_path, tmp_path):
    with pytest.raises(AutomatonError, match=r"sampled at 45.9 Hz; .* trained at 91.79 Hz \(align_to = 91.79"):
        wiping_automaton.decode(_first(wiping, rate_hz=45.9))
    # The same demonstration recorded at half the rate, resampled by its dataset.toml on loading.
    source = pd.read_csv(wiping_path / "recordings" / "demo01.csv")
    half = source.iloc[::2].drop(columns="time")
    (tmp_path / "half").mkdir()
    half.to_csv(tmp_path / "half" / "demo01.csv", index=False)
    groups = "\n".join(f'{g} = {json.dumps(list(c))}' for g, c in wiping.groups.items())
    (tmp_path / "half" / "dataset.toml").write_text(
        f'name = "half"\nrate_hz = 45.895\nalign_to = 91.79\n[groups]\n{groups}\n'
        '[preprocess]\nunit_vector = ["force", "torque"]\n'
        '[[recordings]]\nfile = "demo01.csv"\nlocation = 1\nrepetition = 1\n'
    )
    resampled = load_dataset(tmp_path / "half")
    decoded = wiping_automaton.decode(resampled)
    assert len(decoded.states[0]) == len(resampled.recordings[0]) == 2 * len(half)
    original = wiping_automaton.sequences["demo01"]
    n = min(len(original), len(decoded.states[0]))
    assert np.mean(decoded.states[0][:n] == original[:n]) > 0.9


def test_time_normalised_decoding_maps_t_to_the_recordings_own_samples(tiny_robonaut):
    settings = Settings(preprocess={"resample_length": 120})
    automaton = build(Candidate(("SF", "SM", "T"), 3, "left-right"), tiny_robonaut, settings)
    decoded = automaton.decode(tiny_robonaut)
    for recording, t, states in zip(tiny_robonaut.recordings, decoded.t, decoded.states):
        assert len(t) == len(states) == 120
        assert t[0] == 0 and t[-1] == len(recording) - 1 and np.all(np.diff(t) >= 0)
    table = decoded.table(automaton.state_names)
    assert list(table.columns) == ["recording", "t", "state"] and len(table) == 4 * 120
    assert set(table["state"]) <= {"S1", "S2", "S3"}


def _ramps() -> Dataset:
    """Eight recordings that rest at one posture, move to another over 8 samples, rest there."""
    recordings = [Recording(name=f"r{i + 1}", location=1, repetition=i + 1, columns=("x", "y"),
                            values=values, rate_hz=10.0) for i, values in enumerate(ramp_walks())]
    return Dataset("ramps", {"pose": ("x", "y")}, recordings)


def test_an_automaton_names_the_transit_state_that_holds_the_ramps(tmp_path):
    automaton = build(Candidate(("pose",), 3, "ergodic"), _ramps(), Settings())
    assert len(automaton.transits) == 1 and automaton.n_qualitative_states == 2
    transit = automaton.state_names[automaton.transits[0]]
    assert automaton.states_summary() == f"2 qualitative states (3 fitted; {transit} is a transit)"
    node = next(line for line in automaton.to_dot().splitlines() if f'"{transit}\\ntransit' in line)
    assert "style=dashed" in node
    automaton.save(tmp_path / "a.json")  # transits are read off the stored model and sequences
    assert Automaton.load(tmp_path / "a.json").transits == automaton.transits


def test_an_automaton_without_transits_counts_every_state(wiping_automaton):
    assert wiping_automaton.transits == ()
    assert wiping_automaton.states_summary() == "3 qualitative states"
    assert "dashed" not in wiping_automaton.to_dot()


def test_the_summary_names_every_transit(wiping_automaton):
    automaton = replace(wiping_automaton)
    automaton.__dict__["transits"] = (0, 2)  # as if computed: the property caches here
    assert automaton.states_summary() == "1 qualitative state (3 fitted; S1 and S3 are transits)"
