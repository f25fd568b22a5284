"""What the hardening and fuzz tests share: the CLI run in process, and snapshots of folders."""

import contextlib
import io
import shutil
from dataclasses import dataclass
from pathlib import Path

from evoskill.cli import main


@dataclass
class Result:
    code: int
    out: str
    err: str

    @property
    def error_line(self) -> str:
        """The error message; asserts it is one line (no traceback, no warning before it)."""
        lines = self.err.strip().splitlines()
        assert len(lines) == 1, self.err
        return lines[0]


def cli(*argv) -> Result:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exit:  # argparse usage errors
            code = exit.code
    return Result(code, out.getvalue(), err.getvalue())


def snapshot(*roots: Path) -> dict:
    """Every file (bytes) and folder under ``roots``; symlinks as their targets."""
    state = {}
    for root in map(Path, roots):
        for path in [root, *sorted(root.rglob("*"))] if root.is_dir() else [root]:
            if path.is_symlink():
                state[path] = ("link", str(path.readlink()))
            elif path.is_dir():
                state[path] = "folder"
            elif path.exists():
                state[path] = path.read_bytes()
    return state


def copy_run(run: Path, to: Path) -> Path:
    shutil.copytree(run, to, ignore=shutil.ignore_patterns("run.lock"))
    return to
