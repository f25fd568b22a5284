"""Does the search find the truth of simulated tasks? (benchmarks/suite.toml)

Per task: a GA over every group subset x 2..12 states or auto x the three topologies, scored by
the default scorer, with the README demo's size (population 24, 15 generations; 12 x 8 before
0.5.0, whose budget often never reached the right candidate), then the final sweep as
``[search] final_sweep`` does it (forward selection of groups, then the best subsets' state
counts and topologies; ``--no-sweep``: without);
then, for the best candidate:

- groups: whether the chosen groups are exactly informative (no distractor; every informative
  group in, where a redundant set counts as met by either or both of its members);
- state error: the qualitative state count (the fitted states less the transits,
  ``evoskill.fitness.transits``) minus the true one;
- NMI of its decoded states (``evoskill.fitness.segment``) against the true states;
- the oracle: hmmlearn's diagonal HMM with the true state count on the true informative groups
  (best of three restarts by likelihood), and the same on all groups.

Tasks run in parallel, one per worker process; each search evaluates in its own process.

    python benchmarks/bench_science.py --out results.json --markdown results.md
    python benchmarks/bench_science.py --tasks chain-k3-easy,cycle-k3-wipe --population 8 --generations 4
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from hmmlearn.hmm import GaussianHMM
from sklearn.metrics import normalized_mutual_info_score

from evoskill.data.tasks import load_suite, make_task
from evoskill.errors import EvoskillError
from evoskill.fitness import Settings, min_dwell_samples, segment, state_moments, transits
from evoskill.qs import split
from evoskill.preprocess import Preprocessor
from evoskill.search.ga import GeneticAlgorithm
from evoskill.search.genome import GenomeCodec, GenomeSpace
from evoskill.search.parallel import Evaluator
from evoskill.search.run import final_sweep, subset_leaders

SUITE = Path(__file__).with_name("suite.toml")
STATES = (2, 12)
ORACLE_RESTARTS = 3


def ga_search(dataset, settings: Settings, population: int, generations: int, seed: int,
              sweep: bool = True):
    """The best score of a GA run (as evoskill run would do it, without a run folder), and the
    number of distinct candidates evaluated.  ``sweep``: then the final sweep, as ``[search]
    final_sweep`` (on by default) does it."""
    codec = GenomeCodec(GenomeSpace(groups=tuple(dataset.group_names), states=STATES))
    engine = GeneticAlgorithm(codec, population)
    rng = np.random.default_rng(seed)
    genomes = engine.ask(rng)
    cache = {}
    with Evaluator(dataset, settings, workers=1) as evaluator:
        for generation in range(generations):
            candidates = [codec.decode(g) for g in genomes]
            new = list({c.key(): c for c in candidates if c.key() not in cache}.values())
            cache.update((s.candidate.key(), s) for s in evaluator.map(new))
            engine.tell(genomes, [cache[c.key()] for c in candidates])
            if generation < generations - 1:
                genomes = engine.ask(rng)

        def score(candidates):
            new = [c for c in candidates if c.key() not in cache]
            cache.update((s.candidate.key(), s) for s in evaluator.map(new))
            return [cache[c.key()] for c in candidates]

        if sweep and any(s.ok for s in cache.values()):
            final_sweep(_best(cache).candidate, subset_leaders(cache.values()), codec, score, dataset, settings)
    return (_best(cache) if any(s.ok for s in cache.values()) else None), len(cache)


def _best(cache):
    return min((s for s in cache.values() if s.ok), key=lambda s: (-s.fitness, s.candidate.key()))


def hmm_nmi(dataset, groups, n_states: int, seed: int = 0) -> float | None:
    """NMI of hmmlearn's diagonal HMM (best of ORACLE_RESTARTS by likelihood) against the truth;
    None if every restart failed (hmmlearn ends a degenerate fit, such as one on a constant
    group, with NaN parameters and raises when it scores them)."""
    features = Preprocessor.for_groups(dataset, groups).fit_transform(dataset.recordings)
    best = None
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        for restart in range(ORACLE_RESTARTS):
            model = GaussianHMM(n_states, "diag", n_iter=50, random_state=seed + restart)
            try:
                model.fit(features.X, features.lengths)
                loglik = model.score(features.X, features.lengths)
            except ValueError:
                continue
            if np.isfinite(loglik) and (best is None or loglik > best[0]):
                best = (loglik, model)
    if best is None:
        return None
    states = best[1].predict(features.X, features.lengths)
    return float(normalized_mutual_info_score(np.concatenate(features.labels), states))


def run_task(name: str, spec, task_seed: int, population: int, generations: int, seed: int,
             sweep: bool = True, interleave: int = 1) -> dict:
    start = time.perf_counter()
    dataset, truth = make_task(spec, task_seed)
    settings = Settings(seed=seed, interleave=interleave)
    best, evaluations = ga_search(dataset, settings, population, generations, seed, sweep)
    row = {
        "task": name, "shape": spec.shape, "true_states": truth.n_states, "groups": len(dataset.groups),
        "recordings": len(dataset.recordings), "samples": int(dataset.lengths.sum()),
        "informative": list(truth.informative), "redundant_sets": [list(s) for s in truth.redundant_sets],
        "evaluations": evaluations,
        "oracle_nmi": hmm_nmi(dataset, truth.informative, truth.n_states, seed),
        "all_groups_nmi": hmm_nmi(dataset, dataset.group_names, truth.n_states, seed),
    }
    if best is None:
        row.update(chosen=None, exactly_informative=False, state_error=None, nmi=None, fitness=None)
    else:
        chosen = best.candidate.groups
        seg = segment(best.candidate, dataset, settings)
        states = seg.states
        passing = transits(split(states, seg.features.lengths), *state_moments(seg.model),
                           min_dwell_samples(dataset, settings))
        labels = np.concatenate([r.labels for r in dataset.recordings])
        row.update(
            chosen=best.candidate.key(), chosen_groups=list(chosen), topology=best.candidate.topology,
            chosen_distractors=sorted(truth.distractors[g] for g in chosen if g in truth.distractors),
            missing=[list(s) for s in truth.required() if not set(s) & set(chosen)],
            exactly_informative=truth.exactly_informative(chosen),
            fitted_states=best.n_states, transits=len(passing),
            state_error=best.n_states - len(passing) - truth.n_states,
            nmi=float(normalized_mutual_info_score(labels, states)), fitness=best.fitness,
        )
    row["seconds"] = round(time.perf_counter() - start, 1)
    return row


def summary(rows: list[dict]) -> dict:
    def median(key):
        values = [r[key] for r in rows if r[key] is not None]
        return float(np.median(values)) if values else None

    ratios = [r["nmi"] / r["oracle_nmi"] for r in rows if r["nmi"] is not None and (r["oracle_nmi"] or 0) > 0]
    return {
        "tasks": len(rows),
        "groups_exactly_informative_pct": 100.0 * np.mean([r["exactly_informative"] for r in rows]),
        "state_error_within_1_pct": 100.0 * np.mean([r["state_error"] is not None and abs(r["state_error"]) <= 1 for r in rows]),
        "median_nmi": median("nmi"),
        "median_oracle_nmi": median("oracle_nmi"),
        "median_all_groups_nmi": median("all_groups_nmi"),
        "median_nmi_over_oracle": float(np.median(ratios)) if ratios else None,
        "seconds": round(sum(r["seconds"] for r in rows), 1),
    }


def markdown(rows: list[dict], totals: dict, options: dict) -> str:
    def num(value, digits=2):
        return "-" if value is None else f"{value:.{digits}f}"

    lines = [
        f"GA population {options['population']} x {options['generations']} generations, seed {options['seed']}, "
        f"states {STATES[0]}..{STATES[1]} or auto, "
        + ("default scorer" if options.get("interleave", 1) == 1
           else f"default scorer but [scorer] interleave = {options['interleave']}")
        + (", then the final sweep (forward group selection, the best subsets' state counts x topologies)."
           if options.get("sweep")
           else ", without the final sweep (--no-sweep)."),
        "",
        "| task | K | groups | samples | chosen | exact | state err | NMI | oracle NMI | all-groups NMI | evals | s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        chosen = "(every candidate failed)" if r["chosen"] is None else (
            f"{'+'.join(r['chosen_groups'])}, {r['fitted_states']} {r['topology']}"
            + (f" ({r['transits']} transits)" if r.get("transits") else ""))
        extra = f" (distractors: {', '.join(r['chosen_distractors'])})" if r.get("chosen_distractors") else ""
        lines.append(
            f"| {r['task']} | {r['true_states']} | {r['groups']} | {r['samples']} | {chosen}{extra} | "
            f"{'yes' if r['exactly_informative'] else 'no'} | {'-' if r['state_error'] is None else r['state_error']:} | "
            f"{num(r['nmi'])} | {num(r['oracle_nmi'])} | {num(r['all_groups_nmi'])} | {r['evaluations']} | {r['seconds']:.0f} |"
        )
    lines += [
        "",
        f"- groups exactly informative: {totals['groups_exactly_informative_pct']:.0f} % of {totals['tasks']} tasks",
        f"- |state error| <= 1: {totals['state_error_within_1_pct']:.0f} %",
        f"- median NMI {num(totals['median_nmi'])} / median oracle NMI {num(totals['median_oracle_nmi'])} "
        f"(median per-task ratio {num(totals['median_nmi_over_oracle'])}); all groups, true K: "
        f"{num(totals['median_all_groups_nmi'])}",
        f"- {totals['seconds']:.0f} s of task time in all",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--suite", default=str(SUITE), help="suite file (default benchmarks/suite.toml)")
    parser.add_argument("--tasks", help="comma-separated task names (default: all)")
    parser.add_argument("--workers", type=int, default=2, help="tasks run in parallel (default 2)")
    parser.add_argument("--population", type=int, default=24, help="GA population (default 24, the demo's)")
    parser.add_argument("--generations", type=int, default=15, help="GA generations (default 15, the demo's)")
    parser.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    parser.add_argument("--no-sweep", dest="sweep", action="store_false",
                        help="leave out the final sweep (forward group selection, state counts, topologies)")
    parser.add_argument("--interleave", type=int, default=1,
                        help="held-out blocks of each fold per recording ([scorer] interleave; default 1)")
    parser.add_argument("--out", help="write the rows and rates as JSON")
    parser.add_argument("--markdown", help="write the table as markdown")
    args = parser.parse_args(argv)
    for key in ("workers", "population", "generations", "interleave"):
        if getattr(args, key) < 1:
            parser.error(f"--{key} must be at least 1")
    try:
        suite = load_suite(args.suite)
    except EvoskillError as error:
        parser.error(str(error))
    names = list(suite) if not args.tasks else args.tasks.split(",")
    unknown = [n for n in names if n not in suite]
    if unknown:
        parser.error(f"unknown task '{unknown[0]}' (tasks: {', '.join(suite)})")

    options = {"population": args.population, "generations": args.generations, "seed": args.seed,
               "sweep": args.sweep, "interleave": args.interleave}
    cheapest_first = sorted(names, key=lambda n: suite[n][0].recordings * suite[n][0].samples)
    rows, failed = {}, []
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {pool.submit(run_task, n, *suite[n], args.population, args.generations, args.seed,
                               args.sweep, args.interleave): n
                   for n in cheapest_first}
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as error:  # one broken task must not cost the others their rows
                failed.append(futures[future])
                print(f"{futures[future]} failed: {error!r}", file=sys.stderr, flush=True)
                continue
            rows[row["task"]] = row
            print(f"[{len(rows)}/{len(names)}] {row['task']}: {row['chosen']} exact={row['exactly_informative']} "
                  f"nmi={row['nmi']} oracle={row['oracle_nmi']} ({row['seconds']:.0f} s)", file=sys.stderr, flush=True)
            # Written after every task, so an interrupted run keeps what it finished.
            write_results([rows[n] for n in names if n in rows], options, args, len(names))
    print(write_results([rows[n] for n in names if n in rows], options, args, len(names)))
    if failed:
        print(f"{len(failed)} tasks failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def write_results(rows: list[dict], options: dict, args, planned: int) -> str:
    totals = summary(rows)
    text = markdown(rows, totals, options)
    if len(rows) < planned:
        text += f"- partial: {len(rows)} of {planned} tasks finished\n"
    if args.out:
        body = {"options": options, "summary": totals, "complete": len(rows) == planned, "tasks": rows}
        Path(args.out).write_text(json.dumps(body, indent=1) + "\n")
    if args.markdown:
        Path(args.markdown).write_text(text)
    return text


if __name__ == "__main__":
    sys.exit(main())
