"""Loading dataset folders, writing them back, and aligning multi-rate streams."""

import numpy as np
import pandas as pd
import pytest
from dataset_helpers import BASE_TOML, assert_same_dataset, csv_text, make_folder

from evoskill.data import load_dataset, write_dataset
from evoskill.errors import DatasetError


def test_wiping_dataset_loads_with_its_layout(wiping_path):
    data = load_dataset(wiping_path)
    assert data.name == "wiping-circular"
    assert list(data.groups) == ["position", "orientation", "force", "torque", "linvel", "angvel", "joints"]
    assert len(data.columns()) == 26
    assert sorted(data.lengths) == [1096, 1120, 1238, 1457]
    assert data.has_labels and {int(v) for r in data.recordings for v in np.unique(r.labels)} == {1, 2, 3}
    first = data.recordings[0]
    assert first.name == "demo01" and first.location == 1 and first.repetition == 1
    assert first.rate_hz == pytest.approx(91.79)
    assert "label" not in first.columns and "time" not in first.columns
    raw = pd.read_csv(wiping_path / "recordings" / "demo01.csv")
    assert np.array_equal(first.channels(["fx", "j7"]), raw[["fx", "j7"]].to_numpy())
    assert np.array_equal(first.time, raw["time"].to_numpy())
    assert data.preprocess["unit_vector"] == ["force", "torque"]


def test_wiping_dataset_round_trips(wiping_path, tmp_path):
    data = load_dataset(wiping_path)
    out = write_dataset(data, tmp_path / "copy")
    assert_same_dataset(data, load_dataset(out))


def test_write_refuses_to_overwrite(tmp_path):
    data = load_dataset(make_folder(tmp_path / "src"))
    write_dataset(data, tmp_path / "out")
    with pytest.raises(DatasetError, match="already exists"):
        write_dataset(data, tmp_path / "out")
    write_dataset(data, tmp_path / "out", overwrite=True)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_parquet_recordings_read_like_csv(tmp_path):
    csv_root = make_folder(tmp_path / "csv")
    files = {}
    for name in ("rec1", "rec2"):
        frame = pd.read_csv(csv_root / f"{name}.csv")
        frame.to_parquet(tmp_path / f"{name}.parquet")
        files[name] = frame
    toml = BASE_TOML.replace(".csv", ".parquet")
    (tmp_path / "dataset.toml").write_text(toml)
    assert_same_dataset(load_dataset(csv_root), load_dataset(tmp_path))


def test_labels_and_time_are_kept_apart_from_channels(tmp_path):
    data = load_dataset(make_folder(tmp_path))
    recording = data.recordings[0]
    assert recording.columns == ("fx", "fy", "fz", "x", "y")
    assert recording.labels.dtype == np.int64 and set(recording.labels) == {1, 2, 3}
    assert recording.time[1] == pytest.approx(0.02)


def test_text_labels_are_kept_as_text(tmp_path):
    text = csv_text().replace("\n", "\n", 1)
    lines = text.splitlines()
    header = lines[0].split(",")
    li = header.index("label")
    rows = [lines[0]] + [",".join(c if j != li else f"phase{c}" for j, c in enumerate(l.split(","))) for l in lines[1:]]
    data = load_dataset(make_folder(tmp_path, files={"rec1.csv": "\n".join(rows) + "\n", "rec2.csv": csv_text()}))
    assert data.recordings[0].labels[0] == "phase1"


MULTI_TOML = """
name = "two-rates"
align_to = "arm"

[streams.arm]
rate_hz = 10.0

[streams.hand]
rate_hz = 30.0

[groups]
arm = ["a1", "a2"]
hand = ["h1"]

[[recordings]]
files = {arm = "r1_arm.csv", hand = "r1_hand.csv"}
location = 1
repetition = 1
"""


def _multi_files(seconds: float = 20.0, hand_rate: float = 30.0):
    t_arm = np.arange(int(seconds * 10)) / 10
    t_hand = np.arange(int(seconds * hand_rate)) / hand_rate
    arm = pd.DataFrame({"a1": np.sin(0.5 * t_arm), "a2": t_arm, "label": (t_arm > 10).astype(int) + 1})
    hand = pd.DataFrame({"h1": np.cos(0.3 * t_hand)})
    return {"r1_arm.csv": arm.to_csv(index=False), "r1_hand.csv": hand.to_csv(index=False)}, t_arm


def test_streams_are_resampled_to_the_named_stream_rate(tmp_path):
    files, t_arm = _multi_files()
    recording = load_dataset(make_folder(tmp_path, MULTI_TOML, files)).recordings[0]
    assert recording.name == "r1" and recording.rate_hz == 10.0
    assert recording.columns == ("a1", "a2", "h1")
    assert len(recording) == len(t_arm)
    # the polyphase filter preserves a slow signal, away from the edges
    interior = slice(5, -5)
    assert np.allclose(recording.values[interior, 2], np.cos(0.3 * t_arm)[interior], atol=2e-3)
    assert np.array_equal(recording.values[:, 0], np.sin(0.5 * t_arm))
    assert np.array_equal(recording.labels, (t_arm > 10).astype(int) + 1)


def test_non_integer_rate_ratio_and_default_target_of_the_fastest_stream(tmp_path):
    files, _ = _multi_files(hand_rate=31.25)
    toml = MULTI_TOML.replace('align_to = "arm"\n', "").replace("rate_hz = 30.0", "rate_hz = 31.25")
    recording = load_dataset(make_folder(tmp_path, toml, files)).recordings[0]
    assert recording.rate_hz == 31.25
    t = np.arange(len(recording)) / 31.25
    assert len(recording) == 625
    # a2 is the arm clock; the polyphase filter keeps it to within its passband ripple (1e-3)
    assert np.allclose(recording.values[10:-10, 1], t[10:-10], rtol=1e-3, atol=1e-3)
    assert recording.labels[int(10.5 * 31.25)] == 2 and recording.labels[int(9.5 * 31.25)] == 1


def test_stream_rate_from_a_time_column(tmp_path):
    files, t_arm = _multi_files()
    t_hand = np.arange(600) / 30.0 + 1.0  # the hand stream starts one second later
    files["r1_hand.csv"] = pd.DataFrame({"time": t_hand, "h1": np.cos(0.3 * t_hand)}).to_csv(index=False)
    toml = MULTI_TOML.replace("[streams.hand]\nrate_hz = 30.0\n", "")
    recording = load_dataset(make_folder(tmp_path, toml, files)).recordings[0]
    assert recording.time[0] == pytest.approx(1.0)
    assert len(recording) == 190  # the shared span: 1 s to 20 s
    assert np.allclose(recording.values[5:-5, 2], np.cos(0.3 * recording.time[5:-5]), atol=2e-3)
    assert np.allclose(recording.values[:, 1], recording.time)


def test_multi_stream_errors(tmp_path):
    files, _ = _multi_files()
    no_rate = MULTI_TOML.replace("[streams.hand]\nrate_hz = 30.0\n", "")
    with pytest.raises(DatasetError, match="r1_hand.csv: stream 'hand' has no rate_hz and no time column"):
        load_dataset(make_folder(tmp_path / "a", no_rate, files))
    clash = dict(files, **{"r1_hand.csv": "a1\n1\n2\n3\n"})
    with pytest.raises(DatasetError, match="column 'a1' is in r1_arm.csv and in r1_hand.csv"):
        load_dataset(make_folder(tmp_path / "b", MULTI_TOML, clash))
    with pytest.raises(DatasetError, match="align_to = 'hnd' is not a stream name; did you mean 'hand'"):
        load_dataset(make_folder(tmp_path / "c", MULTI_TOML.replace('"arm"', '"hnd"', 1), files))
