"""Dataset folders: ``dataset.toml`` + one table per recording stream, assembled and checked."""

from __future__ import annotations

import os
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from evoskill.data.align import align_streams, stream_rate
from evoskill.data.model import Dataset, Recording
from evoskill.data.spec import NAN_POLICIES, DatasetSpec, read_spec
from evoskill.data.tables import Table, read_table
from evoskill.errors import DatasetError, DatasetWarning
from evoskill.suggest import did_you_mean


def load_folder(root: str | os.PathLike, *, nan_policy: str | None = None) -> Dataset:
    """Load a dataset folder: ``dataset.toml`` and the tables it names.

    ``nan_policy`` overrides the folder's ``nan_policy`` ("error" or "interpolate").
    """
    if "\0" in str(root):
        raise DatasetError(f"dataset folder {str(root)!r} contains a NUL character")
    root = Path(root).expanduser().resolve()
    if not root.exists():
        raise DatasetError(f"dataset folder {root} does not exist")
    if root.is_file():
        if root.name == "dataset.toml":
            root = root.parent
        else:
            raise DatasetError(f"{root} is a file; give the dataset folder holding dataset.toml")
    spec = read_spec(root)
    if nan_policy is not None:
        spec = _with_nan_policy(spec, nan_policy)
    recordings = []
    for entry in spec.recordings:
        shown = {s.name: os.path.relpath(s.path, root) for s in entry.streams}
        tables = {
            s.name: read_table(
                s.path,
                time_column=spec.time_column,
                label_column=spec.label_column,
                nan_policy=spec.nan_policy,
                shown_as=shown[s.name],
            )
            for s in entry.streams
        }
        rates = {s.name: s.rate_hz for s in entry.streams}
        recordings.append(
            assemble_recording(
                entry.name, entry.location, entry.repetition, tables, rates, spec.align_to, shown
            )
        )
    try:
        return finish_dataset(spec.name, spec.groups, recordings, spec.preprocess, spec.metadata)
    except DatasetError as error:  # the groups of dataset.toml against the tables
        raise DatasetError(f"{root / 'dataset.toml'}: {error}") from None


def folder_files(root: str | os.PathLike) -> list[Path]:
    """The files loading the folder reads: dataset.toml and every table it names (resolved)."""
    root = Path(root).expanduser().resolve()
    if root.name == "dataset.toml":
        root = root.parent
    if not (root / "dataset.toml").is_file():
        return []
    return [root / "dataset.toml", *(s.path for r in read_spec(root).recordings for s in r.streams)]


def assemble_recording(
    name: str,
    location: int | str,
    repetition: int,
    tables: dict[str, Table],
    rates: dict[str, float | None],
    align_to: str | float | None,
    shown_as: dict[str, str],
) -> Recording:
    """One recording from its stream tables: rates inferred, streams aligned."""
    rates = {s: stream_rate(t, rates[s]) for s, t in tables.items()}
    aligned = align_streams(tables, rates, align_to, shown_as)
    return Recording(
        name=name,
        location=location,
        repetition=repetition,
        columns=aligned.columns,
        values=aligned.values,
        rate_hz=aligned.rate_hz,
        time=aligned.time,
        labels=aligned.labels,
    )


def finish_dataset(
    name: str,
    groups: dict[str, tuple[str, ...]],
    recordings: list[Recording],
    preprocess: dict,
    metadata: dict[str, str],
) -> Dataset:
    """Check the recordings against the groups and the preprocessing, then build the Dataset."""
    for recording in recordings:
        present = set(recording.columns)
        for group, columns in groups.items():
            for column in columns:
                if column not in present:
                    raise DatasetError(
                        f"group '{group}' names column '{column}', which recording "
                        f"'{recording.name}' does not have{did_you_mean(column, recording.columns)}"
                    )
    window = preprocess.get("smoothing_window", 1)
    for recording in recordings:
        if len(recording) < max(window, 2):
            raise DatasetError(
                f"recording '{recording.name}' has {len(recording)} samples; the smoothing "
                f"window needs at least {max(window, 2)}"
            )
    dataset = Dataset(name, groups, recordings, preprocess, metadata)
    _warn_constant_channels(dataset)
    return dataset


def _warn_constant_channels(dataset: Dataset) -> None:
    columns = dataset.columns()
    arrays = dataset.arrays()
    low = np.min([a.min(axis=0) for a in arrays], axis=0)
    high = np.max([a.max(axis=0) for a in arrays], axis=0)
    for index in np.flatnonzero(low == high):
        warnings.warn(
            f"dataset '{dataset.name}': channel '{columns[index]}' is constant ({float(low[index])!r}) "
            "in every recording; it carries no information",
            DatasetWarning,
            stacklevel=4,
        )


def _with_nan_policy(spec: DatasetSpec, nan_policy: str) -> DatasetSpec:
    if nan_policy not in NAN_POLICIES:
        raise DatasetError(
            f"nan_policy {nan_policy!r}{did_you_mean(nan_policy, NAN_POLICIES)}; expected one "
            f"of {', '.join(NAN_POLICIES)}"
        )
    return replace(spec, nan_policy=nan_policy)
