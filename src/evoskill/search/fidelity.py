"""Multi-fidelity evaluation: every new candidate is scored cheaply, only the promising ones fully.

The cheap evaluation is ``fitness.evaluate`` with the HMM's Baum-Welch iterations cut to
``[search] cheap_max_iter`` (in the segmentation fit and in the held-out fold alike), so it is
as pure as the full one. Within each generation's batch of new candidates, successive halving
promotes to the full evaluation the best ``keep_fraction`` by cheap fitness, and every candidate
whose cheap fitness beats the cheap fitness of the run's best so far; the others are pruned.
The rule reads only the batch and stored evaluations, so a resumed run decides as the
uninterrupted run did.

A pruned candidate is told to the engine as a failed one is (fitness 0, no metrics): the
engine compares full scores only. Its cheap fitness is kept apart (``cheap_fitness``), it never
becomes the run's best, and it is not evaluated again when it is proposed again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from evoskill.fitness import Score, Settings

FULL, PRUNED = "full", "pruned"
FIDELITIES = (FULL, PRUNED)


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of a run: a row of evaluations.csv."""

    score: Score  # what the engine is told: the full score, or for a pruned candidate fitness 0 and no metrics
    fidelity: str = FULL
    cheap_fitness: float | None = None  # None when the run does not prune

    @property
    def full(self) -> bool:
        return self.fidelity == FULL


def cheap_settings(settings: Settings, max_iter: int) -> Settings:
    """The settings of the cheap evaluation: Baum-Welch stops after ``max_iter`` iterations."""
    return replace(settings, hmm={**settings.hmm, "max_iter": max_iter})


def promoted(cheap: Sequence[Score], keep_fraction: float, bar: float | None) -> list[bool]:
    """Which cheaply scored candidates get the full evaluation.

    The best ``ceil(keep_fraction * len(cheap))`` by cheap fitness (ties to the smaller key),
    and any scored one whose cheap fitness beats ``bar`` (the cheap fitness of the run's best;
    None before there is one).
    """
    order = sorted(range(len(cheap)), key=lambda i: (-cheap[i].fitness, cheap[i].candidate.key()))
    kept = set(order[:math.ceil(keep_fraction * len(cheap))])
    return [i in kept or (bar is not None and s.ok and s.fitness > bar) for i, s in enumerate(cheap)]


def pruned(cheap: Score) -> Evaluation:
    """The evaluation of a candidate the full evaluation skipped."""
    return Evaluation(replace(cheap, fitness=0.0, metrics={}), PRUNED, cheap.fitness)
