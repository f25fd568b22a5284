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
        labels = _labels(frame.pop(label_column), shown_as, label_column)
    numeric = _numeric(frame, shown_as)
    if nan_policy == "interpolate":
        numeric = _interpolate_gaps(numeric, shown_as)
    else:
        _reject_non_finite(numeric, shown_as)
    time = None
    if time_column in numeric.columns:
        time = numeric.pop(time_column).to_numpy(dtype=np.float64)
        steps = np.diff(time)
        if np.any(steps <= 0):
            row = int(np.argmax(steps <= 0)) + 1
            raise DatasetError(
                f"{shown_as}: column '{time_column}', row {_row(row)}: time {time[row]!r} does "
                f"not increase (previous row has {time[row - 1]!r}); expected seconds, strictly "
                "increasing"
            )
    values = np.ascontiguousarray(numeric.to_numpy(dtype=np.float64))
    return Table(tuple(map(str, numeric.columns)), values, time, labels)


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
        return pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise DatasetError(f"{shown_as}: the file is empty (no header, no data)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        raise DatasetError(f"{shown_as}: not a readable CSV file: {error}") from None


def _numeric(frame: pd.DataFrame, shown_as: str) -> pd.DataFrame:
    """Every column as float; the first non-numeric cell is reported with column and row."""
    for column in frame.columns:
        series = frame[column]
        if pd.api.types.is_bool_dtype(series) or not pd.api.types.is_numeric_dtype(series):
            converted = pd.to_numeric(series, errors="coerce")
            bad = converted.isna() & series.notna()
            if bad.any():
                row = int(np.argmax(bad.to_numpy()))
                raise DatasetError(
                    f"{shown_as}: column '{column}', row {_row(row)}: {series.iloc[row]!r} is "
                    "not a number"
                )
            frame[column] = converted
    return frame.astype(np.float64)


def _reject_non_finite(frame: pd.DataFrame, shown_as: str) -> None:
    values = frame.to_numpy()
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        what = "NaN (an empty or 'nan' cell)" if np.isnan(values[row, col]) else "infinite"
        raise DatasetError(
            f"{shown_as}: column '{frame.columns[col]}', row {_row(row)}: {what}; expected a "
            "finite number (set nan_policy = \"interpolate\" in dataset.toml to fill gaps by "
            "linear interpolation in time)"
        )


def _interpolate_gaps(frame: pd.DataFrame, shown_as: str) -> pd.DataFrame:
    """Linear interpolation in sample order; gaps at the edges take the nearest value."""
    frame = frame.mask(~np.isfinite(frame.to_numpy()))
    empty = frame.columns[frame.isna().all().to_numpy()]
    if len(empty):
        raise DatasetError(
            f"{shown_as}: column '{empty[0]}' has no finite value to interpolate from"
        )
    return frame.interpolate(method="linear", limit_direction="both")


def _labels(series: pd.Series, shown_as: str, column: str) -> np.ndarray:
    if series.isna().any():
        row = int(np.argmax(series.isna().to_numpy()))
        raise DatasetError(f"{shown_as}: column '{column}', row {_row(row)}: empty label")
    if pd.api.types.is_integer_dtype(series):
        return series.to_numpy(dtype=np.int64)
    if pd.api.types.is_float_dtype(series):
        values = series.to_numpy()
        fractional = values != np.round(values)
        if fractional.any():
            row = int(np.argmax(fractional))
            raise DatasetError(
                f"{shown_as}: column '{column}', row {_row(row)}: label {values[row]!r} is "
                "not an integer; labels are integer or text segment ids"
            )
        return values.astype(np.int64)
    return series.astype(str).to_numpy(dtype=str)
