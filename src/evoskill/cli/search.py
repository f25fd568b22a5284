"""Commands of the search run, resume, status, export (to come)."""

from __future__ import annotations

from evoskill.cli._stub import add_stubs

COMMANDS = {
    "run": "launch a search from a search file",
    "resume": "resume a search from its run folder",
    "status": "summarise a finished or running run",
    "export": "export the best automaton of a run",
}


def add_commands(commands) -> None:
    add_stubs(commands, COMMANDS)
