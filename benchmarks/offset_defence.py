"""Does the truth beat the offset distractors? Per suite task with an offset group.

An offset distractor is a group whose level differs per recording (``evoskill.data.tasks``):
its states can follow the recordings instead of the skill. For every task of the suite
(``suite.toml``) that has one, this evaluates the true groups (every informative group,
redundant copies included) with the true state count, each offset group alone with 2-6 states,
and the truth with each offset group added, all ergodic, with the default settings. It prints
the truth's margin over the best offset candidate, under the default weights and under each
``--weights`` variant given (the metrics are computed once and reweighted), so a change to a
weight can be checked against the offsets without a search.

    python benchmarks/offset_defence.py [--weights recording_independence=0 ...]
"""

from __future__ import annotations

import argparse
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bench_science import SUITE
from evoskill.data.tasks import load_suite, make_task
from evoskill.fitness import DEFAULT_WEIGHTS, Candidate, Settings, evaluate
from evoskill.qs import combine


def task_scores(job):
    """(task, truth's metrics, [(offset candidate key, metrics)]) of one suite task."""
    name, spec, seed = job
    dataset, truth = make_task(spec, seed)
    offsets = [group for group, kind in truth.distractors.items() if kind == "offset"]
    informative = tuple(sorted(truth.informative))
    candidates = [Candidate(informative, truth.n_states, "ergodic")]
    for group in offsets:
        candidates += [Candidate((group,), k, "ergodic") for k in range(2, 7)]
        candidates.append(Candidate(tuple(sorted(informative + (group,))), truth.n_states, "ergodic"))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        scores = [evaluate(candidate, dataset, Settings()) for candidate in candidates]
    return name, scores[0].metrics, [(s.candidate.key(), s.metrics) for s in scores[1:] if s.ok]


def parse_weights(text: str, parser: argparse.ArgumentParser) -> dict:
    """The default weights with the ``metric=value,...`` of ``text`` changed."""
    weights = dict(DEFAULT_WEIGHTS)
    for item in text.split(","):
        key, _, value = item.partition("=")
        if key not in weights:
            parser.error(f"--weights {text!r}: unknown metric {key!r} (metrics: {', '.join(weights)})")
        try:
            weights[key] = float(value)
        except ValueError:
            parser.error(f"--weights {text!r}: the weight of {key} must be a number, got {value!r}")
        if not weights[key] >= 0:
            parser.error(f"--weights {text!r}: the weight of {key} must be >= 0, got {value}")
    return weights


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", action="append", default=[],
                        help="a variant, metric=value[,metric=value...]; repeatable")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    variants = {"default": dict(DEFAULT_WEIGHTS)} | {text: parse_weights(text, parser) for text in args.weights}
    jobs = [(name, spec, seed) for name, (spec, seed) in load_suite(SUITE).items()
            if "offset" in spec.distractors]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(task_scores, jobs))
    margins = {label: [] for label in variants}
    for name, truth, offsets in results:
        for label, weights in variants.items():
            best_key, best = max(((key, combine(m, weights)) for key, m in offsets), key=lambda kv: kv[1])
            margin = combine(truth, weights) - best
            margins[label].append(margin)
            print(f"{name:28s} {label:30s} margin {margin:+.4f} over {best_key}")
    for label, values in margins.items():
        print(f"{label}: truth beaten on {sum(m < 0 for m in values)} of {len(values)} tasks, "
              f"smallest margin {min(values):+.4f}")


if __name__ == "__main__":
    main()
