"""Aligning the streams of one recording to a common rate (thesis 3.2.3).

The Robonaut hand streams run at about three times the arm rate. Each stream is resampled with
a polyphase filter (``scipy.signal.resample_poly``, the thesis used MATLAB's ``resample``), then
all streams are cropped to the time span they share. Labels are not signals: they follow the
nearest source sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy.signal import resample_poly

from evoskill.data.tables import Table
from evoskill.errors import DatasetError


@dataclass(frozen=True)
class Aligned:
    columns: tuple[str, ...]
    values: np.ndarray
    rate_hz: float | None
    time: np.ndarray | None
    labels: np.ndarray | None


def stream_rate(table: Table, rate_hz: float | None) -> float | None:
    """The stated rate, else the one implied by the time column's median step, else None."""
    if rate_hz is not None:
        return rate_hz
    if table.time is not None and len(table.time) > 1:
        return float(1.0 / np.median(np.diff(table.time)))
    return None


def align_streams(
    tables: dict[str, Table],
    rates: dict[str, float | None],
    align_to: str | float | None,
    shown_as: dict[str, str],
) -> Aligned:
    """Merge the streams of one recording into one table at the target rate."""
    _check_disjoint_columns(tables, shown_as)
    _check_single_label_stream(tables, shown_as)
    if len(tables) == 1 and align_to is None:
        (name, table), = tables.items()
        return Aligned(table.columns, table.values, rates[name], table.time, table.labels)

    for name, rate in rates.items():
        if rate is None:
            raise DatasetError(
                f"{shown_as[name]}: stream '{name}' has no rate_hz and no time column; streams "
                "of different rates can only be aligned when each rate is known"
            )
    if isinstance(align_to, str):
        target = rates[align_to]
    elif align_to is None:
        target = max(rates.values())
    else:
        target = float(align_to)

    starts = {n: (t.time[0] if t.time is not None else 0.0) for n, t in tables.items()}
    ends = {n: starts[n] + len(t.values) / rates[n] for n, t in tables.items()}
    start, end = max(starts.values()), min(ends.values())
    n_out = int(np.floor((end - start) * target + 1e-9))
    if n_out < 1:
        raise DatasetError(
            f"{', '.join(shown_as.values())}: the streams share no common time span "
            f"(starts {starts}, ends {ends})"
        )
    columns, blocks, labels = [], [], None
    for name, table in tables.items():
        resampled = _resample(table.values, rates[name], target)
        offset = int(round((start - starts[name]) * target))
        block = resampled[offset : offset + n_out]
        if len(block) < n_out:  # the filter's output can be one sample short of the span
            block = np.concatenate([block, np.repeat(block[-1:], n_out - len(block), axis=0)])
        blocks.append(block)
        columns.extend(table.columns)
        if table.labels is not None:
            source = np.rint((start - starts[name] + np.arange(n_out) / target) * rates[name])
            labels = table.labels[np.clip(source.astype(np.int64), 0, len(table.labels) - 1)]
    time = start + np.arange(n_out) / target
    return Aligned(tuple(columns), np.hstack(blocks), target, time, labels)


def _resample(values: np.ndarray, rate: float, target: float) -> np.ndarray:
    ratio = Fraction(target / rate).limit_denominator(1000)
    if ratio == 1:
        return values
    # padtype="line" extrapolates the end trend, so the filter does not pull edges to zero.
    return resample_poly(values, ratio.numerator, ratio.denominator, axis=0, padtype="line")


def _check_disjoint_columns(tables: dict[str, Table], shown_as: dict[str, str]) -> None:
    owner: dict[str, str] = {}
    for name, table in tables.items():
        for column in table.columns:
            if column in owner:
                raise DatasetError(
                    f"column '{column}' is in {shown_as[owner[column]]} and in {shown_as[name]}; "
                    "the streams of one recording must have distinct column names"
                )
            owner[column] = name


def _check_single_label_stream(tables: dict[str, Table], shown_as: dict[str, str]) -> None:
    with_labels = [n for n, t in tables.items() if t.labels is not None]
    if len(with_labels) > 1:
        raise DatasetError(
            f"{' and '.join(shown_as[n] for n in with_labels)} both have a label column; "
            "only one stream of a recording may carry the reference labels"
        )
