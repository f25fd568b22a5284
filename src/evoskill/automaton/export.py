"""The best automaton of a run folder, written as JSON or DOT."""

from __future__ import annotations

from pathlib import Path

from evoskill.atomic import write_atomic
from evoskill.automaton.model import Automaton, build
from evoskill.search.store import RunFolder, RunFolderError

FORMATS = ("json", "dot")


def provenance(folder: RunFolder) -> dict:
    """Where the automaton comes from; evoskill.automaton.build adds the library versions."""
    info = folder.info()
    return {
        "search_sha256": info["search_sha256"],
        "seed": folder.spec().seed,
        "run": folder.path.resolve().name,
    }


def default_path(folder: RunFolder, fmt: str) -> Path:
    return folder.best_dir / f"automaton.{fmt}"


def export_best(folder: RunFolder, outputs: dict[str, Path]) -> Automaton:
    """Build the best candidate's automaton once, write it to ``outputs`` (format -> path) and
    return it."""
    candidate = folder.best()
    if candidate is None:
        raise RunFolderError(f"{folder.path} has no scored candidate yet: nothing to export")
    automaton = build(candidate, folder.dataset(), folder.spec().settings(), provenance(folder))
    for fmt, path in outputs.items():
        if fmt == "json":
            automaton.save(path)
        else:
            write_atomic(path, automaton.to_dot())
    return automaton
