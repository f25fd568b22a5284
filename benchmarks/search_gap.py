"""Search failure or scorer failure? The truth's fitness beside what the search returned.

For every task of a `bench_science.py` results file, this evaluates the true candidate (every
informative group, redundant copies included, with the true state count, each of the three
topologies) under the same search seed, with the default scorer, and compares its best
fitness with the fitness of the candidate the search returned. Where the search returned wrong
groups or a state count off by more than one:

- the truth scores higher: a *search* failure (the scorer would have chosen the truth; the GA
  never evaluated it);
- the truth scores lower: a *scorer* failure (more search would not have helped).

    python benchmarks/search_gap.py results.json [--suite suite.toml] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bench_science import SUITE
from evoskill.data.tasks import load_suite, make_task
from evoskill.errors import EvoskillError
from evoskill.fitness import Candidate, Settings, evaluate

TOPOLOGIES = ("ergodic", "left-right", "symmetric")


def truth_fitness(job) -> tuple[str, float, str]:
    """(task, the truth's best fitness over the topologies, that topology)."""
    name, spec, task_seed, seed, interleave = job
    dataset, truth = make_task(spec, task_seed)
    settings = Settings(seed=seed, interleave=interleave)
    groups = tuple(sorted(truth.informative))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        scores = [evaluate(Candidate(groups, truth.n_states, topology), dataset, settings)
                  for topology in TOPOLOGIES]
    best = max(scores, key=lambda s: s.fitness)
    return name, best.fitness, best.candidate.topology


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a bench_science.py --out file")
    parser.add_argument("--suite", default=str(SUITE), help="its suite file (default benchmarks/suite.toml)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    try:
        body = json.loads(Path(args.results).read_text(encoding="utf-8"))
        rows = {row["task"]: row for row in body["tasks"]}
        options = body["options"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
        parser.error(f"{args.results} is not a bench_science.py --out file: {error!r}")
    try:
        suite = load_suite(args.suite)
    except EvoskillError as error:
        parser.error(str(error))
    unknown = sorted(set(rows) - set(suite))
    if unknown:
        parser.error(f"{args.results}: task '{unknown[0]}' is not in {args.suite}")
    jobs = [(name, *suite[name], options["seed"], options.get("interleave", 1)) for name in rows]
    with ProcessPoolExecutor(args.workers) as pool:
        truths = {name: (fitness, topology) for name, fitness, topology in pool.map(truth_fitness, jobs)}
    counts = {"right": 0, "search": 0, "scorer": 0}
    for name, row in rows.items():
        fitness, topology = truths[name]
        right = (row["exactly_informative"] and row["state_error"] is not None
                 and abs(row["state_error"]) <= 1)
        found = row["fitness"] if row["fitness"] is not None else 0.0
        verdict = "right" if right else ("search" if fitness > found else "scorer")
        counts[verdict] += 1
        print(f"{name:32s} {verdict:6s} found {found:.4f} ({row['chosen']}, error {row['state_error']}) "
              f"truth {fitness:.4f} ({topology})")
    print(f"{len(rows)} tasks: {counts['right']} right (groups exact, states within one), "
          f"{counts['search']} search failures (the truth scores higher than the pick), "
          f"{counts['scorer']} scorer failures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
