"""Writing a dataset folder: ``dataset.toml`` plus one CSV per stream, all or nothing."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import tomli_w

from evoskill.data.model import Dataset
from evoskill.data.tables import Table
from evoskill.errors import DatasetError


def write_table(path: Path, table: Table, time_column: str = "time", label_column: str = "label") -> None:
    """One CSV: time, channels, label. Floats are written in their shortest exact form."""
    data = {}
    if table.time is not None:
        data[time_column] = table.time
    data.update(zip(table.columns, table.values.T))
    if table.labels is not None:
        data[label_column] = table.labels
    pd.DataFrame(data).to_csv(path, index=False)


def write_folder(out_dir: str | os.PathLike, fill: Callable[[Path], None], overwrite: bool) -> Path:
    """Let ``fill`` write into a temporary folder beside ``out_dir``, then move it into place.

    An interrupted write leaves no half-written dataset behind. ``overwrite`` replaces a dataset
    folder (one holding dataset.toml) and nothing else: any other file or folder is refused.
    Missing parent folders are created.
    """
    target = Path(out_dir).expanduser().resolve()
    if target.exists() or target.is_symlink():
        if not overwrite:
            raise DatasetError(f"{target} already exists; choose another folder or pass --force")
        if target.is_symlink() or not (target / "dataset.toml").is_file():
            raise DatasetError(f"{target} is not a dataset folder (no dataset.toml); --force replaces only a dataset folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    except OSError as error:  # name the folder the user asked for, not the temporary one
        raise OSError(error.errno, error.strerror, str(target)) from None
    old = staging.with_name(staging.name + ".old")
    try:
        fill(staging)
        if target.exists():
            target.rename(old)
        staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if old.exists() and not target.exists():
            old.rename(target)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return target


def write_dataset(dataset: Dataset, out_dir: str | os.PathLike, *, overwrite: bool = False,
                  extra: Callable[[Path], None] | None = None) -> Path:
    """Write ``dataset`` as a folder that ``load_dataset`` reads back identically.

    ``extra`` writes further files into the folder before it is moved into place.
    """

    def fill(folder: Path) -> None:
        (folder / "recordings").mkdir()
        entries = []
        for recording in dataset.recordings:
            relative = f"recordings/{recording.name}.csv"
            write_table(
                folder / relative,
                Table(recording.columns, recording.values, recording.time, recording.labels),
            )
            entry = {"file": relative, "location": recording.location, "repetition": recording.repetition}
            if recording.rate_hz is not None:
                entry["rate_hz"] = recording.rate_hz
            entries.append(entry)
        doc = {
            **dataset.metadata,
            "name": dataset.name,
            "groups": {name: list(columns) for name, columns in dataset.groups.items()},
            "preprocess": {k: v for k, v in dataset.preprocess.items() if v is not None},
            "recordings": entries,
        }
        (folder / "dataset.toml").write_text(tomli_w.dumps(doc), encoding="utf-8")
        if extra is not None:
            extra(folder)

    names = [r.name for r in dataset.recordings]
    if len(set(names)) != len(names):
        raise DatasetError(f"dataset '{dataset.name}': recording names are not unique: {names}")
    return write_folder(out_dir, fill, overwrite)

