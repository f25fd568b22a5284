"""How much the segmentation's fit depends on its start, and what several starts cost.

For a few fixed candidates on the built-in data, every start setting (``[hmm] n_restarts /
screen_iter / screen_keep``; 1/-/- is RCA's prototypes alone, the default before 0.16.0, and
3/3/1 the default since) is evaluated under ``--seeds`` run seeds. The run seed moves RCA's
subsample and the k-means++ seeds, so the spread over seeds is the spread a search sees
between neighbouring candidates. Printed per candidate and setting: the fitness (mean,
standard deviation, maximum), the decoded NMI against the reference labels and the final
training log-likelihood, each as mean +- sd.

Then the cost: the process time of evaluating a sample of Robonaut demo candidates (every
state count, topology and a range of group subsets) with each setting, relative to one
start, one thread, the settings run in turn ``--repeat`` times.

Run: python benchmarks/bench_restarts.py [--seeds N] [--repeat N] [--out results.md]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from sklearn.metrics import normalized_mutual_info_score
from threadpoolctl import threadpool_limits

from evoskill.data import load_dataset
from evoskill.fitness import Candidate, Settings, evaluate, score_segmentation, segment

# (n_restarts, screen_iter, screen_keep)
STARTS = [(1, None, None), (3, 3, 1), (4, 5, 1), (8, 3, 1), (8, 10, 2)]
CANDIDATES = [
    ("builtin:wiping-circular", ("force",), 2),
    ("builtin:wiping-circular", ("linvel",), 2),
    ("builtin:wiping-circular", ("force", "angvel"), 3),
    ("builtin:robonaut", ("SF", "SM", "T"), 6),
]
COST_CANDIDATES = [  # a spread of the demo's search space
    (groups, k, topology)
    for groups in (("SF", "SM", "T"), ("FF",), ("AF", "SF", "JTA"), ("SF", "SM", "T", "FF", "JTA"))
    for k in (3, 6, 8)
    for topology in ("ergodic", "left-right", "symmetric")
]


def label(starts) -> str:
    n, screen, keep = starts
    text = "1" if n == 1 else f"{n} / {screen} / {keep}"
    return f"{text} (default)" if with_starts(Settings(), starts).hmm == Settings().hmm else text


def with_starts(settings: Settings, starts) -> Settings:
    n, screen, keep = starts
    if n == 1:
        return replace(settings, hmm={**settings.hmm, "n_restarts": 1})
    return replace(settings, hmm={**settings.hmm, "n_restarts": n, "screen_iter": screen, "screen_keep": keep})


def spread(seeds: int) -> list[str]:
    lines = ["| candidate | starts (n / screened after / kept) | fitness | max | NMI | training log-likelihood |",
             "|---|---|---|---|---|---|"]
    for source, groups, k in CANDIDATES:
        dataset = load_dataset(source)
        labels = np.concatenate([r.labels for r in dataset.recordings])
        candidate = Candidate(groups, k, "ergodic")
        for starts in STARTS:
            fitness, nmi, loglik = [], [], []
            for seed in range(seeds):
                settings = with_starts(Settings(seed=seed), starts)
                seg = segment(candidate, dataset, settings)
                fitness.append(score_segmentation(seg, candidate, dataset, settings).fitness)
                nmi.append(normalized_mutual_info_score(labels, seg.states))
                loglik.append(seg.model.history_[-1])
            lines.append(
                f"| {source.split(':')[1]} {'+'.join(groups)}, {k} states | {label(starts)} "
                f"| {np.mean(fitness):.4f} ± {np.std(fitness):.4f} | {np.max(fitness):.4f} "
                f"| {np.mean(nmi):.3f} ± {np.std(nmi):.3f} | {np.mean(loglik):.0f} ± {np.std(loglik):.0f} |")
            print(lines[-1], flush=True)
    return lines


def cost(repeat: int) -> list[str]:
    dataset = load_dataset("builtin:robonaut")
    candidates = [Candidate(g, k, t) for g, k, t in COST_CANDIDATES]
    for candidate in candidates[:3]:  # compiled kernels loaded, clusterings kept
        evaluate(candidate, dataset, Settings())
    seconds = {starts: 0.0 for starts in STARTS}
    for _ in range(repeat):
        for starts in STARTS:
            settings = with_starts(Settings(), starts)
            start = time.process_time()
            for candidate in candidates:
                evaluate(candidate, dataset, settings)
            seconds[starts] += time.process_time() - start
    one = seconds[STARTS[0]]
    lines = [f"Cost of {len(candidates)} Robonaut candidates, {repeat} rounds, one thread "
             f"(one start: {one / repeat:.1f} s a round):", "",
             "| starts | time / one start |", "|---|---|"]
    lines += [f"| {label(s)} | {seconds[s] / one:.2f} |" for s in STARTS]
    print("\n".join(lines), flush=True)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6, help="run seeds per candidate (default 6)")
    parser.add_argument("--repeat", type=int, default=2, help="rounds of the cost part (default 2)")
    parser.add_argument("--out", help="write the tables as markdown")
    args = parser.parse_args()
    with threadpool_limits(1):
        lines = spread(args.seeds) + [""] + cost(args.repeat)
    if args.out:
        with open(args.out, "w") as handle:
            handle.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
