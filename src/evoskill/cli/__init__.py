"""Command-line interface: argument parsing and printing only.

Each module of this package adds the subcommands of one part of evoskill.
"""

from __future__ import annotations

import argparse
import sys

from evoskill import __version__
from evoskill.cli import automaton, data, search
from evoskill.errors import EvoskillError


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
    try:
        return args.handler(args)
    except EvoskillError as error:
        print(f"evoskill {args.command}: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before a command's own handling starts, e.g. while loading data
        print(f"evoskill {args.command}: interrupted", file=sys.stderr)
        return 130

