"""The exhaustive engine: every candidate of a genome space (or a seeded sample of them), evaluated.

The grid is every non-empty subset of the allowed groups x the values of every gene
(evoskill.candidate.GENES: state values, topologies, drop thresholds, drop modes, covariance
types). Grid point ``i`` is decoded from ``i`` as a mixed-radix number, so a sample is drawn
from the indices without building the grid. Evaluations run in parallel
(evoskill.search.parallel); ``evaluate`` is pure, so the table does not depend on the number
of workers.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from evoskill.atomic import write_atomic
from evoskill.candidate import CANDIDATE_COLUMNS as CANDIDATE_FIELDS
from evoskill.candidate import GENES, Candidate, options, to_row
from evoskill.data import Dataset
from evoskill.fitness import DEFAULT_WEIGHTS, Score, Settings
from evoskill.search.config import SearchSpec
from evoskill.search.genome import GenomeSpace
from evoskill.search.parallel import Evaluator, Progress

CANDIDATE_COLUMNS = (*CANDIDATE_FIELDS, "fitness")
RESULT_COLUMNS = ("fitted_states", "rca_clusters", "seconds", "failure")


# -- the grid ---------------------------------------------------------------------------
def grid_size(space: GenomeSpace) -> int:
    return (2 ** len(space.groups) - 1) * math.prod(len(options(space, g)) for g in GENES)


def candidate_at(space: GenomeSpace, index: int) -> Candidate:
    """Grid point ``index`` (0 <= index < grid_size): the group subset varies slowest."""
    if not 0 <= index < grid_size(space):
        raise IndexError(f"grid index {index} outside [0, {grid_size(space)})")
    values = {}
    for gene in reversed(GENES):
        choices = options(space, gene)
        index, position = divmod(index, len(choices))
        values[gene.name] = choices[position]
    mask = index + 1  # the subsets are the masks 1 .. 2**n - 1
    return Candidate(groups=tuple(g for bit, g in enumerate(space.groups) if mask >> bit & 1), **values)


def grid(space: GenomeSpace, sample: int | None = None, seed: int = 0) -> list[Candidate]:
    """The whole grid, or ``sample`` distinct points of it drawn with ``seed`` (in grid order)."""
    size = grid_size(space)
    if sample is None or sample >= size:
        indices = range(size)
    else:
        indices = np.sort(np.random.default_rng(seed).choice(size, size=sample, replace=False))
    return [candidate_at(space, int(i)) for i in indices]


# -- evaluation -------------------------------------------------------------------------
def evaluate_all(
    candidates: Sequence[Candidate],
    dataset: Dataset,
    settings: Settings,
    workers: int,
    progress: Progress | None = None,
) -> list[Score]:
    """Scores of ``candidates`` in their order; ``progress(done, total, score)`` after each one."""
    with Evaluator(dataset, settings, workers) as evaluator:
        return evaluator.map(candidates, progress)


def run(spec: SearchSpec, dataset: Dataset, progress: Progress | None = None) -> list[Score]:
    """Evaluate the spec's landscape (its sample, if it asks for one); best first."""
    candidates = grid(spec.landscape_space(), spec.landscape.sample, spec.seed)
    return ranked(evaluate_all(candidates, dataset, spec.settings(), spec.workers, progress))


def ranked(scores: Sequence[Score]) -> list[Score]:
    """Best fitness first; ties in candidate-key order, so the table is reproducible."""
    return sorted(scores, key=lambda s: (-s.fitness, s.candidate.key()))


# -- output -----------------------------------------------------------------------------
def default_output(spec: SearchSpec) -> Path:
    return Path("results") / spec.name / "landscape.csv"


def metric_names(scores: Sequence[Score]) -> list[str]:
    """The scorer's metrics in their usual order, then any others the scores carry."""
    names = list(DEFAULT_WEIGHTS)
    for score in scores:
        names += [m for m in score.metrics if m not in names]
    return names


def table_rows(scores: Sequence[Score], metrics: Sequence[str] | None = None) -> tuple[list[str], list[list[str]]]:
    """Header and text cells of the landscape table (floats in their exact shortest form).

    ``metrics`` fixes the metric columns (default: :func:`metric_names` of the scores).
    """
    metrics = metric_names(scores) if metrics is None else list(metrics)
    rows = []
    for s in scores:
        cells = to_row(s.candidate)
        rows.append(
            [cells[c] for c in CANDIDATE_FIELDS] + [repr(s.fitness)]
            + [repr(s.metrics[m]) if m in s.metrics else "" for m in metrics]
            + [_text(s.n_states), _text(s.n_clusters), f"{s.seconds:.3f}", s.failure or ""]
        )
    return [*CANDIDATE_COLUMNS, *metrics, *RESULT_COLUMNS], rows


def write_csv(scores: Sequence[Score], path: Path) -> None:
    """The table as CSV, written atomically (no half-written table survives a crash)."""
    header, rows = table_rows(scores)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    write_atomic(path, buffer.getvalue())


def format_top(scores: Sequence[Score], n: int) -> str:
    """The first ``n`` scores as an aligned text table.

    Genes added after the first release get a column only when a shown score leaves their default.
    """
    metrics = metric_names(scores[:n])
    later = [g for g in GENES if not g.keyed and any(getattr(s.candidate, g.name) != g.default for s in scores[:n])]
    header = ["rank", "fitness", "groups", "states", "fitted", "topology", "drop", *(g.column for g in later),
              *(_short(m) for m in metrics), "failure"]
    lines = [header]
    for rank, s in enumerate(scores[:n], start=1):
        c = s.candidate
        lines.append(
            [str(rank), f"{s.fitness:.4f}", "+".join(c.groups), str(c.n_states), _text(s.n_states),
             c.topology, f"{c.drop_threshold:g}/{c.drop_mode}", *(str(getattr(c, g.name)) for g in later)]
            + [f"{s.metrics[m]:.3f}" if m in s.metrics else "-" for m in metrics]
            + [s.failure or ""]
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    first_metric = 7 + len(later)
    numeric = {0, 1, 3, 4, *range(first_metric, first_metric + len(metrics))}
    return "\n".join(
        "  ".join(cell.rjust(w) if i in numeric else cell.ljust(w) for i, (cell, w) in enumerate(zip(line, widths))).rstrip()
        for line in lines
    )


def _short(metric: str) -> str:
    """A column header: the metric's last word (transition_sparsity -> sparsity)."""
    return metric.rsplit("_", 1)[-1]


def _text(value) -> str:
    return "" if value is None else str(value)
