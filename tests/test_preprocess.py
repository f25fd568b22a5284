import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from evoskill.data import Dataset, Recording
from evoskill.errors import EvoskillError
from evoskill.preprocess import Preprocessor, average_by_location, moving_average, resample_linear, unit_rows


def make_dataset(lengths=(30, 40, 35, 50), seed=0) -> Dataset:
    rng = np.random.default_rng(seed)
    recordings = [
        Recording(
            name=f"r{i}",
            location=1 + i // 2,
            repetition=1 + i % 2,
            columns=("fx", "fy", "a", "b"),
            values=rng.normal(size=(n, 4)) * [3.0, 3.0, 1.0, 10.0] + [0, 0, 5, -2],
            labels=np.arange(n) * 3 // n,
        )
        for i, n in enumerate(lengths)
    ]
    groups = {"force": ("fx", "fy"), "other": ("a", "b")}
    preprocess = {"unit_vector": ["force"], "smoothing_window": 5}
    return Dataset("test", groups, recordings, preprocess)


def test_moving_average_interior_matches_thesis_formula_and_edges_shrink():
    x = np.random.default_rng(1).normal(size=(12, 3))
    y = moving_average(x, 5)
    for t in range(2, 10):
        assert np.allclose(y[t], x[t - 2 : t + 3].mean(axis=0))  # thesis 3.2.2
    assert np.allclose(y[0], x[:3].mean(axis=0))
    assert np.allclose(y[1], x[:4].mean(axis=0))
    assert np.allclose(y[-1], x[-3:].mean(axis=0))
    assert np.allclose(moving_average(x, 4)[5], x[4:8].mean(axis=0))
    assert moving_average(x, 1) is x


def test_unit_rows_gives_directions_and_keeps_zero_vectors_zero():
    block = np.array([[3.0, 4.0], [0.0, 0.0], [-2.0, 0.0]])
    assert np.allclose(unit_rows(block), [[0.6, 0.8], [0.0, 0.0], [-1.0, 0.0]])


@given(arrays(np.float64, (7, 3), elements=st.floats(-1e6, 1e6)))
def test_unit_rows_norms_are_one_or_zero(block):
    norms = np.linalg.norm(unit_rows(block), axis=1)
    assert np.all(np.isclose(norms, 1.0) | (norms == 0.0))


def test_resample_linear_hits_endpoints_and_interpolates():
    x = np.arange(10.0)[:, None] * [1.0, -2.0]
    positions = np.linspace(0, 9, 4)
    assert np.allclose(resample_linear(x, positions), positions[:, None] * [1.0, -2.0])


def test_pipeline_fits_zscore_on_training_data_only():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["force", "other"])
    train = pipeline.fit_transform(data.recordings[:3])
    assert np.allclose(train.X.mean(axis=0), 0.0, atol=1e-12)
    assert np.allclose(train.X.std(axis=0), 1.0)
    test = pipeline.transform(data.recordings[3:])
    assert not np.allclose(test.X.mean(axis=0), 0.0, atol=1e-3)  # statistics are not refitted
    assert list(train.lengths) == [30, 40, 35] and train.keys == ["r0", "r1", "r2"]


def test_pipeline_steps_in_thesis_order():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["force", "other"], zscore=False)
    features = pipeline.fit_transform(data.recordings[:1])
    raw = data.recordings[0].values
    expected = np.hstack([unit_rows(raw[:, :2]), raw[:, 2:]])
    assert np.allclose(features.X, moving_average(expected, 5))


def test_unit_vector_group_not_selected_is_left_out():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["other"])
    assert pipeline.unit_vector == {} and pipeline.columns == ("a", "b")


def test_resample_and_average_repetitions():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["other"], resample_length=25, average_repetitions=True, zscore=False)
    features = pipeline.fit_transform(data.recordings)
    assert list(features.lengths) == [25, 25] and features.keys == ["location 1", "location 2"]
    single = Preprocessor.for_groups(data, ["other"], resample_length=25, zscore=False)
    per_rep = single.fit_transform(data.recordings).sequences()
    assert np.allclose(features.sequences()[1], (per_rep[2] + per_rep[3]) / 2)
    assert features.labels is None and features.positions is None


def test_labels_and_positions_follow_resampling():
    data = make_dataset()
    features = Preprocessor.for_groups(data, ["other"], resample_length=10).fit_transform(data.recordings)
    assert all(len(lab) == 10 for lab in features.labels)
    assert np.array_equal(features.positions[3], np.linspace(0, 49, 10))
    assert np.array_equal(features.labels[3], data.recordings[3].labels[np.rint(np.linspace(0, 49, 10)).astype(int)])


def test_average_by_location_keeps_first_seen_order():
    seqs = [np.full((2, 1), v) for v in (1.0, 5.0, 3.0)]
    averaged, keys = average_by_location(seqs, ["b", "a", "b"])
    assert keys == ["location b", "location a"]
    assert np.allclose(averaged[0], 2.0) and np.allclose(averaged[1], 5.0)


def test_serialised_pipeline_replays_exactly():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["force", "other"], resample_length=20)
    pipeline.fit(data.recordings)
    restored = Preprocessor.from_dict(json.loads(json.dumps(pipeline.to_dict())))
    assert np.array_equal(restored.transform(data.recordings).X, pipeline.transform(data.recordings).X)


def test_serialised_pipeline_rejects_other_versions_and_keys():
    doc = Preprocessor(columns=("a",)).to_dict()
    with pytest.raises(EvoskillError, match="format version 99"):
        Preprocessor.from_dict({**doc, "version": 99})
    with pytest.raises(EvoskillError, match="unknown key 'zscor'; did you mean 'zscore'"):
        Preprocessor.from_dict({**doc, "zscor": True})


def test_transform_needs_fit_and_the_columns():
    data = make_dataset()
    pipeline = Preprocessor.for_groups(data, ["force"])
    with pytest.raises(EvoskillError, match="not fitted"):
        pipeline.transform(data.recordings)
    pipeline.fit(data.recordings)
    other = Recording("new", 1, 1, ("fx", "fz"), np.ones((10, 2)))
    with pytest.raises(EvoskillError, match="'new' has no column 'fy'"):
        pipeline.transform([other])


def test_averaging_without_fixed_length_is_refused():
    with pytest.raises(EvoskillError, match="average_repetitions needs resample_length"):
        Preprocessor(columns=("a",), average_repetitions=True)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 40), st.integers(1, 9))
def test_zscored_output_is_finite_for_any_length_and_window(n, width):
    rng = np.random.default_rng(n)
    values = rng.normal(size=(n, 3))
    values[:, 2] = 7.0  # a constant channel
    rec = Recording("r", 1, 1, ("fx", "fy", "c"), values)
    data = Dataset("d", {"force": ("fx", "fy"), "c": ("c",)}, [rec], {"unit_vector": ["force"]})
    features = Preprocessor.for_groups(data, ["force", "c"], smoothing_window=width).fit_transform([rec])
    assert features.X.shape == (n, 3) and np.all(np.isfinite(features.X))
