"""`evoskill simulate` and `evoskill landscape`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evoskill.cli.output import add_command, add_json, print_json, score_document
from evoskill.cli.outputs import check_output, count, dataset_inputs


def add_commands(commands) -> None:
    simulate = add_command(
        commands, "simulate",
        "write a simulated dataset to a folder: Robonaut reach-and-grasp (scalable) or a suite task",
        "Write the simulated Robonaut reach-and-grasp data (9 locations x 5 repetitions, 110 channels, "
        "reference labels) as a dataset folder, for any seed; builtin:robonaut is the seed-0 dataset. "
        "The scaling options make it larger or smaller (--preset surgical: 38 recordings, 76 channels in "
        "16 groups). With --task NAME, write a task of the simulated suite instead, with its truth in "
        "truth.json beside dataset.toml.",
        "evoskill simulate /tmp/robonaut --seed 3\n"
        "evoskill simulate /tmp/surgical --preset surgical\n"
        "evoskill simulate /tmp/chain --task chain-k3-easy",
    )
    simulate.add_argument("out_dir", metavar="OUT_DIR", help="new folder, created with its parent folders")
    simulate.add_argument("--seed", type=int, help="random seed (default 0; a suite task's own seed)")
    simulate.add_argument(
        "--force", action="store_true", help="replace OUT_DIR if it holds a dataset (never any other folder or file)"
    )
    task = simulate.add_argument_group("a suite task (truth.json is written beside dataset.toml)")
    task.add_argument("--task", metavar="NAME", help="a task of the suite file")
    task.add_argument("--suite", metavar="TOML", default="benchmarks/suite.toml",
                      help="suite file (default benchmarks/suite.toml)")
    scale = simulate.add_argument_group("scaling the Robonaut data")
    scale.add_argument("--recordings", type=int, metavar="N", help="recordings, 5 per location (default 45)")
    scale.add_argument("--duration-scale", type=float, metavar="S", help="segment durations x S (default 1)")
    scale.add_argument("--channels-scale", type=float, metavar="C", help="channels per group x C (default 1)")
    scale.add_argument("--groups", type=int, metavar="G", help="sensor groups; beyond 8, copies (default 8)")
    scale.add_argument("--preset", choices=["surgical"],
                       help="surgical: 38 recordings, about 40k samples at 10 Hz, 76 channels in 16 groups")
    simulate.set_defaults(handler=_simulate)

    land = add_command(
        commands, "landscape", "evaluate a grid of candidates exhaustively (or a seeded sample)",
        "Evaluate every candidate of the search file's genome space (group subsets x state counts x "
        "topologies x drop settings), or a seeded random sample of it, write the table as CSV and print "
        "the best entries. Progress goes to stderr: a live bar on a terminal, a line every 10 s elsewhere.",
        "evoskill landscape searches/robonaut-demo.toml --sample 40 --workers 2",
    )
    land.add_argument("search_file", metavar="SEARCH_FILE", help="search file (TOML)")
    land.add_argument("--dataset", metavar="PATH", help="dataset folder or builtin:NAME (overrides the file)")
    land.add_argument("--out", metavar="CSV", help="output table (default results/<search name>/landscape.csv)")
    land.add_argument("--workers", type=int, metavar="N", help="parallel worker processes")
    land.add_argument("--sample", type=int, metavar="N", help="evaluate a seeded random sample of N candidates")
    land.add_argument("--top", type=count(0), default=10, metavar="N", help="entries to print (default 10)")
    land.add_argument("--seed", type=int, metavar="N", help="run seed (evaluations and sampling)")
    land.add_argument("--states", type=int, nargs=2, metavar=("MIN", "MAX"), help="state range of the grid")
    land.add_argument("--force", action="store_true", help="replace an existing output table")
    land.add_argument("--quiet", action="store_true", help="no progress display")
    add_json(land, "the summary and the top entries")
    land.set_defaults(handler=_landscape)


_SCALE_OPTIONS = {"recordings": "recordings", "duration_scale": "duration", "channels_scale": "channels",
                  "groups": "groups"}


def _simulate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from evoskill.data.simulate import SURGICAL, Scale, write_robonaut
    from evoskill.data.tasks import suite_task, write_task
    from evoskill.errors import EvoskillError

    given = {field: getattr(args, option) for option, field in _SCALE_OPTIONS.items() if getattr(args, option) is not None}
    if args.task is not None:
        if given or args.preset:
            raise EvoskillError("--task cannot be combined with the Robonaut scaling options")
        spec, seed = suite_task(args.suite, args.task)
        seed = seed if args.seed is None else args.seed
        path = write_task(args.out_dir, spec, seed, overwrite=args.force)
        print(f"wrote simulated task '{spec.name}' (seed {seed}) to {path}, truth in {path / 'truth.json'}")
        return 0
    scale = replace(SURGICAL if args.preset == "surgical" else Scale(), **given).check()
    path = write_robonaut(args.out_dir, seed=args.seed or 0, overwrite=args.force, scale=scale)
    print(f"wrote simulated Robonaut dataset to {path}")
    return 0


def _landscape(args: argparse.Namespace) -> int:
    from evoskill.search import landscape
    from evoskill.search import load_search, with_overrides
    from evoskill.search.progress import Progress

    spec, dataset = load_search(args.search_file, args.dataset)
    spec = with_overrides(
        spec, seed=args.seed, workers=args.workers, sample=args.sample,
        landscape_states=None if args.states is None else tuple(args.states),
    )
    out = Path(args.out) if args.out else landscape.default_output(spec)
    check_output(out, force=args.force, inputs=[spec.path, *dataset_inputs(spec.dataset)], default=args.out is None)
    size = landscape.grid_size(spec.landscape_space())
    count = size if spec.landscape.sample is None else min(size, spec.landscape.sample)
    talk = sys.stderr if args.json else sys.stdout
    print(f"{spec.name}: evaluating {count} of {size} candidates on {dataset!r} with {spec.workers} worker(s)",
          file=talk)
    if args.quiet:
        scores = landscape.run(spec, dataset)
    else:
        with Progress() as progress:
            progress.plan(0, count)
            scores = landscape.run(spec, dataset, lambda done, total, score: progress.evaluated(done, score))
    landscape.write_csv(scores, out)
    failed = sum(not s.ok for s in scores)
    if args.json:
        print_json({"name": spec.name, "dataset": dataset.name, "grid_size": size, "evaluated": len(scores),
                    "failed": failed, "table": str(out), "top": [score_document(s) for s in scores[:args.top]]})
        return 0
    print(landscape.format_top(scores, args.top))
    print(f"wrote {len(scores)} candidates ({failed} failed) to {out}")
    return 0

