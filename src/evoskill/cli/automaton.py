"""Commands of the automaton decode, classify, evaluate, report (to come)."""

from __future__ import annotations

from evoskill.cli._stub import add_stubs

COMMANDS = {
    "decode": "decode recordings into QS sequences with an automaton",
    "classify": "say which automaton explains each recording",
    "evaluate": "score an automaton against a dataset's reference labels",
    "report": "write an HTML report of a run",
}


def add_commands(commands) -> None:
    add_stubs(commands, COMMANDS)
