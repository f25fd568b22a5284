"""Each group's preprocessed features, computed once per dataset and reused by every candidate.

Every preprocessing step acts on one group (unit vectors) or one column (moving average,
resampling, averaging of repetitions, z-score), so a subset's features are the concatenation of
its groups' blocks, preprocessed one group at a time: exactly what ``Preprocessor.for_groups``
gives for the subset. A search therefore preprocesses each group once per worker, not once per
candidate, and the selection coherence (which needs every reference group) costs no extra
preprocessing. The cache also keeps the last few values derived from a subset's features
(RCA's clustering), which the search's other state counts and topologies reuse.
"""

from __future__ import annotations

import json
import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence

import numpy as np

from evoskill.data import Dataset
from evoskill.preprocess import Features, Preprocessor


DERIVED_KEPT = 128  # per subset, RCA's clustering (prototypes, a label byte per sample) and its gains


class FeatureCache:
    """The preprocessed blocks of one dataset's groups under one set of preprocessing overrides."""

    def __init__(self, dataset: Dataset, overrides: dict):
        # Held weakly: the cache of a dataset must not keep the dataset alive (see cache_for).
        self._dataset = weakref.ref(dataset)
        self.overrides = dict(overrides)
        self._blocks: dict[str, tuple[Features, Preprocessor]] = {}
        self._derived: OrderedDict = OrderedDict()

    @property
    def dataset(self) -> Dataset:
        dataset = self._dataset()
        if dataset is None:
            raise ReferenceError("the dataset of this feature cache no longer exists")
        return dataset

    def features(self, groups: Sequence[str]) -> tuple[Features, Preprocessor]:
        """The features of ``groups`` (in that order) and their fitted pipeline."""
        blocks = [self._block(group) for group in groups]
        pipeline = Preprocessor.for_groups(self.dataset, groups, **self.overrides)
        if pipeline.zscore:
            pipeline.mean_ = np.concatenate([p.mean_ for _, p in blocks])
            pipeline.scale_ = np.concatenate([p.scale_ for _, p in blocks])
        first = blocks[0][0]
        X = np.hstack([f.X for f, _ in blocks])
        return Features(X, first.lengths, first.keys, first.positions, first.labels), pipeline

    def derived(self, key: Hashable, compute: Callable[[], object]):
        """What ``compute()`` derives from these features (RCA's clustering of a subset), kept
        for the last DERIVED_KEPT keys: a search evaluates one subset at many state counts and
        topologies. ``compute`` must be deterministic, so a kept value equals a new one."""
        if key in self._derived:
            self._derived.move_to_end(key)
            return self._derived[key]
        value = self._derived[key] = compute()
        if len(self._derived) > DERIVED_KEPT:
            self._derived.popitem(last=False)
        return value

    def forget_derived(self) -> None:
        """Drop every kept derived value (a benchmark timing one whole evaluation does)."""
        self._derived.clear()

    def _block(self, group: str) -> tuple[Features, Preprocessor]:
        if group not in self._blocks:
            pipeline = Preprocessor.for_groups(self.dataset, [group], **self.overrides)
            self._blocks[group] = (pipeline.fit_transform(self.dataset.recordings), pipeline)
        return self._blocks[group]


# One cache per live dataset object and preprocessing: a worker process keeps the dataset it was
# given for its whole life, so its cache lives as long, and goes with the dataset.
_caches: dict[int, dict[str, FeatureCache]] = {}


def cache_for(dataset: Dataset, overrides: dict) -> FeatureCache:
    """The feature cache of ``dataset`` under the preprocessing ``overrides``."""
    per_dataset = _caches.get(id(dataset))
    if per_dataset is None:
        per_dataset = _caches[id(dataset)] = {}
        weakref.finalize(dataset, _caches.pop, id(dataset), None)
    key = json.dumps(overrides, sort_keys=True, default=str)
    if key not in per_dataset:
        per_dataset[key] = FeatureCache(dataset, overrides)
    return per_dataset[key]
