"""A small, fast search problem (four short recordings of the simulated Robonaut data), and
what a run folder decided."""

import csv
from dataclasses import replace
from pathlib import Path
from textwrap import dedent

from evoskill.data import Dataset, load_dataset, write_dataset
from evoskill.search.checkpoint import decode

GROUPS = ("AF", "SF", "SM", "T")


def small_robonaut() -> Dataset:
    """Locations 1-2, repetitions 1-2, groups AF/SF/SM/T, every third sample (~200 each)."""
    full = load_dataset("builtin:robonaut")
    groups = {g: full.groups[g] for g in GROUPS}
    columns = [c for g in GROUPS for c in groups[g]]
    recordings = [
        replace(
            r, columns=tuple(columns), values=r.channels(columns)[::3].copy(),
            time=None if r.time is None else r.time[::3], labels=None if r.labels is None else r.labels[::3],
            rate_hz=None if r.rate_hz is None else r.rate_hz / 3,
        )
        for r in full.recordings if r.location <= 2 and r.repetition <= 2
    ]
    preprocess = {**full.preprocess, "unit_vector": [g for g in full.preprocess["unit_vector"] if g in groups]}
    return Dataset("small-robonaut", groups, recordings, preprocess, full.metadata)


def write_small_robonaut(folder: Path) -> Path:
    return write_dataset(small_robonaut(), folder)


SMALL_SEARCH = """
name = "small"
dataset = "small-robonaut"
seed = 3
workers = 1

[search]
algorithm = "{algorithm}"
population = {population}
generations = {generations}

[genome]
states = [3, 4]
auto_states = false
topologies = ["ergodic", "left-right"]

[hmm]
max_iter = 15

[rca]
max_clusters = 10
max_samples = 500
"""


def write_search(folder: Path, algorithm: str = "ga", population: int = 6, generations: int = 4,
                 name: str = "small.toml") -> Path:
    """A search file beside a small-robonaut dataset folder (written once per folder)."""
    if not (folder / "small-robonaut").exists():
        write_small_robonaut(folder / "small-robonaut")
    path = folder / name
    path.write_text(dedent(SMALL_SEARCH.format(algorithm=algorithm, population=population, generations=generations)))
    return path


def read_csv(path: Path, drop=("seconds",)) -> list[dict]:
    with open(path, newline="") as file:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(file)]


def outcome(run: Path) -> tuple:
    """Everything a run decides, without the wall-clock times (nor the digest of evaluations.csv,
    which holds them); the log ends with the final sweep's record when the run has swept."""
    body = decode((run / "checkpoint.json").read_bytes(), run)
    rows = body["log"] + [body.get("sweep") or {}]
    log = [{k: v for k, v in row.items() if k not in ("seconds", "evaluations_before")} for row in rows]
    return read_csv(run / "generations.csv"), read_csv(run / "evaluations.csv"), body["best"], log, body["finished"]
