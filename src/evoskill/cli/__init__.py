"""Command-line interface: argument parsing and printing only.

Each module of this package adds the subcommands of one part of evoskill. Exit codes
(docs/policy.md): 0 success, 1 a problem with the input or the machine (one line naming the
file), 2 a usage error (argparse), 70 an internal error (a bug in evoskill: traceback, then one
line asking for a report), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import traceback
import warnings

from evoskill import __version__
from evoskill.cli import automaton, data, search
from evoskill.cli.search import INTERRUPTED
from evoskill.errors import DatasetWarning, EvoskillError

USER_ERROR, INTERNAL_ERROR = 1, 70


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="evoskill",
        description="Evolve qualitative-state skill automata from demonstration recordings.",
    )
    parser.add_argument("--version", action="version", version=f"evoskill {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (data, search, automaton):
        module.add_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    prefix = f"evoskill {args.command}"
    with warnings.catch_warnings():
        _print_dataset_warnings(prefix, quiet=getattr(args, "quiet", False))
        try:
            return args.handler(args)
        except EvoskillError as error:
            print(f"{prefix}: error: {error}", file=sys.stderr)
            return USER_ERROR
        except OSError as error:  # the machine refused: permissions, a full disk, a folder for a file
            print(f"{prefix}: error: {_os_error(error)}", file=sys.stderr)
            return USER_ERROR
        except KeyboardInterrupt:  # before a command's own handling starts, e.g. while loading data
            print(f"{prefix}: interrupted", file=sys.stderr)
            return INTERRUPTED
        except Exception as error:
            traceback.print_exc()
            print(f"{prefix}: internal error, please report it with the traceback above "
                  f"({type(error).__name__}: {error})", file=sys.stderr)
            return INTERNAL_ERROR


def _print_dataset_warnings(prefix: str, quiet: bool) -> None:
    """DatasetWarning as one line ``evoskill CMD: warning: ...``, once per message; none if quiet."""
    if quiet:
        warnings.simplefilter("ignore", DatasetWarning)
        return
    warnings.simplefilter("always", DatasetWarning)
    shown = warnings.showwarning
    printed = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, DatasetWarning):
            return shown(message, category, filename, lineno, file, line)
        if str(message) not in printed:
            printed.add(str(message))
            print(f"{prefix}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def _os_error(error: OSError) -> str:
    names = " -> ".join(str(n) for n in (error.filename, error.filename2) if n is not None)
    reason = error.strerror or str(error)
    return f"{names}: {reason}" if names else reason
