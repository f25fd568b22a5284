"""Reading the project's TOML files (dataset.toml, search files) with errors that help."""

from __future__ import annotations

import tomllib
from pathlib import Path

from evoskill.suggest import did_you_mean


def read_toml(path: Path, error: type[Exception], missing: str) -> dict:
    """Parse ``path``; a missing file (with a "did you mean" among its sibling .toml files) or
    invalid TOML raises ``error`` naming the file. ``missing`` ends the not-found message."""
    if not path.is_file():
        hint = did_you_mean(path.name, [p.name for p in path.parent.glob("*.toml")]) if path.parent.is_dir() else ""
        raise error(f"{path} not found{hint}: {missing}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{path}: not valid TOML: {problem}") from None
    except UnicodeDecodeError as problem:
        raise error(f"{path}: not UTF-8 text: {problem}") from None
