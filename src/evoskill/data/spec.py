"""The ``dataset.toml`` contract: parsing and validation into a :class:`DatasetSpec`.

A dataset folder holds ``dataset.toml`` and one table (CSV or Parquet) per recording, or one
table per stream for recordings made of several streams sampled at different rates::

    name = "wiping-circular"          # free-text metadata: name, description, source, license
    rate_hz = 91.79                   # default sampling rate of single-stream recordings
    nan_policy = "error"              # or "interpolate"
    time_column = "time"              # optional column with time in seconds (default "time")
    label_column = "label"            # optional reference segment ids (default "label")
    align_to = "arm"                  # multi-stream: stream name or a rate in Hz

    [streams.arm]                     # multi-stream: default rate of each stream
    rate_hz = 10.0

    [groups]                          # group name -> columns; a column is in one group at most
    force = ["fx", "fy", "fz"]

    [preprocess]                      # defaults for the preprocessing pipeline
    unit_vector = ["force"]
    smoothing_window = 5

    [[recordings]]
    file = "recordings/demo01.csv"    # or files = {arm = "...", hand = "..."}
    location = 1
    repetition = 1
    # rate_hz = 91.8 (or {arm = 10.0, hand = 31.25}) overrides the defaults above
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from evoskill.errors import DatasetError
from evoskill.validation import Boolean, Integer, reported_as, validate_parameters
from evoskill.suggest import check_keys, did_you_mean
from evoskill.tomlfile import read_toml

METADATA_KEYS = ("name", "description", "source", "license")
TOP_KEYS = METADATA_KEYS + (
    "rate_hz",
    "nan_policy",
    "time_column",
    "label_column",
    "align_to",
    "streams",
    "groups",
    "preprocess",
    "recordings",
)
PREPROCESS_KEYS = (
    "unit_vector",
    "smoothing_window",
    "resample_length",
    "average_repetitions",
    "zscore",
)
RECORDING_KEYS = ("file", "files", "location", "repetition", "rate_hz")
STREAM_KEYS = ("rate_hz",)
NAN_POLICIES = ("error", "interpolate")

# The [preprocess] settings besides unit_vector: the dataset folder and Preprocessor check them.
PREPROCESS_CONSTRAINTS = {
    "smoothing_window": Integer(1),
    "resample_length": Integer(2, optional=True),
    "average_repetitions": Boolean(),
    "zscore": Boolean(),
}


@dataclass(frozen=True)
class StreamSpec:
    """One table file of a recording."""

    name: str
    path: Path
    rate_hz: float | None


@dataclass(frozen=True)
class RecordingSpec:
    index: int  # 1-based position in the [[recordings]] list, for error messages
    location: int | str
    repetition: int
    streams: tuple[StreamSpec, ...]

    @property
    def name(self) -> str:
        """The file stem of the recording's (first) table: how users refer to it."""
        stem = self.streams[0].path.stem
        if len(self.streams) > 1 and stem.endswith("_" + self.streams[0].name):
            stem = stem[: -len(self.streams[0].name) - 1]
        return stem


@dataclass(frozen=True)
class DatasetSpec:
    root: Path
    name: str
    metadata: dict[str, str]
    groups: dict[str, tuple[str, ...]]
    preprocess: dict
    recordings: tuple[RecordingSpec, ...]
    nan_policy: str = "error"
    time_column: str = "time"
    label_column: str = "label"
    align_to: str | float | None = None
    stream_rates: dict[str, float] = field(default_factory=dict)


def read_spec(root: Path) -> DatasetSpec:
    """Parse and validate ``root/dataset.toml``; every error names the file and the entry."""
    root = root.resolve()
    toml_path = root / "dataset.toml"
    doc = read_toml(toml_path, DatasetError, "a dataset folder needs a dataset.toml")
    where = str(toml_path)
    check_keys(doc, TOP_KEYS, where, DatasetError)

    metadata = {key: _string(doc[key], key, where) for key in METADATA_KEYS if key in doc}
    nan_policy = doc.get("nan_policy", "error")
    if nan_policy not in NAN_POLICIES:
        raise DatasetError(
            f"{where}: nan_policy = {nan_policy!r}{did_you_mean(str(nan_policy), NAN_POLICIES)}; "
            f"expected one of {', '.join(NAN_POLICIES)}"
        )
    stream_rates = _stream_rates(doc.get("streams", {}), where)
    default_rate = _optional_rate(doc.get("rate_hz"), "rate_hz", where)
    groups = _groups(doc.get("groups"), where)
    preprocess = preprocess_settings(doc.get("preprocess", {}), groups, where)
    recordings = _recordings(doc.get("recordings"), root, default_rate, stream_rates, where)
    align_to = doc.get("align_to")
    if align_to is not None:
        if isinstance(align_to, str):
            names = {s.name for r in recordings for s in r.streams}
            if align_to not in names:
                raise DatasetError(
                    f"{where}: align_to = '{align_to}' is not a stream name"
                    f"{did_you_mean(align_to, names)} (streams: {', '.join(sorted(names))})"
                )
        else:
            align_to = _optional_rate(align_to, "align_to", where)
    return DatasetSpec(
        root=root,
        name=metadata.get("name", root.name),
        metadata=metadata,
        groups=groups,
        preprocess=preprocess,
        recordings=recordings,
        nan_policy=nan_policy,
        time_column=_string(doc.get("time_column", "time"), "time_column", where),
        label_column=_string(doc.get("label_column", "label"), "label_column", where),
        align_to=align_to,
        stream_rates=stream_rates,
    )


def _string(value, key: str, where: str) -> str:
    if not isinstance(value, str):
        raise DatasetError(f"{where}: {key} must be a string, got {value!r}")
    return value


def _optional_rate(value, key: str, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise DatasetError(f"{where}: {key} must be a positive number of Hz, got {value!r}")
    return float(value)


def _stream_rates(streams, where: str) -> dict[str, float]:
    if not isinstance(streams, dict):
        raise DatasetError(f"{where}: [streams] must be a table of stream name -> {{rate_hz}}")
    rates = {}
    for name, table in streams.items():
        if not isinstance(table, dict):
            raise DatasetError(f"{where}: [streams.{name}] must be a table with rate_hz")
        check_keys(table, STREAM_KEYS, f"{where}: [streams.{name}]", DatasetError)
        rate = _optional_rate(table.get("rate_hz"), f"streams.{name}.rate_hz", where)
        if rate is not None:
            rates[name] = rate
    return rates


def _groups(groups, where: str) -> dict[str, tuple[str, ...]]:
    if not isinstance(groups, dict) or not groups:
        raise DatasetError(
            f"{where}: a [groups] table is required, mapping group names to lists of columns"
        )
    owner: dict[str, str] = {}
    result = {}
    for name, columns in groups.items():
        if (
            not isinstance(columns, list)
            or not columns
            or not all(isinstance(c, str) for c in columns)
        ):
            raise DatasetError(
                f"{where}: group '{name}' must be a non-empty list of column names, got {columns!r}"
            )
        for column in columns:
            if column in owner:
                other = owner[column]
                raise DatasetError(
                    f"{where}: column '{column}' is in group '{other}' and in group '{name}'"
                    if other != name
                    else f"{where}: group '{name}' lists column '{column}' twice"
                )
            owner[column] = name
        result[name] = tuple(columns)
    return result


def preprocess_settings(table, groups: dict, where: str) -> dict:
    """The [preprocess] table validated, with defaults filled in."""
    if not isinstance(table, dict):
        raise DatasetError(f"{where}: [preprocess] must be a table")
    check_keys(table, PREPROCESS_KEYS, f"{where}: [preprocess]", DatasetError)
    unit_vector = table.get("unit_vector", [])
    if not isinstance(unit_vector, list):
        raise DatasetError(f"{where}: [preprocess] unit_vector must be a list of group names")
    for group in unit_vector:
        if group not in groups:
            raise DatasetError(
                f"{where}: [preprocess] unit_vector names group '{group}', which is not in "
                f"[groups]{did_you_mean(str(group), groups)}"
            )
    settings = {
        "smoothing_window": table.get("smoothing_window", 5),
        "resample_length": table.get("resample_length"),
        "average_repetitions": table.get("average_repetitions", False),
        "zscore": table.get("zscore", True),
    }
    with reported_as(DatasetError, f"{where}: [preprocess]"):
        validate_parameters(PREPROCESS_CONSTRAINTS, settings)
    return {"unit_vector": list(unit_vector), **settings}


def _recordings(entries, root: Path, default_rate, stream_rates, where: str):
    if not isinstance(entries, list) or not entries:
        raise DatasetError(f"{where}: at least one [[recordings]] entry is required")
    specs = []
    seen_files: dict[Path, int] = {}
    seen_keys: dict[tuple, int] = {}
    for index, entry in enumerate(entries, start=1):
        here = f"{where}: recording {index}"
        if not isinstance(entry, dict):
            raise DatasetError(f"{here}: must be a table with file, location and repetition")
        check_keys(entry, RECORDING_KEYS, here, DatasetError)
        for key in ("location", "repetition"):
            if key not in entry:
                raise DatasetError(f"{here}: '{key}' is missing")
        location, repetition = entry["location"], entry["repetition"]
        if isinstance(location, bool) or not isinstance(location, int | str):
            raise DatasetError(f"{here}: location must be an integer or a string, got {location!r}")
        if isinstance(repetition, bool) or not isinstance(repetition, int):
            raise DatasetError(f"{here}: repetition must be an integer, got {repetition!r}")
        streams = _streams(entry, root, default_rate, stream_rates, here)
        for stream in streams:
            if stream.path in seen_files:
                raise DatasetError(
                    f"{here}: file '{stream.path.relative_to(root)}' is already used by "
                    f"recording {seen_files[stream.path]} (duplicate recording entry)"
                )
            seen_files[stream.path] = index
        key = (location, repetition)
        if key in seen_keys:
            raise DatasetError(
                f"{here}: location {location!r} repetition {repetition} is already recording "
                f"{seen_keys[key]} (duplicate recording entry)"
            )
        seen_keys[key] = index
        specs.append(RecordingSpec(index, location, repetition, streams))
    return tuple(specs)


def _streams(entry: dict, root: Path, default_rate, stream_rates, here: str):
    if ("file" in entry) == ("files" in entry):
        raise DatasetError(f"{here}: give exactly one of 'file' (one table) or 'files' (streams)")
    rate = entry.get("rate_hz")
    if "file" in entry:
        files = {"main": entry["file"]}
        if isinstance(rate, dict):
            raise DatasetError(f"{here}: rate_hz must be a number for a single-file recording")
        rates = {"main": _optional_rate(rate, "rate_hz", here) or default_rate}
    else:
        files = entry["files"]
        if not isinstance(files, dict) or not files:
            raise DatasetError(f"{here}: files must be a table of stream name -> file")
        rate = rate or {}
        if not isinstance(rate, dict):
            raise DatasetError(f"{here}: rate_hz must be a table of stream name -> Hz")
        for name in rate:
            if name not in files:
                raise DatasetError(
                    f"{here}: rate_hz names stream '{name}', which is not in files"
                    f"{did_you_mean(name, files)}"
                )
        rates = {
            name: _optional_rate(rate.get(name), f"rate_hz.{name}", here) or stream_rates.get(name)
            for name in files
        }
    streams = []
    for name, relative in files.items():
        if not isinstance(relative, str):
            raise DatasetError(f"{here}: file of stream '{name}' must be a path string")
        path = _inside(root, relative, here)
        if not path.is_file():
            siblings = [str(p.relative_to(root)) for p in path.parent.glob("*")] if path.parent.is_dir() else []
            raise DatasetError(
                f"{here}: file '{relative}' not found in {root}{did_you_mean(relative, siblings)}"
            )
        if path.suffix.lower() not in (".csv", ".parquet"):
            raise DatasetError(f"{here}: file '{relative}' must be a .csv or .parquet table")
        streams.append(StreamSpec(name, path, rates[name]))
    return tuple(streams)


def _inside(root: Path, relative: str, here: str) -> Path:
    """The resolved path of a table named in dataset.toml; it must lie inside the dataset folder.

    Absolute paths are refused, and so are '..' and symlinks that lead out of the folder: a
    dataset.toml from someone else must not pull other files of the machine into a run.
    """
    if "\0" in relative:
        raise DatasetError(f"{here}: file {relative!r} contains a NUL character")
    if Path(relative).is_absolute():
        raise DatasetError(f"{here}: file '{relative}' is an absolute path; name tables relative to the dataset folder {root}")
    path = (root / relative).resolve()
    if path == root or not path.is_relative_to(root):
        raise DatasetError(
            f"{here}: file '{relative}' leads outside the dataset folder {root} (to {path}); "
            "a dataset may only read files inside its folder"
        )
    return path
