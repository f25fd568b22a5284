"""In-memory dataset: recordings of channels, with the groups that name subsets of them."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from evoskill.errors import DatasetError
from evoskill.suggest import did_you_mean


@dataclass(frozen=True, eq=False)
class Recording:
    """One demonstration: ``values[t, c]`` is channel ``columns[c]`` at sample ``t``.

    ``labels`` (reference segment ids per sample) are kept apart from the channels; the search
    never reads them.
    """

    name: str
    location: int | str
    repetition: int
    columns: tuple[str, ...]
    values: np.ndarray
    rate_hz: float | None = None
    time: np.ndarray | None = None
    labels: np.ndarray | None = None

    def __len__(self) -> int:
        return self.values.shape[0]

    def channels(self, columns: Sequence[str]) -> np.ndarray:
        """The named columns as a (n_samples, len(columns)) array, in that order."""
        index = {c: i for i, c in enumerate(self.columns)}
        missing = [c for c in columns if c not in index]
        if missing:
            raise DatasetError(
                f"recording '{self.name}' has no column '{missing[0]}'"
                f"{did_you_mean(missing[0], self.columns)}"
            )
        return self.values[:, [index[c] for c in columns]]


@dataclass(eq=False)
class Dataset:
    """Recordings plus the ``groups`` (name -> columns) a genome's mask selects from."""

    name: str
    groups: dict[str, tuple[str, ...]]
    recordings: list[Recording]
    preprocess: dict = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def group_names(self) -> list[str]:
        return list(self.groups)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([len(r) for r in self.recordings], dtype=np.int64)

    @property
    def has_labels(self) -> bool:
        return all(r.labels is not None for r in self.recordings)

    def columns(self, groups: Iterable[str] | None = None) -> list[str]:
        """Columns of ``groups`` (all groups if None), in group order."""
        names = self.group_names if groups is None else list(groups)
        columns = []
        for name in names:
            if name not in self.groups:
                raise DatasetError(
                    f"dataset '{self.name}' has no group '{name}'{did_you_mean(name, self.groups)}"
                    f" (groups: {', '.join(self.groups)})"
                )
            columns.extend(self.groups[name])
        return columns

    def arrays(self, groups: Iterable[str] | None = None) -> list[np.ndarray]:
        """One (n_samples, n_columns) array per recording with the columns of ``groups``."""
        columns = self.columns(groups)
        return [r.channels(columns) for r in self.recordings]

    def __repr__(self) -> str:
        lengths = self.lengths
        return (
            f"Dataset({self.name!r}: {len(self.recordings)} recordings, "
            f"{lengths.min()}-{lengths.max()} samples, {len(self.groups)} groups, "
            f"{len(self.columns())} grouped channels)"
        )
