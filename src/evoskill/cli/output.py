"""What every command shares: its help page, the --json option and JSON printing."""

from __future__ import annotations

import argparse
import json
import textwrap

DESCRIPTION_WIDTH = 78


def add_command(commands, name: str, summary: str, description: str, examples: str) -> argparse.ArgumentParser:
    """A subcommand whose help page has a description and an example epilog."""
    return commands.add_parser(
        name, help=summary, description=textwrap.fill(description, DESCRIPTION_WIDTH),
        epilog="example:\n" + "\n".join(f"  {line}" for line in examples.strip().splitlines()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def add_json(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--json", action="store_true",
                        help=f"print {what} as JSON on stdout (fields: docs/json.md)")


def print_json(document: dict) -> None:
    print(json.dumps(document, indent=1))


def score_document(score) -> dict:
    """A scored candidate (fitness.Score) as JSON: what a row of the landscape table holds."""
    from evoskill.candidate import GENES

    c = score.candidate
    return {"key": c.key(), "groups": list(c.groups), **{g.column: getattr(c, g.name) for g in GENES},
            "fitness": score.fitness, "fitted_states": score.n_states, "rca_clusters": score.n_clusters,
            "metrics": score.metrics, "failure": score.failure}
