"""NSGA-II over the metric vector (Deb et al. 2002), with DEAP's non-dominated sorting.

The objectives are the scorer's metrics that carry weight, all maximised; a failed
candidate scores 0 on every one. Parents are chosen by binary tournament on (front rank,
crowding distance); survivors by DEAP's ``selNSGA2`` over parents and offspring.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from deap import base, tools
from deap.tools.emo import assignCrowdingDist

from evoskill.fitness import Score
from evoskill.search.engine import Engine
from evoskill.search.genome import Genome, GenomeCodec, crossover, dump_entries, load_entries, mutate

CROSSOVER = 0.9
MUTATION = 0.2

Entry = tuple[Genome, tuple[float, ...]]


def objective_vector(score: Score, objectives: Sequence[str]) -> tuple[float, ...]:
    if not score.ok:
        return (0.0,) * len(objectives)
    values = (score.metrics.get(m, 0.0) for m in objectives)
    return tuple(float(v) if math.isfinite(v) else 0.0 for v in values)


class _Individual:
    def __init__(self, fitness: base.Fitness, item):
        self.fitness, self.item = fitness, item


def _individuals(vectors: Sequence[tuple[float, ...]], items: Sequence) -> list[_Individual]:
    """DEAP needs objects with a ``fitness``; ``item`` carries what the caller wants back."""
    weights = (1.0,) * (len(vectors[0]) if vectors else 0)
    fitness = type("Objectives", (base.Fitness,), {"weights": weights})
    return [_Individual(fitness(v), item) for v, item in zip(vectors, items)]


def pareto_front(scores: Sequence[Score], objectives: Sequence[str]) -> list[Score]:
    """The scored candidates no other one dominates, in the order given."""
    scored = [s for s in scores if s.ok]
    if not scored:
        return []
    front = tools.sortNondominated(
        _individuals([objective_vector(s, objectives) for s in scored], scored), len(scored), first_front_only=True
    )[0]
    chosen = {id(ind.item) for ind in front}
    return [s for s in scored if id(s) in chosen]


class NSGA2(Engine):
    """NSGA-II: the parents are the survivors of ``selNSGA2`` over parents and offspring."""

    def __init__(self, codec: GenomeCodec, population: int, objectives: Sequence[str]):
        super().__init__(codec, population)
        self.objectives = tuple(objectives)
        self.parents: list[Entry] = []

    @property
    def told(self) -> bool:
        return bool(self.parents)

    def tell(self, genomes: Sequence[Genome], scores: Sequence[Score]) -> None:
        # evaluate is deterministic: a genome seen twice adds nothing to the pool
        pool = dict(self.parents)
        for genome, score in zip(genomes, scores):
            pool.setdefault(genome, objective_vector(score, self.objectives))
        entries = list(pool.items())
        survivors = tools.selNSGA2(_individuals([v for _, v in entries], entries), self.size)
        self.parents = [ind.item for ind in survivors]

    def breed(self, rng: np.random.Generator) -> list[Genome]:
        ranked = _individuals([v for _, v in self.parents], self.parents)
        for rank, front in enumerate(tools.sortNondominated(ranked, len(ranked))):
            assignCrowdingDist(front)
            for ind in front:
                ind.rank = rank
        children = []
        while len(children) < self.size:
            a, b = self._tournament(ranked, rng), self._tournament(ranked, rng)
            child = crossover(a, b, rng) if rng.random() < CROSSOVER else a
            children.append(mutate(self.codec, child, rng, MUTATION))
        return children

    @staticmethod
    def _tournament(ranked: list[_Individual], rng: np.random.Generator) -> Genome:
        """Binary tournament on (front rank, crowding distance), ties to the first drawn.

        DEAP's selTournamentDCD makes the same comparison but draws with Python's global
        ``random`` (not checkpointed, so a resumed run would differ) and needs a population
        that is a multiple of 4; the draws here come from the run's generator.
        """
        a, b = (ranked[i] for i in rng.integers(len(ranked), size=2))
        better_b = (b.rank, -b.fitness.crowding_dist) < (a.rank, -a.fitness.crowding_dist)
        return (b if better_b else a).item[0]

    def state(self) -> dict:
        return {"parents": dump_entries(self.parents)}

    def restore(self, state: dict) -> None:
        self.parents = load_entries(self.codec, state["parents"])
