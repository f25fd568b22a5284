"""The built-in datasets, by name: ``builtin:NAME`` anywhere a dataset folder is accepted.

``robonaut`` is simulated in memory (``evoskill.data.simulate``); ``wiping-circular`` and
``mocap6`` are real recordings shipped in ``builtin_data/`` with their sources and licences
(see the README in each folder).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path

from evoskill.data.folder import load_folder
from evoskill.data.model import Dataset
from evoskill.data.simulate import robonaut_dataset
from evoskill.errors import DatasetError
from evoskill.suggest import did_you_mean

PREFIX = "builtin:"
SHIPPED = ("wiping-circular", "mocap6")  # folders under builtin_data/


def shipped_path(name: str) -> Path:
    """The folder of a shipped real dataset."""
    if name not in SHIPPED:
        raise DatasetError(f"'{name}' is not a shipped dataset (shipped: {', '.join(SHIPPED)})")
    return Path(str(resources.files("evoskill.data") / "builtin_data" / name))


def _loaders() -> dict[str, Callable[..., Dataset]]:
    loaders: dict[str, Callable[..., Dataset]] = {"robonaut": lambda **_: robonaut_dataset()}
    for name in SHIPPED:
        loaders[name] = lambda name=name, **options: load_folder(shipped_path(name), **options)
    return loaders


def builtin_names() -> list[str]:
    return list(_loaders())


def load_builtin(source: str, *, nan_policy: str | None = None) -> Dataset:
    """The dataset ``builtin:NAME``."""
    name = source[len(PREFIX):]
    loaders = _loaders()
    if name not in loaders:
        raise DatasetError(
            f"unknown built-in dataset '{source}'{did_you_mean(name, list(loaders))} "
            f"(built-in: {', '.join(PREFIX + n for n in loaders)})"
        )
    return loaders[name](nan_policy=nan_policy)
