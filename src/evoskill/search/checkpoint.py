"""Checkpoints: versioned JSON with a checksum, written atomically, the previous one kept.

A checkpoint file is ``{"format", "version", "sha256", "body"}``; ``sha256`` is the digest
of the body's canonical JSON, so truncation, garbage and hand edits are all detected. Loading
falls back to the previous checkpoint when the latest one is damaged, and says so.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from evoskill.atomic import write_atomic
from evoskill.errors import CheckpointError

FORMAT = "evoskill-checkpoint"
VERSION = 1


def encode(body: dict) -> str:
    return json.dumps(
        {"format": FORMAT, "version": VERSION, "sha256": _digest(body), "body": body},
        indent=1, sort_keys=True, allow_nan=False,
    ) + "\n"


def decode(data: bytes, path: Path) -> dict:
    """The body of a checkpoint file's bytes; CheckpointError naming ``path`` and the damage."""
    try:
        doc = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except ValueError as error:  # UnicodeDecodeError and JSONDecodeError alike
        raise CheckpointError(f"{path} is not valid JSON (truncated or garbage): {error}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an evoskill checkpoint")
    if doc.get("version") != VERSION:
        raise CheckpointError(
            f"{path} has checkpoint version {doc.get('version')!r}; this evoskill reads version {VERSION}"
        )
    body = doc.get("body")
    if not isinstance(body, dict) or doc.get("sha256") != _digest(body):
        raise CheckpointError(f"{path} fails its checksum: the file was damaged or edited")
    return body


def _no_constant(name: str):
    """NaN and Infinity are not JSON; checkpoints are written without them."""
    raise ValueError(f"{name} is not a JSON value")


def _digest(body) -> str:
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


class Checkpoints:
    """The latest and the previous checkpoint of one run folder."""

    def __init__(self, latest: Path, previous: Path):
        self.latest, self.previous = latest, previous
        self._last: str | None = None  # text of the last checkpoint saved or loaded

    def load(self) -> tuple[dict, str | None]:
        """(body, note): the latest valid checkpoint; the note says if it fell back to the previous one."""
        reasons = []
        for path in (self.latest, self.previous):
            try:
                data = path.read_bytes()
                body = decode(data, path)
            except FileNotFoundError:
                reasons.append(f"{path} is missing")
                continue
            except CheckpointError as error:
                reasons.append(str(error))
                continue
            self._last = data.decode("utf-8")
            note = None if path == self.latest else f"{reasons[0]}; fell back to the previous checkpoint {path.name}"
            return body, note
        raise CheckpointError("no usable checkpoint: " + "; ".join(reasons))

    def save(self, body: dict) -> None:
        """Keep the last good checkpoint as the previous one, then write the new one (both atomic)."""
        text = encode(body)
        if self._last is not None:
            write_atomic(self.previous, self._last)
        write_atomic(self.latest, text)
        self._last = text
