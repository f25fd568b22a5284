"""Reading one recording table (CSV or Parquet) into validated float arrays."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from evoskill.errors import DatasetError


@dataclass(frozen=True)
class Table:
    """The numeric channels of one table, with its optional time and label columns."""

    columns: tuple[str, ...]
    values: np.ndarray  # (n_samples, n_columns), float64
    time: np.ndarray | None
    labels: np.ndarray | None


def read_table(
    path: Path,
    *,
    time_column: str,
    label_column: str,
    nan_policy: str,
    shown_as: str,
) -> Table:
    """Read ``path``; errors name ``shown_as`` (the path as the user wrote it), column and row."""
    frame = _read_frame(path, shown_as)
    if frame.columns.duplicated().any():
        duplicate = frame.columns[frame.columns.duplicated()][0]
        raise DatasetError(f"{shown_as}: column '{duplicate}' appears twice in the header")
    if len(frame) == 0:
        raise DatasetError(f"{shown_as}: the recording is empty (a header but no data rows)")
    labels = None
    if label_column in frame.columns:
        labels = _labels(frame[label_column], shown_as, label_column)
        if labels.dtype.kind != "i":  # text labels cannot join the float conversion
            frame = frame.drop(columns=label_column)
    values = _numeric(frame, shown_as)
    columns = tuple(map(str, frame.columns))
    time = None
    if time_column in columns:
        time = values[:, columns.index(time_column)].copy()
    kept = [i for i, c in enumerate(columns) if c not in (label_column, time_column)]
    values, columns = values[:, kept], tuple(columns[i] for i in kept)
    if nan_policy == "interpolate":
        values = _interpolate_gaps(values, columns, shown_as)
        if time is not None:
            time = _interpolate_gaps(time[:, None], (time_column,), shown_as)[:, 0]
    else:
        _reject_non_finite(values, columns, shown_as)
        if time is not None:
            _reject_non_finite(time[:, None], (time_column,), shown_as)
    if time is not None:
        steps = np.diff(time)
        if np.any(steps <= 0):
            row = int(np.argmax(steps <= 0)) + 1
            raise DatasetError(
                f"{shown_as}: column '{time_column}', row {_row(row)}: time {float(time[row])!r} does "
                f"not increase (previous row has {float(time[row - 1])!r}); expected seconds, strictly "
                "increasing"
            )
    return Table(columns, np.ascontiguousarray(values), time, labels)


def _row(index: int) -> str:
    """Human row numbering: data row ``index + 1``, which is line ``index + 2`` of a CSV."""
    return f"{index + 1} (line {index + 2})"


def _read_frame(path: Path, shown_as: str) -> pd.DataFrame:
    if path.suffix.lower() == ".parquet":
        try:
            return pd.read_parquet(path)
        except ImportError:
            raise DatasetError(
                f"{shown_as}: reading Parquet needs pyarrow: pip install 'evoskill[parquet]'"
            ) from None
        except Exception as error:  # pyarrow raises several unrelated types for bad files
            raise DatasetError(f"{shown_as}: not a readable Parquet file: {error}") from None
    try:
        header = pd.read_csv(path, skipinitialspace=True, header=None, nrows=1, dtype=str).iloc[0]
        if header.duplicated().any():  # read_csv would rename the second 'qi' to 'qi.1' silently
            raise DatasetError(f"{shown_as}: column '{header[header.duplicated()].iloc[0]}' appears twice in the header")
        return pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise DatasetError(f"{shown_as}: the file is empty (no header, no data)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        raise DatasetError(f"{shown_as}: not a readable CSV file: {error}") from None


def _numeric(frame: pd.DataFrame, shown_as: str) -> np.ndarray:
    """All columns as one float array; the first non-numeric cell is reported with column and row."""
    for column, dtype in frame.dtypes.items():
        if pd.api.types.is_bool_dtype(dtype) or not pd.api.types.is_numeric_dtype(dtype):
            series = frame[column]
            converted = pd.to_numeric(series, errors="coerce")
            bad = converted.isna() & series.notna()
            if bad.any():
                row = int(np.argmax(bad.to_numpy()))
                raise DatasetError(
                    f"{shown_as}: column '{column}', row {_row(row)}: {series.iloc[row]!r} is "
                    "not a number"
                )
            frame[column] = converted
    return frame.to_numpy(dtype=np.float64)


def _reject_non_finite(values: np.ndarray, columns: tuple[str, ...], shown_as: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        what = "NaN (an empty or 'nan' cell)" if np.isnan(values[row, col]) else "infinite"
        raise DatasetError(
            f"{shown_as}: column '{columns[col]}', row {_row(row)}: {what}; expected a "
            "finite number (set nan_policy = \"interpolate\" in dataset.toml to fill gaps by "
            "linear interpolation in time)"
        )


def _interpolate_gaps(values: np.ndarray, columns: tuple[str, ...], shown_as: str) -> np.ndarray:
    """Linear interpolation in sample order; gaps at the edges take the nearest value."""
    finite = np.isfinite(values)
    if finite.all():
        return values
    empty = np.flatnonzero(~finite.any(axis=0))
    if len(empty):
        raise DatasetError(f"{shown_as}: column '{columns[empty[0]]}' has no finite value to interpolate from")
    frame = pd.DataFrame(np.where(finite, values, np.nan))
    return frame.interpolate(method="linear", limit_direction="both").to_numpy()


def _labels(series: pd.Series, shown_as: str, column: str) -> np.ndarray:
    if series.isna().any():
        row = int(np.argmax(series.isna().to_numpy()))
        raise DatasetError(f"{shown_as}: column '{column}', row {_row(row)}: empty label")
    if pd.api.types.is_integer_dtype(series):
        return series.to_numpy(dtype=np.int64)
    if pd.api.types.is_float_dtype(series):
        values = series.to_numpy()
        fractional = (values != np.round(values)) | (np.abs(values) > 2**53)  # 2**53: exact in a float
        if fractional.any():
            row = int(np.argmax(fractional))
            raise DatasetError(
                f"{shown_as}: column '{column}', row {_row(row)}: label {float(values[row])!r} is "
                "not an integer of at most 2**53; labels are integer or text segment ids"
            )
        return values.astype(np.int64)
    return series.astype(str).to_numpy(dtype=str)
