"""Small dataset folders written on the fly for the loader's tests."""

from pathlib import Path
from textwrap import dedent

import numpy as np

from evoskill.data import Dataset

BASE_TOML = """
name = "tiny"
rate_hz = 50.0

[groups]
force = ["fx", "fy", "fz"]
pos = ["x", "y"]

[preprocess]
unit_vector = ["force"]

[[recordings]]
file = "rec1.csv"
location = 1
repetition = 1

[[recordings]]
file = "rec2.csv"
location = 1
repetition = 2
"""


def csv_text(n: int = 20, seed: int = 0, columns=("time", "fx", "fy", "fz", "x", "y", "label")) -> str:
    rng = np.random.default_rng(seed)
    rows = [",".join(columns)]
    for i in range(n):
        values = []
        for c in columns:
            if c == "time":
                values.append(f"{i / 50:.4f}")
            elif c == "label":
                values.append(str(1 + (3 * i) // n))
            else:
                values.append(f"{rng.normal():.6f}")
        rows.append(",".join(values))
    return "\n".join(rows) + "\n"


def make_folder(root: Path, toml: str = BASE_TOML, files: dict[str, str] | None = None) -> Path:
    """Write dataset.toml and the given files; by default rec1.csv and rec2.csv."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "dataset.toml").write_text(dedent(toml))
    if files is None:
        files = {"rec1.csv": csv_text(seed=1), "rec2.csv": csv_text(seed=2)}
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def edit_cell(text: str, row: int, column: str, value: str) -> str:
    """Replace the cell at data row ``row`` (0-based) of ``column``."""
    lines = text.splitlines()
    header = lines[0].split(",")
    cells = lines[row + 1].split(",")
    cells[header.index(column)] = value
    lines[row + 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


def assert_same_dataset(a: Dataset, b: Dataset) -> None:
    assert a.name == b.name and a.groups == b.groups and a.metadata == b.metadata
    assert a.preprocess == b.preprocess
    assert len(a.recordings) == len(b.recordings)
    for ra, rb in zip(a.recordings, b.recordings):
        assert (ra.name, ra.location, ra.repetition, ra.columns) == (rb.name, rb.location, rb.repetition, rb.columns)
        assert ra.rate_hz == rb.rate_hz
        assert ra.values.dtype == rb.values.dtype == np.float64
        assert np.array_equal(ra.values, rb.values)
        for x, y in ((ra.time, rb.time), (ra.labels, rb.labels)):
            assert (x is None) == (y is None)
            if x is not None:
                assert np.array_equal(x, y)


def ramp_walks(n=8, seed=1):
    """``n`` 2-column recordings that rest at (0, 0), move to (6, 3) over 8 samples and rest
    there: a 3-state fit spends a state on the ramps, in which the recordings never dwell."""
    rng = np.random.default_rng(seed)
    walks = []
    for _ in range(n):
        ramp = np.linspace(0.0, 6.0, 10)[1:-1]
        walk = np.concatenate([np.zeros(rng.integers(60, 80)), ramp, np.full(rng.integers(60, 80), 6.0)])
        walks.append(np.column_stack([walk, 0.5 * walk]) + 0.3 * rng.standard_normal((walk.size, 2)))
    return walks
