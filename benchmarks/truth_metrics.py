"""What the reference labels themselves score on the sequence metrics of the fitness.

The labels of a dataset, taken as a QS sequence per recording, are what a perfect segmentation
would decode. Their transition sparsity, consistency, common start and recording independence
(``evoskill.qs``) bound what any candidate that finds the truth can score on those four
metrics, whatever its fit. A truth that scores low on one of them is charged by the scorer's
priors (repetitions of one skill agree, begin alike and do not tell recordings apart), and a
coarser model that merges its variants then has the head start. The likelihood, the
determinacy, the merge test and the selection coherence need a fitted model and are left out.

Runs on the shipped real sets and on every task of the suite (``suite.toml``):

    python benchmarks/truth_metrics.py [--out FILE.md]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np

from bench_science import SUITE
from evoskill.data import load_dataset
from evoskill.data.tasks import load_suite, make_task
from evoskill.fitness import Settings, min_dwell_samples
from evoskill.qs import FLOOR, common_start, consistency, recording_independence, transition_sparsity

REAL = ("builtin:robonaut", "builtin:wiping-circular", "builtin:mocap6")
COLUMNS = ("transition sparsity", "consistency", "common start", "recording independence")


def truth_scores(dataset) -> tuple[int, list[float]]:
    """(true states, the four metrics) of the dataset's labels."""
    labels = [recording.labels for recording in dataset.recordings]
    values = np.unique(np.concatenate(labels))
    sequences = [np.searchsorted(values, sequence) for sequence in labels]
    min_dwell = min_dwell_samples(dataset, Settings())
    return values.size, [transition_sparsity(sequences, values.size, min_dwell),
                         consistency(sequences, min_dwell), common_start(sequences, min_dwell),
                         recording_independence(sequences)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="also write the table here (markdown)")
    args = parser.parse_args()
    datasets = [(name, load_dataset(name)) for name in REAL]
    datasets += [(name, make_task(spec, seed)[0]) for name, (spec, seed) in load_suite(SUITE).items()]
    lines = ["| data | true states | recordings | " + " | ".join(COLUMNS) + " | geometric mean |",
             "|---" * (len(COLUMNS) + 4) + "|"]
    for name, dataset in datasets:
        n_states, scores = truth_scores(dataset)
        mean = statistics.geometric_mean(max(s, FLOOR) for s in scores)
        lines.append(f"| {name} | {n_states} | {len(dataset.recordings)} | "
                     + " | ".join(f"{s:.3f}" for s in scores) + f" | {mean:.3f} |")
    table = "\n".join(lines) + "\n"
    print(table, end="")
    if args.out:
        args.out.write_text(table, encoding="utf-8")


if __name__ == "__main__":
    main()
