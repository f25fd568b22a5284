"""Multi-fidelity evaluation ([search] prune): does the search find the same best, at what cost?

For each shipped search file, two runs of the same seed: without pruning and with it (the
file's own [search] keys, plus ``prune = true``). Printed for each: the best candidate, the
evaluations (full and pruned) and the wall time. Then every pruned candidate is evaluated
fully (or its full score taken from the run without pruning) and ranked among every full
evaluation of the two runs and of these: how often it would have been in their top 5 %, and
whether it would have beaten the pruning run's best. The cost of a cheap evaluation as a fraction of a full one is timed on
a sample of those candidates, cheap and full in turn in this process (one BLAS thread), so that
both see the same load.

    python benchmarks/bench_fidelity.py [--generations N] [--population N] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from evoskill.fitness import evaluate
from evoskill.search import load_search
from evoskill.search.config import with_overrides
from evoskill.search.fidelity import PRUNED
from evoskill.search.parallel import Evaluator
from evoskill.search.progress import Console
from evoskill.search.run import Search, create
from evoskill.search.store import RunFolder

SEARCHES = Path(__file__).resolve().parents[1] / "searches"
FILES = ("robonaut-demo.toml", "wiping-circular.toml")
TOP = 0.05
COST_SAMPLE = 8  # candidates timed at both fidelities


def run(search_file: Path, out: Path, overrides: dict) -> tuple[Path, float]:
    spec, dataset = load_search(search_file)
    spec = with_overrides(spec, **overrides)
    folder = create(spec, search_file, out, overrides)
    start = time.perf_counter()
    Search(folder, dataset, Console(quiet=True)).run(spec.workers, spec.backend, spec.scheduler)
    return out, time.perf_counter() - start


def summary(label: str, out: Path, seconds: float) -> dict:
    folder = RunFolder(out)
    body, _ = folder.checkpoint()
    rows = folder.read_evaluations(body["evaluations"])
    pruned = [e for _, e in rows if not e.full]
    print(f"  {label:<10} best {body['best']['fitness']:.4f} {body['best']['key']:<45} "
          f"evaluations {len(rows)} ({len(rows) - len(pruned)} full, {len(pruned)} pruned), "
          f"{body['generation']} generations, {seconds:.0f} s")
    return {"best": body["best"], "rows": [e for _, e in rows], "spec": folder.spec(), "dataset": folder.dataset()}


def pruned_ranks(plain: dict, pruning: dict, workers: int) -> None:
    """Every pruned candidate's full score, ranked among every full score known."""
    known = {e.score.candidate.key(): e.score for e in plain["rows"] + pruning["rows"] if e.full}
    pruned = [e for e in pruning["rows"] if e.fidelity == PRUNED]
    missing = [e.score.candidate for e in pruned if e.score.candidate.key() not in known]
    spec = pruning["spec"]
    with Evaluator(pruning["dataset"], spec.settings(), workers) as evaluator:
        for score in evaluator.map(missing):
            known[score.candidate.key()] = score
    full = sorted((s.fitness for s in known.values()), reverse=True)
    cutoff = full[max(0, int(TOP * len(full)) - 1)]  # the fitness of the last candidate in the top 5 %
    in_top = [e for e in pruned if known[e.score.candidate.key()].fitness >= cutoff]
    beats = [e for e in pruned if known[e.score.candidate.key()].fitness > pruning["best"]["fitness"]]
    print(f"  pruned candidates: {len(pruned)}; in the top 5 % of the {len(full)} full evaluations "
          f"(fitness >= {cutoff:.4f}) once evaluated fully: {len(in_top)} ({len(in_top) / max(1, len(pruned)):.1%}); "
          f"better than the pruning run's best: {len(beats)}")
    for e in in_top:
        print(f"    {e.score.candidate.key()}: cheap {e.cheap_fitness:.4f}, full {known[e.score.candidate.key()].fitness:.4f}")
    pairs = [(e.cheap_fitness, known[e.score.candidate.key()].fitness) for e in pruned]
    print(f"  cheap - full fitness of the pruned: median {statistics.median(c - f for c, f in pairs):+.4f}")
    sample = [e.score.candidate for e in pruned[:COST_SAMPLE]]
    seconds = {False: 0.0, True: 0.0}
    with threadpool_limits(1):
        for candidate in sample:
            for cheap in (False, True):
                start = time.perf_counter()
                evaluate(candidate, pruning["dataset"], spec.cheap_settings() if cheap else spec.settings())
                seconds[cheap] += time.perf_counter() - start
    print(f"  cost of a cheap evaluation: {seconds[True] / seconds[False]:.2f} of a full one "
          f"({len(sample)} pruned candidates, in turn: {seconds[True]:.0f} s cheap, {seconds[False]:.0f} s full)")


def pruning_file(search_file: Path, folder: Path) -> Path:
    """The search file with ``prune = true`` added to its [search] table."""
    text = re.sub(r"^\[search\]$", "[search]\nprune = true", search_file.read_text(), count=1, flags=re.M)
    path = folder / f"{search_file.stem}-prune.toml"
    path.write_text(text)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, help="fewer generations than the search file's")
    parser.add_argument("--population", type=int, help="another population than the search file's")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, help="where the run folders go (default: a temporary folder)")
    parser.add_argument("--searches", nargs="+", default=list(FILES), help="search files in searches/")
    args = parser.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="bench_fidelity_"))
    overrides = {k: v for k, v in (("generations", args.generations), ("population", args.population),
                                   ("workers", args.workers)) if v is not None}
    for name in args.searches:
        search_file = SEARCHES / name
        print(f"{name} ({', '.join(f'--{k} {v}' for k, v in overrides.items())}), run folders in {root}", flush=True)
        plain = summary("no prune", *run(search_file, root / f"{search_file.stem}-plain", overrides))
        pruning = summary("prune", *run(pruning_file(search_file, root), root / f"{search_file.stem}-prune", overrides))
        same = plain["best"]["key"] == pruning["best"]["key"]
        print(f"  same best: {same}", flush=True)
        pruned_ranks(plain, pruning, args.workers)


if __name__ == "__main__":
    main()
