"""'Did you mean' hints for misspelt keys, names and paths."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest choice, or ``""`` if none is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def check_keys(
    table: dict, allowed: Iterable[str], where: str, error: type[Exception]
) -> None:
    """Raise ``error`` naming the first key of ``table`` that is not in ``allowed``."""
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            raise error(
                f"{where}: unknown key '{key}'{did_you_mean(key, allowed)} "
                f"(allowed keys: {', '.join(allowed)})"
            )
