"""Command-line interface: argument parsing and printing only."""

from __future__ import annotations

import argparse
import sys

from evoskill import __version__
from evoskill.errors import EvoskillError

NOT_BUILT = {
    "run": "launch a search from a search file",
    "resume": "resume a search from its run folder",
    "status": "summarise a finished or running run",
    "export": "export the best automaton of a run",
    "landscape": "evaluate a grid of candidates exhaustively",
    "decode": "decode recordings into QS sequences with an automaton",
    "classify": "say which automaton explains each recording",
    "evaluate": "score an automaton against a dataset's reference labels",
    "report": "write an HTML report of a run",
}


def _simulate(args: argparse.Namespace) -> int:
    from evoskill.data.simulate import write_robonaut

    path = write_robonaut(args.out_dir, seed=args.seed, overwrite=args.force)
    print(f"wrote simulated Robonaut dataset to {path}")
    return 0


def _not_built(name: str):
    def handler(args: argparse.Namespace) -> int:
        print(f"evoskill {name}: not built yet in this version", file=sys.stderr)
        return 2

    return handler


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="evoskill",
        description="Evolve qualitative-state skill automata from demonstration recordings.",
    )
    parser.add_argument("--version", action="version", version=f"evoskill {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    simulate = commands.add_parser(
        "simulate", help="write the simulated Robonaut reach-and-grasp dataset to a folder"
    )
    simulate.add_argument("out_dir", metavar="OUT_DIR")
    simulate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    simulate.add_argument(
        "--force", action="store_true", help="replace OUT_DIR if it already holds a dataset"
    )
    simulate.set_defaults(handler=_simulate)

    for name, summary in NOT_BUILT.items():
        sub = commands.add_parser(name, help=f"{summary} (not built yet)")
        sub.add_argument("args", nargs="*", help=argparse.SUPPRESS)
        sub.set_defaults(handler=_not_built(name))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except EvoskillError as error:
        print(f"evoskill {args.command}: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
