"""The search on builtin:robonaut: evaluation throughput, and how fast the GA finds the best.

1. Evaluations per second with 1 and 2 loky workers on a seeded sample of the demo search's
   candidates (the pool is started and warmed before timing). Target: >= 1.8x from the second
   worker.
2. Evaluations the GA needs to reach the landscape's best fitness, against exhaustive
   enumeration of the same grid (target: at most a quarter of it). The landscape is computed
   here (every group subset at one state count and topology) or read from ``--landscape CSV``
   (a table written by ``evoskill landscape`` on builtin:robonaut; its grid is inferred from its
   rows). ``evaluate`` is pure, so the GA is replayed on the table's scores: the engine, its
   seeding and its cache are the ones ``evoskill run`` uses, and the trajectory is the one a
   real run would take. Reported over several run seeds.

    python benchmarks/bench_search.py [--landscape CSV] [--save-landscape CSV] [--seeds 10] [--sample 0]
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from evoskill.search import landscape
from evoskill.data import load_dataset
from evoskill.fitness import AUTO
from evoskill.search import GenomeSpace, load_search
from evoskill.search.ga import GeneticAlgorithm
from evoskill.search.genome import GenomeCodec
from evoskill.search.parallel import Evaluator
from evoskill.search.store import score_from_row

DEMO = Path(__file__).resolve().parents[1] / "searches" / "robonaut-demo.toml"


def throughput(spec, dataset, n: int) -> dict[int, float]:
    candidates = landscape.grid(spec.genome, sample=n, seed=1)
    warmup = landscape.grid(spec.genome, sample=2, seed=2)
    rates = {}
    for workers in (1, 2):
        with Evaluator(dataset, spec.settings(), workers) as evaluator:
            evaluator.map(warmup)
            start = time.perf_counter()
            evaluator.map(candidates)
            rates[workers] = n / (time.perf_counter() - start)
    return rates


def read_landscape(path: Path, groups: tuple[str, ...]) -> tuple[GenomeSpace, dict]:
    """The table's scores by key, and the genome space its rows span."""
    with open(path, newline="") as file:
        rows = list(csv.DictReader(file))
    scores = {row["key"]: score_from_row({"generation": "0", **row}) for row in rows}
    states = sorted({r["states"] for r in rows if r["states"] != AUTO}, key=int)
    space = GenomeSpace(
        groups=groups,
        states=(int(states[0]), int(states[-1])),
        auto_states=any(r["states"] == AUTO for r in rows),
        topologies=tuple(dict.fromkeys(r["topology"] for r in rows)),
        drop_thresholds=tuple(dict.fromkeys(float(r["drop_threshold"]) for r in rows)),
        drop_modes=tuple(dict.fromkeys(r["drop_mode"] for r in rows)),
    )
    if len(scores) != landscape.grid_size(space):
        raise SystemExit(f"{path}: {len(scores)} rows, but the grid they span has {landscape.grid_size(space)}")
    return space, scores


def evaluations_to_reach(space, scores: dict, targets: set[str], seed: int, population: int,
                         generations: int) -> int | None:
    """Distinct candidates a GA run evaluates up to and including one of ``targets`` (None: not reached)."""
    codec = GenomeCodec(space)
    engine = GeneticAlgorithm(codec, population)
    rng = np.random.default_rng(seed)
    seen: set[str] = set()
    genomes = engine.ask(rng)
    for _ in range(generations):
        keys = [codec.decode(g).key() for g in genomes]
        for key in keys:
            if key not in seen:
                seen.add(key)
                if key in targets:
                    return len(seen)
        engine.tell(genomes, [scores[k] for k in keys])
        genomes = engine.ask(rng)
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--landscape", type=Path, help="landscape CSV of builtin:robonaut (default: compute one)")
    parser.add_argument("--save-landscape", type=Path, help="where to keep the computed landscape")
    parser.add_argument("--states", type=int, default=6, help="state count of the computed landscape (default 6)")
    parser.add_argument("--sample", type=int, default=48,
                        help="candidates timed per worker count (default 48; 0 skips the timing)")
    parser.add_argument("--seeds", type=int, default=10, help="GA run seeds (default 10)")
    parser.add_argument("--population", type=int, default=12, help="GA population (default 12)")
    parser.add_argument("--generations", type=int, default=40, help="GA generations at most (default 40)")
    args = parser.parse_args()

    spec, dataset = load_search(DEMO)
    print(f"dataset {dataset!r}; demo search: {spec.search.algorithm}, population {spec.search.population} "
          f"x {spec.search.generations} generations over {landscape.grid_size(spec.genome)} candidates")

    if args.sample:
        rates = throughput(spec, dataset, args.sample)
        print(f"evaluations/s on {args.sample} demo candidates: 1 worker {rates[1]:.3f}, 2 workers {rates[2]:.3f} "
              f"(speed-up {rates[2] / rates[1]:.2f}x, target >= 1.8x)")

    if args.landscape:
        space, scores = read_landscape(args.landscape, spec.genome.groups)
        source = str(args.landscape)
    else:
        space = replace(spec.genome, states=(args.states, args.states), auto_states=False, topologies=("ergodic",))
        start = time.perf_counter()
        table = landscape.ranked(landscape.evaluate_all(landscape.grid(space), dataset, spec.settings(), 2))
        source = f"computed here in {time.perf_counter() - start:.0f} s"
        out = args.save_landscape or Path("/tmp/bench_search_landscape.csv")
        landscape.write_csv(table, out)
        space, scores = read_landscape(out, spec.genome.groups)
    best = landscape.ranked(list(scores.values()))[0]
    targets = {key for key, score in scores.items() if score.fitness == best.fitness}  # ties: equally good
    size = landscape.grid_size(space)
    print(f"landscape ({source}): {size} candidates; best {best.fitness:.4f}: {', '.join(sorted(targets))}")

    reached = [
        evaluations_to_reach(space, scores, targets, seed, args.population, args.generations)
        for seed in range(args.seeds)
    ]
    found = [n for n in reached if n is not None]
    print(f"GA (population {args.population}, at most {args.generations} generations), evaluations to reach a best, "
          f"seeds 0-{args.seeds - 1}: {reached}")
    if found:
        median = statistics.median(found)
        print(f"  reached in {len(found)}/{args.seeds} runs; median {median:g} evaluations = "
              f"{median / size:.1%} of the grid (target <= 25%)")


if __name__ == "__main__":
    main()
