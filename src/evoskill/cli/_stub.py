"""Placeholders for commands that are not built yet: they say so and exit with 2."""

from __future__ import annotations

import argparse
import sys


def add_stubs(commands, summaries: dict[str, str]) -> None:
    for name, summary in summaries.items():
        sub = commands.add_parser(name, help=f"{summary} (not built yet)")
        sub.add_argument("args", nargs="*", help=argparse.SUPPRESS)
        sub.set_defaults(handler=_not_built(name))


def _not_built(name: str):
    def handler(args: argparse.Namespace) -> int:
        print(f"evoskill {name}: not built yet in this version", file=sys.stderr)
        return 2

    return handler
