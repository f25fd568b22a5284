"""The thesis's preprocessing (3.2, 4.3) as a fitted, serialisable pipeline.

In order: select the channels of the chosen groups; project the force/moment-like groups onto
the unit sphere (3.2.1: direction only); smooth each recording with a centred moving average
(3.2.2); optionally resample each recording to a fixed length (time normalisation, 2.x) and
average the repetitions of each location (4.3); finally z-score with statistics learned from
the training data. The fitted pipeline travels inside the exported automaton, so new
recordings are transformed exactly as the training ones were.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from evoskill.data.model import Dataset, Recording
from evoskill.data.spec import PREPROCESS_CONSTRAINTS
from evoskill.errors import PreprocessError
from evoskill.validation import reported_as, validate_parameters
from evoskill.suggest import check_keys

FORMAT_VERSION = 1
# A norm or standard deviation below this is treated as zero (no direction, no spread).
TINY = 1e-12


@dataclass(frozen=True)
class Features:
    """Preprocessed sequences concatenated along time, as the HMM and clustering take them."""

    X: np.ndarray  # (sum(lengths), n_features)
    lengths: np.ndarray  # samples per sequence
    keys: list[str]  # recording name, or "location L" after averaging
    positions: list[np.ndarray] | None  # per sequence: source sample index of each output sample
    labels: list[np.ndarray] | None  # per sequence: reference labels, if every recording has them

    def sequences(self) -> list[np.ndarray]:
        return np.split(self.X, np.cumsum(self.lengths)[:-1])


@dataclass
class Preprocessor:
    """Unit vectors per group, moving-average smoothing, optional resampling and averaging of
    repetitions, z-scoring; fitted on training recordings, replayed on new ones."""

    parameter_constraints: ClassVar[dict] = PREPROCESS_CONSTRAINTS

    columns: tuple[str, ...]
    unit_vector: dict[str, tuple[str, ...]] = field(default_factory=dict)
    smoothing_window: int = 5
    resample_length: int | None = None
    average_repetitions: bool = False
    zscore: bool = True
    mean_: np.ndarray | None = None
    scale_: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.columns = tuple(self.columns)
        self.unit_vector = {g: tuple(c) for g, c in self.unit_vector.items()}
        known = set(self.columns)
        for group, columns in self.unit_vector.items():
            missing = [c for c in columns if c not in known]
            if missing:
                raise PreprocessError(
                    f"unit-vector group '{group}' has column '{missing[0]}', which is not among "
                    "the pipeline's columns"
                )
        with reported_as(PreprocessError, "preprocessing"):
            validate_parameters(self.parameter_constraints, {k: getattr(self, k) for k in self.parameter_constraints})
        if self.average_repetitions and self.resample_length is None:
            raise PreprocessError(
                "average_repetitions needs resample_length: repetitions of a location can only "
                "be averaged sample by sample once they have the same length"
            )

    @classmethod
    def for_groups(cls, dataset: Dataset, groups: Sequence[str], **settings) -> Preprocessor:
        """The pipeline for ``groups`` of ``dataset``, its [preprocess] defaults overridden by
        ``settings``."""
        options = {k: v for k, v in dataset.preprocess.items() if k != "unit_vector"}
        options.update(settings)
        unit = [g for g in dataset.preprocess.get("unit_vector", []) if g in groups]
        return cls(
            columns=tuple(dataset.columns(groups)),
            unit_vector={g: dataset.groups[g] for g in unit},
            **options,
        )

    # -- fitting and transforming -------------------------------------------------------
    def fit(self, recordings: Sequence[Recording]) -> Preprocessor:
        self.fit_transform(recordings)
        return self

    def fit_transform(self, recordings: Sequence[Recording]) -> Features:
        features = self._transform_unscaled(recordings)
        if self.zscore:
            mean = features.X.mean(axis=0)
            std = features.X.std(axis=0)
            # A constant feature keeps scale 1: it becomes all zeros, never a division by zero.
            self.mean_, self.scale_ = mean, np.where(std > TINY * np.maximum(1.0, np.abs(mean)), std, 1.0)
        return self._scaled(features)

    def transform(self, recordings: Sequence[Recording]) -> Features:
        if self.zscore and self.mean_ is None:
            raise PreprocessError("the preprocessing pipeline is not fitted: call fit first")
        return self._scaled(self._transform_unscaled(recordings))

    def _scaled(self, features: Features) -> Features:
        if not self.zscore:
            return features
        X = (features.X - self.mean_) / self.scale_
        return Features(X, features.lengths, features.keys, features.positions, features.labels)

    def _transform_unscaled(self, recordings: Sequence[Recording]) -> Features:
        if not recordings:
            raise PreprocessError("no recordings to preprocess")
        short = [r for r in recordings if len(r) < 2]
        if short:
            raise PreprocessError(f"recording '{short[0].name}' has {len(short[0])} sample; need >= 2")
        sequences = [self._unit_vectors(r.channels(self.columns)) for r in recordings]
        sequences = [moving_average(s, self.smoothing_window) for s in sequences]
        positions = [np.arange(len(s), dtype=np.float64) for s in sequences]
        labels = [r.labels for r in recordings] if all(r.labels is not None for r in recordings) else None
        if self.resample_length is not None:
            positions = [np.linspace(0.0, len(s) - 1.0, self.resample_length) for s in sequences]
            sequences = [resample_linear(s, p) for s, p in zip(sequences, positions)]
            if labels is not None:
                labels = [lab[np.rint(p).astype(np.int64)] for lab, p in zip(labels, positions)]
        keys = [r.name for r in recordings]
        if self.average_repetitions:
            sequences, keys = average_by_location(sequences, [r.location for r in recordings])
            positions = labels = None
        lengths = np.array([len(s) for s in sequences], dtype=np.int64)
        return Features(np.concatenate(sequences), lengths, keys, positions, labels)

    def _unit_vectors(self, values: np.ndarray) -> np.ndarray:
        if not self.unit_vector:
            return values
        values = values.copy()
        index = {c: i for i, c in enumerate(self.columns)}
        for columns in self.unit_vector.values():
            cols = [index[c] for c in columns]
            values[:, cols] = unit_rows(values[:, cols])
        return values

    # -- serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "version": FORMAT_VERSION,
            "columns": list(self.columns),
            "unit_vector": {g: list(c) for g, c in self.unit_vector.items()},
            "smoothing_window": self.smoothing_window,
            "resample_length": self.resample_length,
            "average_repetitions": self.average_repetitions,
            "zscore": self.zscore,
            "mean": None if self.mean_ is None else self.mean_.tolist(),
            "scale": None if self.scale_ is None else self.scale_.tolist(),
        }

    @classmethod
    def from_dict(cls, doc: dict) -> Preprocessor:
        keys = (
            "version columns unit_vector smoothing_window resample_length average_repetitions "
            "zscore mean scale"
        ).split()
        check_keys(doc, keys, "preprocessing pipeline", PreprocessError)
        if doc.get("version") != FORMAT_VERSION:
            raise PreprocessError(
                f"preprocessing pipeline has format version {doc.get('version')!r}; this "
                f"evoskill reads version {FORMAT_VERSION}"
            )
        pipeline = cls(
            columns=tuple(doc["columns"]),
            unit_vector=doc["unit_vector"],
            smoothing_window=doc["smoothing_window"],
            resample_length=doc["resample_length"],
            average_repetitions=doc["average_repetitions"],
            zscore=doc["zscore"],
        )
        for name in ("mean", "scale"):
            value = doc[name]
            if value is not None:
                array = np.asarray(value, dtype=np.float64)
                if array.shape != (len(pipeline.columns),):
                    raise PreprocessError(
                        f"preprocessing pipeline: '{name}' has {array.size} values for "
                        f"{len(pipeline.columns)} columns"
                    )
                setattr(pipeline, name + "_", array)
        return pipeline


def unit_rows(block: np.ndarray) -> np.ndarray:
    """Each row divided by its Euclidean norm (thesis 3.2.1); zero rows stay zero."""
    norms = np.linalg.norm(block, axis=1, keepdims=True)
    safe = np.where(norms > TINY, norms, 1.0)
    return np.where(norms > TINY, block / safe, 0.0)


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """Centred mean over ``width`` samples (thesis 3.2.2, width 5).

    At the edges the window shrinks to the samples that exist, so the output has the input's
    length and no padding value leaks in. Computed from cumulative sums: O(T) and loop-free.
    """
    if width <= 1:
        return values
    n = len(values)
    before, after = (width - 1) // 2, width // 2
    cumsum = np.zeros((n + 1, values.shape[1]))
    np.cumsum(values, axis=0, out=cumsum[1:])
    t = np.arange(n)
    lo = np.maximum(t - before, 0)
    hi = np.minimum(t + after, n - 1) + 1
    return (cumsum[hi] - cumsum[lo]) / (hi - lo)[:, None]


def resample_linear(values: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``values`` linearly interpolated at fractional sample ``positions`` (time normalisation)."""
    left = np.clip(np.floor(positions).astype(np.int64), 0, len(values) - 2)
    frac = (positions - left)[:, None]
    return values[left] * (1.0 - frac) + values[left + 1] * frac


def average_by_location(
    sequences: list[np.ndarray], locations: Sequence[int | str]
) -> tuple[list[np.ndarray], list[str]]:
    """Mean of the repetitions of each location (thesis 4.3), locations in first-seen order."""
    order = list(dict.fromkeys(locations))
    averaged = [
        np.mean([s for s, loc in zip(sequences, locations) if loc == location], axis=0)
        for location in order
    ]
    return averaged, [f"location {location}" for location in order]
