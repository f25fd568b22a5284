"""Decoding recordings with an automaton: the stored preprocessing, Viterbi, QS hardening.

This replays ``evoskill.fitness.segment`` step for step with the stored statistics, so the
training recordings decode to the stored QS sequences bit for bit. Recordings are checked first:
every channel of the automaton present and finite, and the sampling rate one it was trained at.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from evoskill import qs
from evoskill.data import Dataset, Recording
from evoskill.errors import AutomatonError
from evoskill.preprocess import Features
from evoskill.suggest import did_you_mean

# A recording's rate may differ this much (relative) from a training rate.
RATE_TOLERANCE = 0.01


@dataclass(frozen=True)
class Decoding:
    """Per decoded sequence (a recording, or a location after averaging): its QS sequence."""

    keys: list[str]
    states: list[np.ndarray]  # state ids
    indeterminate: list[np.ndarray]  # samples whose state posterior is indeterminate
    t: list[np.ndarray]  # each decoded sample's index in the recording's own sampling
    labels: list[np.ndarray] | None  # reference labels at the decoded samples, if all have them
    features: Features

    def table(self, state_names: Sequence[str]) -> pd.DataFrame:
        """One row per decoded sample: recording, t, state (its name)."""
        names = np.asarray(state_names, dtype=object)
        return pd.DataFrame({
            "recording": np.repeat(self.keys, [len(s) for s in self.states]),
            "t": np.concatenate(self.t),
            "state": names[np.concatenate(self.states)],
        })


def recordings_of(data: Dataset | Sequence[Recording]) -> list[Recording]:
    recordings = list(data.recordings if isinstance(data, Dataset) else data)
    if not recordings:
        raise AutomatonError("no recordings to decode")
    return recordings


def check_recordings(automaton, recordings: Sequence[Recording]) -> None:
    """Channels present and finite, sampling rate one of the training rates."""
    columns = automaton.preprocessor.columns
    for recording in recordings:
        missing = [c for c in columns if c not in recording.columns]
        if missing:
            raise AutomatonError(
                f"recording '{recording.name}' has no column '{missing[0]}'"
                f"{did_you_mean(missing[0], recording.columns)}; automaton '{automaton.name}' needs "
                f"the columns {', '.join(columns)}"
            )
        values = recording.channels(columns)
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            row, column = bad[0]
            raise AutomatonError(
                f"recording '{recording.name}': column '{columns[column]}' is {values[row, column]} at sample "
                f"{row}; the automaton decodes finite values only (nan_policy = \"interpolate\" in the "
                "dataset.toml fills gaps)"
            )
        rate = recording.rate_hz
        if rate and automaton.rate_hz and not any(
            math.isclose(rate, r, rel_tol=RATE_TOLERANCE) for r in automaton.rate_hz
        ):
            trained = ", ".join(f"{r:g}" for r in automaton.rate_hz)
            raise AutomatonError(
                f"recording '{recording.name}' is sampled at {rate:g} Hz; automaton '{automaton.name}' was "
                f"trained at {trained} Hz (align_to = {automaton.rate_hz[0]:g} in the dataset.toml "
                "resamples it on loading)"
            )


def features_of(automaton, data: Dataset | Sequence[Recording]) -> Features:
    """The checked recordings through the automaton's fitted preprocessing."""
    recordings = recordings_of(data)
    check_recordings(automaton, recordings)
    with np.errstate(all="ignore"):  # overflow from extreme values is reported just below
        features = automaton.preprocessor.transform(recordings)
    _check_finite(automaton, features, features.X, "preprocessed features")
    return features


def _check_finite(automaton, features: Features, values: np.ndarray, what: str) -> None:
    """``values`` (one row per sample of ``features``) finite, or an error naming the recording."""
    bad = ~np.isfinite(values).reshape(len(values), -1).all(axis=1)
    if bad.any():
        row = int(np.argmax(bad))
        ends = np.cumsum(features.lengths)
        index = int(np.searchsorted(ends, row, side="right"))
        raise AutomatonError(
            f"recording '{features.keys[index]}': the {what} of automaton '{automaton.name}' are not finite at "
            f"sample {row - int(ends[index] - features.lengths[index])}; the recording or the automaton holds "
            "values too extreme to compute with"
        )


def decode(automaton, data: Dataset | Sequence[Recording]) -> Decoding:
    features = features_of(automaton, data)
    model = automaton.model
    with np.errstate(all="ignore"):  # overflow from extreme values is reported just below
        path = model.predict(features.X, features.lengths)
        gamma = model.predict_proba(features.X, features.lengths)
    _check_finite(automaton, features, gamma, "state posteriors")
    states, indeterminate = qs.harden_posteriors(gamma, path, automaton.level, automaton.margin)
    lengths = features.lengths
    if features.positions is None:  # repetitions averaged: no single source recording
        t = [np.arange(n) for n in lengths]
    else:
        t = [np.rint(p).astype(np.int64) for p in features.positions]
    return Decoding(
        features.keys, qs.split(states, lengths), qs.split(indeterminate, lengths), t, features.labels, features
    )
