"""``load_dataset``: a dataset folder, or ``builtin:NAME``."""

from __future__ import annotations

import os

from evoskill.data.builtin import PREFIX, load_builtin
from evoskill.data.folder import load_folder
from evoskill.data.model import Dataset


def load_dataset(source: str | os.PathLike, *, nan_policy: str | None = None) -> Dataset:
    """Load a dataset folder (``dataset.toml`` + tables) or a built-in dataset by name.

    ``nan_policy`` overrides the folder's ``nan_policy`` ("error" or "interpolate").
    """
    if str(source).startswith(PREFIX):
        return load_builtin(str(source), nan_policy=nan_policy)
    return load_folder(source, nan_policy=nan_policy)
