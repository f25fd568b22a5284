"""The run folder (``results/<run>/``): its files, how they are written, and a reader for them.

Layout (docs/runs.md documents it for users and the report):

    search.toml            frozen copy of the search file, byte for byte
    run.json               what the command line added: resolved dataset and groups, overrides,
                           the dataset's fingerprint
    checkpoint.json        the latest checkpoint (evoskill.search.checkpoint)
    checkpoint.prev.json   the one before it
    evaluations.csv        every evaluation, appended once per generation
    generations.csv        one row per finished generation
    pareto.csv             nsga2 only: the non-dominated evaluations so far
    best/automaton.json    written by export (and at the end of a run)
    best/automaton.dot
    run.lock               held (flock) while a process runs the search
"""

from __future__ import annotations

import csv
import fcntl
import hashlib
import io
import json
import os
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from evoskill.atomic import write_atomic
from evoskill.data import Dataset, load_dataset
from evoskill.errors import DatasetError, RunFolderError, SearchFileError
from evoskill.candidate import Candidate, from_row
from evoskill.fitness import DEFAULT_WEIGHTS, Score
from evoskill.search.checkpoint import Checkpoints
from evoskill.search.config import SearchSpec, parse_search, with_overrides
from evoskill.search.fidelity import FULL, PRUNED, Evaluation
from evoskill.search.landscape import CANDIDATE_COLUMNS, RESULT_COLUMNS, table_rows

RUN_FORMAT = "evoskill-run"
RUN_VERSION = 1
RUN_KEYS = {"name": str, "dataset": str, "groups": list, "overrides": dict, "search_sha256": str}
METRICS = tuple(DEFAULT_WEIGHTS)
FIDELITY_COLUMNS = ("fidelity", "cheap_fitness")  # full | pruned; the cheap evaluation's fitness, if any
EVALUATION_COLUMNS = ("generation", *CANDIDATE_COLUMNS, *METRICS, *RESULT_COLUMNS, *FIDELITY_COLUMNS)
GENERATION_COLUMNS = (
    "generation", "evaluations", "cache_hits", "best_fitness", "mean_fitness", "diversity", "seconds", "best_key",
)


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def dataset_fingerprint(dataset: Dataset) -> str:
    """SHA-256 of everything a run computes from: the groups, the preprocessing defaults and every
    recording's name, position, columns, rate and arrays (not the dataset's name or metadata)."""
    digest = hashlib.sha256(json.dumps([dataset.groups, dataset.preprocess], sort_keys=True).encode())
    for r in dataset.recordings:
        digest.update(json.dumps([r.name, r.location, r.repetition, r.columns, r.rate_hz]).encode())
        for array in (r.values, r.time, r.labels):
            array = None if array is None else np.ascontiguousarray(array)
            digest.update(b"none" if array is None else f"{array.dtype.str}{array.shape}".encode() + array.tobytes())
    return digest.hexdigest()


class RunFolder:
    """One run folder. Reading needs no dataset; the engines also write through it."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.search_file = self.path / "search.toml"
        self.run_file = self.path / "run.json"
        self.evaluations_file = self.path / "evaluations.csv"
        self.generations_file = self.path / "generations.csv"
        self.pareto_file = self.path / "pareto.csv"
        self.best_dir = self.path / "best"
        self.checkpoints = Checkpoints(self.path / "checkpoint.json", self.path / "checkpoint.prev.json")

    # -- creating -------------------------------------------------------------------------
    @classmethod
    def create(cls, path: str | os.PathLike, search_file: Path, info: dict) -> RunFolder:
        """A new run folder with the frozen search file, run.json and the evaluations header.

        An existing folder is refused: it may hold hours of work.
        """
        folder = cls(path)
        if folder.path.exists() or folder.path.is_symlink():
            if not folder.run_file.is_file():
                raise RunFolderError(f"{folder.path} already exists and is not a run folder; choose another --out")
            if folder.search_file.exists() and folder.search_file.read_bytes() != search_file.read_bytes():
                raise RunFolderError(
                    f"{folder.path} holds a run of another search file; choose another --out"
                )
            raise RunFolderError(
                f"{folder.path} already holds this run; continue it with `evoskill resume {folder.path}` "
                "or choose another --out"
            )
        folder.path.mkdir(parents=True)
        write_atomic(folder.search_file, search_file.read_bytes())
        info = {"format": RUN_FORMAT, "version": RUN_VERSION, **info, "search_sha256": sha256_file(folder.search_file)}
        write_atomic(folder.run_file, json.dumps(info, indent=1, sort_keys=True) + "\n")
        write_atomic(folder.evaluations_file, _csv_text([EVALUATION_COLUMNS]))
        return folder

    # -- reading --------------------------------------------------------------------------
    def info(self) -> dict:
        """run.json, checked against the frozen search file."""
        if not self.path.is_dir():
            raise RunFolderError(f"run folder {self.path} does not exist" if not self.path.exists()
                                 else f"{self.path} is a file, not a run folder")
        if not self.run_file.exists():
            raise RunFolderError(f"{self.path} is not a run folder (no run.json)")
        try:
            info = json.loads(self.run_file.read_text())
        except ValueError as error:
            raise RunFolderError(f"{self.run_file} is not valid JSON: {error}") from None
        if not isinstance(info, dict) or info.get("format") != RUN_FORMAT or info.get("version") != RUN_VERSION:
            raise RunFolderError(f"{self.run_file} is not a version {RUN_VERSION} evoskill run description")
        for key, kind in RUN_KEYS.items():
            if not isinstance(info.get(key), kind):
                raise RunFolderError(f"{self.run_file}: '{key}' must be a {kind.__name__}, got {info.get(key)!r}")
        if not all(isinstance(g, str) for g in info["groups"]):
            raise RunFolderError(f"{self.run_file}: 'groups' must list group names, got {info['groups']!r}")
        if not self.search_file.exists() or sha256_file(self.search_file) != info["search_sha256"]:
            raise RunFolderError(f"{self.search_file} is missing or was changed since the run started")
        return info

    def spec(self) -> SearchSpec:
        """The frozen search file with the run's dataset, groups and command-line overrides."""
        info = self.info()
        spec = parse_search(self.search_file)
        spec = replace(
            spec, name=info["name"], dataset=info["dataset"],
            genome=replace(spec.genome, groups=tuple(info["groups"])),
        )
        try:
            return with_overrides(spec, **info["overrides"])
        except (SearchFileError, TypeError) as error:  # a bad value, or a key that is no override
            raise RunFolderError(f"{self.run_file}: overrides: {error}") from None

    def update_overrides(self, changes: dict) -> None:
        """Replace command-line overrides in run.json (new limits given to ``resume``)."""
        info = self.info()
        info["overrides"] = {**info["overrides"], **changes}
        with_overrides(self.spec(), **changes)  # validated before anything is written
        write_atomic(self.run_file, json.dumps(info, indent=1, sort_keys=True) + "\n")

    def dataset(self, source: str | os.PathLike | None = None) -> Dataset:
        """The run's dataset (or ``source``), checked against the fingerprint taken when the run
        was created. Run folders made before fingerprints were recorded are not checked."""
        info = self.info()
        source = info["dataset"] if source is None else source
        try:
            dataset = load_dataset(source)
        except DatasetError as error:
            raise DatasetError(f"dataset of run {self.run_file}: {error}") from None
        missing = [g for g in info["groups"] if g not in dataset.groups]
        if missing:
            raise RunFolderError(f"{self.run_file}: group '{missing[0]}' is not in dataset {source}")
        recorded = info.get("dataset_sha256")
        if recorded is not None and dataset_fingerprint(dataset) != recorded:
            raise RunFolderError(
                f"dataset {source} is not the dataset of run {self.path}: its recordings differ from the ones the "
                "run was made on (a different or edited dataset)"
            )
        return dataset

    def records(self) -> list[Path]:
        """The files that record the run (never an output of another command)."""
        return [self.search_file, self.run_file, self.checkpoints.latest, self.checkpoints.previous,
                self.evaluations_file, self.generations_file, self.pareto_file, self.path / "run.lock"]

    def checkpoint(self) -> tuple[dict, str | None]:
        """(body, note) of the latest usable checkpoint; checked against the frozen search file."""
        info = self.info()
        body, note = self.checkpoints.load()
        if body.get("search_sha256") != info["search_sha256"]:
            raise RunFolderError(f"the checkpoint in {self.path} belongs to a run of another search file")
        return body, note

    def evaluations(self) -> pd.DataFrame:
        """The evaluations the latest checkpoint recorded, checked against its checksum."""
        body, _ = self.checkpoint()
        return _read_frame(io.StringIO(self._checked(body["evaluations"])))

    def generations(self) -> pd.DataFrame:
        return _read_frame(self.generations_file, GENERATION_COLUMNS)

    def pareto(self) -> pd.DataFrame:
        """The Pareto front of an nsga2 run (no rows for the other algorithms)."""
        return _read_frame(self.pareto_file, EVALUATION_COLUMNS)

    def best_score(self) -> Score | None:
        """The best evaluation of the run so far (None before any candidate was scored)."""
        body, _ = self.checkpoint()
        if body["best"] is None:
            return None
        for generation, evaluation in self.read_evaluations(body["evaluations"]):
            if evaluation.full and evaluation.score.candidate.key() == body["best"]["key"]:
                return evaluation.score
        raise RunFolderError(f"{self.evaluations_file} lacks the best candidate {body['best']['key']}")

    def best(self) -> Candidate | None:
        score = self.best_score()
        return None if score is None else score.candidate

    def read_evaluations(self, extent: dict) -> list[tuple[int, Evaluation]]:
        """(generation, Evaluation) of the part of evaluations.csv a checkpoint recorded (``extent``)."""
        text = self._checked(extent)
        return [(int(row["generation"]), evaluation_from_row(row)) for row in csv.DictReader(io.StringIO(text))]

    def check(self) -> None:
        """Everything a resume reads: run.json, the search file, a checkpoint and evaluations.csv."""
        self.spec()
        self._checked(self.checkpoint()[0]["evaluations"])

    def _checked(self, extent: dict) -> str:
        """The first ``extent["bytes"]`` of evaluations.csv, if they match ``extent["sha256"]``."""
        try:
            with open(self.evaluations_file, "rb") as file:
                data = file.read(extent["bytes"])
        except FileNotFoundError:
            raise RunFolderError(f"{self.evaluations_file} is missing") from None
        if len(data) < extent["bytes"] or hashlib.sha256(data).hexdigest() != extent["sha256"]:
            raise RunFolderError(f"{self.evaluations_file} does not match the checkpoint (damaged or edited)")
        return data.decode("utf-8")

    @contextmanager
    def lock(self):
        """Hold run.lock for the duration; a second process on the same run is refused."""
        self.info()  # no run.lock in a folder that is no run
        with open(self.path / "run.lock", "a") as file:
            try:
                fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RunFolderError(f"{self.path} is being run by another process") from None
            yield

    def is_running(self) -> bool:
        lock = self.path / "run.lock"
        if not lock.exists():
            return False
        with open(lock) as file:
            try:
                fcntl.flock(file, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            return False

    # -- writing --------------------------------------------------------------------------
    def append_evaluations(self, generation: int, evaluations: list[Evaluation]) -> dict:
        """Append one generation's evaluations (fsynced); the file's extent for the checkpoint.

        The rows follow the file's own header: a run folder started before a gene (or the
        fidelity columns) existed has no column for it (its search file cannot vary that gene,
        nor prune, so every row is at the default).
        """
        with open(self.evaluations_file, encoding="utf-8") as file:
            columns = next(csv.reader(file))
        cells = _cells([(generation, e) for e in evaluations])
        with open(self.evaluations_file, "ab") as file:
            file.write(_csv_text([row[c] for c in columns] for row in cells).encode("utf-8"))
            file.flush()
            os.fsync(file.fileno())
        data = self.evaluations_file.read_bytes()
        return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}

    def truncate_evaluations(self, extent: dict) -> None:
        """Drop rows appended after the checkpoint that recorded ``extent``; check the rest."""
        self._checked(extent)
        with open(self.evaluations_file, "r+b") as file:
            file.truncate(extent["bytes"])
            os.fsync(file.fileno())

    def write_generations(self, log: list[dict]) -> None:
        write_atomic(self.generations_file, _csv_text([GENERATION_COLUMNS, *([row[c] for c in GENERATION_COLUMNS] for row in log)]))

    def write_pareto(self, front: list[tuple[int, Evaluation]]) -> None:
        rows = ([row[c] for c in EVALUATION_COLUMNS] for row in _cells(front))
        write_atomic(self.pareto_file, _csv_text([EVALUATION_COLUMNS, *rows]))


def _cells(evaluations: list[tuple[int, Evaluation]]) -> list[dict[str, str]]:
    """The cells of evaluations.csv rows by column; a pruned row's fitness is empty."""
    header, rows = table_rows([e.score for _, e in evaluations], METRICS)
    cells = []
    for (generation, evaluation), row in zip(evaluations, rows):
        cell = dict(zip(["generation", *header], [str(generation), *row]))
        cell["fidelity"] = evaluation.fidelity
        cell["cheap_fitness"] = "" if evaluation.cheap_fitness is None else repr(evaluation.cheap_fitness)
        if not evaluation.full:
            cell["fitness"] = ""
        cells.append(cell)
    return cells


def evaluation_from_row(row: dict) -> Evaluation:
    """The Evaluation of an evaluations.csv row; a row without a fidelity (an older run) is full."""
    fidelity = row.get("fidelity") or FULL
    cheap = row.get("cheap_fitness") or None
    if fidelity == PRUNED:
        row = {**row, "fitness": "0.0"}
    return Evaluation(score_from_row(row), fidelity, None if cheap is None else float(cheap))


def score_from_row(row: dict) -> Score:
    """The Score of an evaluations.csv row (floats are written exactly, so they read back exactly)."""
    return Score(
        from_row(row),
        float(row["fitness"]),
        {m: float(row[m]) for m in METRICS if row.get(m, "") != ""},  # older runs lack newer metrics
        int(row["fitted_states"]) if row["fitted_states"] else None,
        int(row["rca_clusters"]) if row["rca_clusters"] else None,
        float(row["seconds"]),
        row["failure"] or None,
    )


def _csv_text(rows) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return buffer.getvalue()


def _read_frame(path: Path | io.StringIO, columns=()) -> pd.DataFrame:
    if isinstance(path, Path) and not path.exists():
        return pd.DataFrame(columns=list(columns))
    numeric = ("fitness", *METRICS, "fitted_states", "rca_clusters", "cheap_fitness")
    return pd.read_csv(path, dtype={"states": str, "failure": str, "best_key": str},
                       keep_default_na=False, na_values={c: [""] for c in numeric})
