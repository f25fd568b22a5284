"""Every malformed dataset gets an error naming the file, the column, the row and what was expected."""

import re

import numpy as np
import pytest
from dataset_helpers import BASE_TOML, csv_text, edit_cell, make_folder

from evoskill.data import load_dataset
from evoskill.errors import DatasetError, DatasetWarning


def load_error(root) -> str:
    with pytest.raises(DatasetError) as info:
        load_dataset(root)
    return str(info.value)


def test_missing_dataset_toml_suggests_a_close_name(tmp_path):
    (tmp_path / "datset.toml").write_text("")
    message = load_error(tmp_path)
    assert "dataset.toml not found" in message and "did you mean 'datset.toml'" in message


def test_missing_folder(tmp_path):
    assert "does not exist" in load_error(tmp_path / "nowhere")


def test_misspelt_recording_file_suggests_the_real_one(tmp_path):
    toml = BASE_TOML.replace('file = "rec2.csv"', 'file = "rec_2.csv"')
    message = load_error(make_folder(tmp_path, toml))
    assert "recording 2" in message
    assert "'rec_2.csv' not found" in message
    assert "did you mean 'rec2.csv'" in message


def test_group_naming_an_absent_column(tmp_path):
    toml = BASE_TOML.replace('pos = ["x", "y"]', 'pos = ["x", "yy"]')
    message = load_error(make_folder(tmp_path, toml))
    assert "group 'pos'" in message and "column 'yy'" in message
    assert "'rec1'" in message and "did you mean 'y'" in message


def test_column_in_two_groups(tmp_path):
    toml = BASE_TOML.replace('pos = ["x", "y"]', 'pos = ["x", "fx"]')
    message = load_error(make_folder(tmp_path, toml))
    assert "column 'fx'" in message and "'force'" in message and "'pos'" in message
    assert "dataset.toml" in message


def test_non_numeric_cell_names_file_column_and_row(tmp_path):
    bad = edit_cell(csv_text(seed=2), row=6, column="fy", value="oops")
    message = load_error(make_folder(tmp_path, files={"rec1.csv": csv_text(), "rec2.csv": bad}))
    assert message.startswith("rec2.csv: column 'fy', row 7 (line 8)")
    assert "'oops' is not a number" in message


@pytest.mark.parametrize("cell, word", [("", "NaN"), ("nan", "NaN"), ("inf", "infinite")])
def test_nan_or_inf_is_an_error_by_default(tmp_path, cell, word):
    bad = edit_cell(csv_text(seed=1), row=3, column="x", value=cell)
    message = load_error(make_folder(tmp_path, files={"rec1.csv": bad, "rec2.csv": csv_text()}))
    assert message.startswith("rec1.csv: column 'x', row 4 (line 5)")
    assert word in message and 'nan_policy = "interpolate"' in message


def test_nan_policy_interpolate_fills_gaps_linearly(tmp_path):
    text = csv_text(seed=1)
    bad = edit_cell(edit_cell(text, row=3, column="x", value=""), row=0, column="y", value="nan")
    toml = 'nan_policy = "interpolate"\n' + BASE_TOML
    root = make_folder(tmp_path, toml, files={"rec1.csv": bad, "rec2.csv": csv_text()})
    clean = load_dataset(make_folder(tmp_path / "clean", files={"rec1.csv": text, "rec2.csv": csv_text()}))
    data = load_dataset(root).recordings[0]
    x, y = data.channels(["x", "y"]).T
    clean_x, clean_y = clean.recordings[0].channels(["x", "y"]).T
    assert x[3] == pytest.approx((clean_x[2] + clean_x[4]) / 2)
    assert y[0] == clean_y[1]  # an edge gap takes the nearest value
    assert np.array_equal(np.delete(x, 3), np.delete(clean_x, 3))
    # the same through the keyword override, on a folder that says nothing
    plain = make_folder(tmp_path / "plain", files={"rec1.csv": bad, "rec2.csv": csv_text()})
    assert np.array_equal(load_dataset(plain, nan_policy="interpolate").recordings[0].values, data.values)


def test_interpolate_cannot_fill_an_all_nan_column(tmp_path):
    text = csv_text(n=3, seed=1)
    for row in range(3):
        text = edit_cell(text, row=row, column="fz", value="")
    toml = 'nan_policy = "interpolate"\n' + BASE_TOML
    root = make_folder(tmp_path, toml, files={"rec1.csv": text, "rec2.csv": csv_text()})
    assert "column 'fz' has no finite value" in load_error(root)


def test_unknown_nan_policy(tmp_path):
    root = make_folder(tmp_path, 'nan_policy = "interpolat"\n' + BASE_TOML)
    assert "did you mean 'interpolate'" in load_error(root)


def test_empty_recording(tmp_path):
    header_only = csv_text().splitlines()[0] + "\n"
    root = make_folder(tmp_path, files={"rec1.csv": csv_text(), "rec2.csv": header_only})
    assert "rec2.csv: the recording is empty" in load_error(root)


def test_completely_empty_file(tmp_path):
    root = make_folder(tmp_path, files={"rec1.csv": csv_text(), "rec2.csv": ""})
    assert "rec2.csv: the file is empty" in load_error(root)


def test_recording_shorter_than_the_smoothing_window(tmp_path):
    root = make_folder(tmp_path, files={"rec1.csv": csv_text(), "rec2.csv": csv_text(n=4)})
    message = load_error(root)
    assert "'rec2' has 4 samples" in message and "smoothing window needs at least 5" in message


def test_constant_channel_warns_and_preprocessing_does_not_divide_by_zero(tmp_path):
    from evoskill.preprocess import Preprocessor

    texts = [csv_text(seed=s) for s in (1, 2)]
    for i, text in enumerate(texts):
        for row in range(20):
            text = edit_cell(text, row=row, column="y", value="2.5")
        texts[i] = text
    root = make_folder(tmp_path, files={"rec1.csv": texts[0], "rec2.csv": texts[1]})
    with pytest.warns(DatasetWarning, match=r"channel 'y' is constant \(2.5\)"):
        data = load_dataset(root)
    features = Preprocessor.for_groups(data, ["force", "pos"]).fit_transform(data.recordings)
    assert np.all(np.isfinite(features.X))
    assert np.all(features.X[:, -1] == 0.0)


def test_duplicate_recording_file(tmp_path):
    toml = BASE_TOML.replace('file = "rec2.csv"', 'file = "rec1.csv"')
    message = load_error(make_folder(tmp_path, toml))
    assert "recording 2" in message and "already used by recording 1" in message
    assert "duplicate recording entry" in message


def test_duplicate_location_and_repetition(tmp_path):
    toml = BASE_TOML.replace("repetition = 2", "repetition = 1")
    message = load_error(make_folder(tmp_path, toml))
    assert "location 1 repetition 1 is already recording 1" in message


@pytest.mark.parametrize(
    "edit, expected",
    [
        (("rate_hz = 50.0", "rate_hx = 50.0"), "unknown key 'rate_hx'; did you mean 'rate_hz'?"),
        (("[preprocess]", "[preprocess]\nsmoothing_windw = 3"), "did you mean 'smoothing_window'?"),
        (("location = 1\nrepetition = 1", "location = 1\nrepetiton = 1"), "did you mean 'repetition'?"),
        (("[groups]", "[group]"), "unknown key 'group'; did you mean 'groups'?"),
    ],
)
def test_unknown_keys_get_did_you_mean(tmp_path, edit, expected):
    message = load_error(make_folder(tmp_path, BASE_TOML.replace(*edit, 1)))
    assert "dataset.toml" in message and expected in message


def test_free_text_metadata_keys_are_allowed(tmp_path):
    toml = 'description = "d"\nsource = "s"\nlicense = "CC0-1.0"\n' + BASE_TOML
    data = load_dataset(make_folder(tmp_path, toml))
    assert data.metadata == {"name": "tiny", "description": "d", "source": "s", "license": "CC0-1.0"}


def test_invalid_toml_names_the_file(tmp_path):
    message = load_error(make_folder(tmp_path, BASE_TOML + "\n[[recordings]\n"))
    assert "dataset.toml: not valid TOML" in message


def test_unit_vector_naming_an_unknown_group(tmp_path):
    message = load_error(make_folder(tmp_path, BASE_TOML.replace('["force"]', '["forces"]')))
    assert "unit_vector names group 'forces'" in message and "did you mean 'force'" in message


def test_time_column_must_increase(tmp_path):
    bad = edit_cell(csv_text(seed=1), row=5, column="time", value="0.01")
    message = load_error(make_folder(tmp_path, files={"rec1.csv": bad, "rec2.csv": csv_text()}))
    assert re.search(r"rec1.csv: column 'time', row 6 .*does not increase", message)


def test_fractional_label_is_rejected(tmp_path):
    bad = edit_cell(csv_text(seed=1), row=2, column="label", value="1.5")
    message = load_error(make_folder(tmp_path, files={"rec1.csv": bad, "rec2.csv": csv_text()}))
    assert "rec1.csv: column 'label', row 3" in message and "not an integer" in message


def test_missing_location(tmp_path):
    message = load_error(make_folder(tmp_path, BASE_TOML.replace("location = 1\nrepetition = 2", "repetition = 2")))
    assert "recording 2: 'location' is missing" in message


def test_unknown_builtin():
    with pytest.raises(DatasetError, match="did you mean 'robonaut'"):
        load_dataset("builtin:robonat")
