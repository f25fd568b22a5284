"""Genetic algorithm: tournament selection, uniform crossover, bounded mutation, elitism.

Each generation keeps the hall of fame (the best distinct genomes seen so far) and fills the
rest of the population with children of tournament-selected parents.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evoskill.fitness import Score
from evoskill.search.engine import Engine
from evoskill.search.genome import Genome, GenomeCodec, crossover, dump_entries, load_entries, mutate

TOURNAMENT = 3
CROSSOVER = 0.9
MUTATION = 0.2  # per non-mask gene; mask bits flip with 1 / number of groups


class GeneticAlgorithm(Engine):
    """Generational GA with a hall of fame of the ``population // 10`` best distinct genomes."""

    def __init__(self, codec: GenomeCodec, population: int):
        super().__init__(codec, population)
        self.elite = max(1, population // 10)
        self.population: list[tuple[Genome, float]] = []
        self.hall_of_fame: list[tuple[Genome, float]] = []

    @property
    def told(self) -> bool:
        return bool(self.population)

    def tell(self, genomes: Sequence[Genome], scores: Sequence[Score]) -> None:
        self.population = [(g, s.fitness) for g, s in zip(genomes, scores)]
        self.hall_of_fame = best_distinct(self.hall_of_fame + self.population, self.elite)

    def breed(self, rng: np.random.Generator) -> list[Genome]:
        children = [g for g, _ in self.hall_of_fame]
        while len(children) < self.size:
            a, b = self._tournament(rng), self._tournament(rng)
            child = crossover(a, b, rng) if rng.random() < CROSSOVER else a
            children.append(mutate(self.codec, child, rng, MUTATION))
        return children

    def _tournament(self, rng: np.random.Generator) -> Genome:
        entrants = [self.population[i] for i in rng.integers(len(self.population), size=TOURNAMENT)]
        return max(entrants, key=lambda entry: entry[1])[0]  # ties: the first drawn

    def state(self) -> dict:
        return {"population": dump_entries(self.population), "hall_of_fame": dump_entries(self.hall_of_fame)}

    def restore(self, state: dict) -> None:
        self.population = load_entries(self.codec, state["population"])
        self.hall_of_fame = load_entries(self.codec, state["hall_of_fame"])


def best_distinct(entries: Sequence[tuple[Genome, float]], k: int) -> list[tuple[Genome, float]]:
    """The ``k`` best distinct genomes; ties in genome order, so the choice is reproducible."""
    chosen: dict[Genome, float] = {}
    for genome, fitness in sorted(entries, key=lambda e: (-e[1], e[0])):
        if len(chosen) == k:
            break
        chosen.setdefault(genome, fitness)
    return list(chosen.items())

