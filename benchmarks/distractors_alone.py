"""Does the truth beat every distractor group alone? Per kind of distractor, on held-out suites.

For every task of the suites given, this evaluates the true groups (every informative group,
redundant copies included) with K - 1 to K + 1 ergodic states, and every distractor group alone
with 2-4 ergodic states, under the default settings. Per kind of distractor it prints the
median likelihood metric of the group alone (its best over the state counts), and how often
that best reads a higher likelihood metric, or a higher fitness, than the truth's best. It
reads no search result, so two source trees compare on the same candidates:

    PYTHONPATH=src python benchmarks/distractors_alone.py \
        --suite benchmarks/results/heldout-4.toml benchmarks/results/heldout-5.toml \
        [--out scores.jsonl]
"""

from __future__ import annotations

import argparse
import collections
import json
import warnings

import numpy as np

from evoskill.data.tasks import load_suite, make_task
from evoskill.fitness import Candidate, Settings, evaluate


def task_scores(spec, seed) -> dict:
    """{"truth": [(fitness, likelihood)], "alone": {group: (kind, [(fitness, likelihood)])}}."""
    dataset, truth = make_task(spec, seed)
    K = truth.n_states

    def scores(groups, counts):
        out = []
        for k in counts:
            score = evaluate(Candidate(groups, k, "ergodic"), dataset, Settings(seed=0))
            if score.ok:
                out.append((score.fitness, score.metrics["likelihood"]))
        return out

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        return {"truth": scores(tuple(truth.informative), range(max(2, K - 1), K + 2)),
                "alone": {group: (kind, scores((group,), (2, 3, 4)))
                          for group, kind in truth.distractors.items()}}


def summary(rows: list[dict]) -> str:
    kinds = collections.defaultdict(lambda: {"likelihood": [], "above_likelihood": 0, "above_fitness": 0})
    truth_likelihood, truth_first = [], 0
    for row in rows:
        if not row["truth"]:
            continue
        truth_fitness = max(f for f, _ in row["truth"])
        truth_lik = max(l for _, l in row["truth"])
        truth_likelihood.append(truth_lik)
        best_alone = 0.0
        for kind, scores in row["alone"].values():
            if not scores:
                continue
            fitness, likelihood = max(f for f, _ in scores), max(l for _, l in scores)
            best_alone = max(best_alone, fitness)
            entry = kinds[kind]
            entry["likelihood"].append(likelihood)
            entry["above_likelihood"] += likelihood > truth_lik
            entry["above_fitness"] += fitness > truth_fitness
        truth_first += truth_fitness > best_alone
    lines = [f"truth's median likelihood metric {np.median(truth_likelihood):.3f}; the truth above "
             f"every distractor alone (fitness) on {truth_first} of {len(truth_likelihood)} tasks", "",
             "| distractor alone | groups | median likelihood metric | above the truth's likelihood | "
             "above the truth's fitness |", "|---|---|---|---|---|"]
    for kind, entry in sorted(kinds.items()):
        n = len(entry["likelihood"])
        lines.append(f"| {kind} | {n} | {np.median(entry['likelihood']):.3f} | {entry['above_likelihood']} | "
                     f"{entry['above_fitness']} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", nargs="+", required=True, help="suite files (TOML)")
    parser.add_argument("--out", help="write the scores, one task per line (JSON)")
    args = parser.parse_args()
    rows = []
    for path in args.suite:
        for name, (spec, seed) in load_suite(path).items():
            rows.append({"task": name, **task_scores(spec, seed)})
            print(name, flush=True)
    if args.out:
        with open(args.out, "w") as out:
            out.writelines(json.dumps(row) + "\n" for row in rows)
    print(summary(rows))


if __name__ == "__main__":
    main()
