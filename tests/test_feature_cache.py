import gc

import numpy as np
import pytest

from evoskill import feature_cache
from evoskill.data import load_dataset
from evoskill.feature_cache import FeatureCache, cache_for
from evoskill.preprocess import Preprocessor


@pytest.fixture(scope="module")
def wiping():
    return load_dataset("builtin:wiping-circular")


@pytest.mark.parametrize("groups", [["force"], ["angvel", "force"], ["joints", "torque", "position", "force"]])
@pytest.mark.parametrize(
    "overrides", [{}, {"smoothing_window": 9}, {"resample_length": 200}, {"zscore": False}],
)
def test_a_subsets_cached_features_equal_the_subsets_preprocessor_output(wiping, groups, overrides):
    expected_pipeline = Preprocessor.for_groups(wiping, groups, **overrides)
    expected = expected_pipeline.fit_transform(wiping.recordings)
    features, pipeline = FeatureCache(wiping, overrides).features(groups)
    np.testing.assert_array_equal(features.X, expected.X)
    np.testing.assert_array_equal(features.lengths, expected.lengths)
    assert features.keys == expected.keys
    assert pipeline.to_dict() == expected_pipeline.to_dict()
    # the cached pipeline replays on new recordings exactly like the subset's own
    np.testing.assert_array_equal(pipeline.transform(wiping.recordings[:1]).X,
                                  expected_pipeline.transform(wiping.recordings[:1]).X)


def test_averaged_repetitions_concatenate_too():
    data = load_dataset("builtin:robonaut")
    overrides = {"resample_length": 100, "average_repetitions": True}
    expected = Preprocessor.for_groups(data, ["SF", "T"], **overrides).fit_transform(data.recordings)
    features, _ = FeatureCache(data, overrides).features(["SF", "T"])
    np.testing.assert_array_equal(features.X, expected.X)
    assert features.keys == expected.keys


def test_cached_features_are_a_copy_the_caller_may_change(wiping):
    cache = FeatureCache(wiping, {})
    first, _ = cache.features(["force"])
    first.X[:] = 0.0
    again, _ = cache.features(["force"])
    assert np.any(again.X != 0.0)


def test_one_cache_per_dataset_and_overrides_that_goes_with_the_dataset():
    data = load_dataset("builtin:wiping-circular")
    assert cache_for(data, {}) is cache_for(data, {})
    assert cache_for(data, {"smoothing_window": 3}) is not cache_for(data, {})
    key = id(data)
    assert key in feature_cache._caches
    del data
    gc.collect()
    assert key not in feature_cache._caches


def test_derived_values_are_computed_once_and_the_oldest_dropped_beyond_the_limit(wiping, monkeypatch):
    monkeypatch.setattr(feature_cache, "DERIVED_KEPT", 2)
    cache, calls = FeatureCache(wiping, {}), []

    def compute(value):
        calls.append(value)
        return [value]

    first = cache.derived("a", lambda: compute("a"))
    assert cache.derived("a", lambda: compute("again")) is first
    cache.derived("b", lambda: compute("b"))
    cache.derived("a", lambda: compute("again"))  # "a" is now the most recent
    cache.derived("c", lambda: compute("c"))  # drops "b", the least recent
    cache.derived("a", lambda: compute("again"))
    cache.derived("b", lambda: compute("b again"))
    assert calls == ["a", "b", "c", "b again"]
    cache.forget_derived()
    cache.derived("a", lambda: compute("a after forgetting"))
    assert calls[-1] == "a after forgetting"
