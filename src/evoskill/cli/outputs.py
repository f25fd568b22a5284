"""What a command may write, checked before it does any work (docs/policy.md).

Every output file goes through :func:`check_output`: an existing file is replaced only with
``--force``, a file the command reads is never replaced, and a folder given with ``-o``/``--out``
must exist. Argument types shared by the commands are here too.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable
from pathlib import Path

from evoskill.errors import EvoskillError


def check_output(path: str | os.PathLike, *, force: bool, inputs: Iterable[os.PathLike] = (),
                 default: bool = False) -> Path:
    """``path``, if the command may write it; EvoskillError naming it otherwise.

    ``default``: the path is the command's default, whose missing parent folders are created.
    """
    path = Path(path)
    target = path.resolve()
    if any(target == Path(source).resolve() for source in inputs):
        raise EvoskillError(f"{path} is an input of this command; it is never overwritten: write the output elsewhere")
    if path.is_dir():
        raise EvoskillError(f"{path} is a folder; give the name of the file to write")
    if path.exists() and not force:
        raise EvoskillError(f"{path} already exists; pass --force to replace it")
    parent = path.parent
    while default and not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.exists():
        raise EvoskillError(f"{path}: folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise EvoskillError(f"{path}: {parent} is a file, not a folder")
    return path


def dataset_inputs(source: str | os.PathLike) -> list[Path]:
    """The files a dataset source is read from (none for the simulated builtin:robonaut)."""
    from evoskill.data.builtin import PREFIX, SHIPPED, shipped_path
    from evoskill.data.folder import folder_files

    name = str(source).removeprefix(PREFIX)
    if str(source).startswith(PREFIX):
        return folder_files(shipped_path(name)) if name in SHIPPED else []
    return folder_files(source)


def count(minimum: int):
    """An argparse type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse
