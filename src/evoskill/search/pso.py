"""Discrete particle swarm over the genome: geometric PSO (Moraglio, Di Chio & Poli 2007).

In Hamming space a particle cannot add a velocity to its position; geometric PSO replaces
the move x + w v + c1 r1 (p - x) + c2 r2 (g - x) by its geometric analogue: a three-parent
uniform crossover taking each gene from the particle itself, its personal best or the swarm's
best with probabilities proportional to the inertia, cognitive and social weights, followed
by mutation. The mask bits thus move as in a binary PSO, towards the bests, gene by gene.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evoskill.fitness import Score
from evoskill.search.engine import Engine
from evoskill.search.genome import Genome, GenomeCodec, dump_entries, load_entries, mutate

INERTIA, COGNITIVE, SOCIAL = 0.2, 0.3, 0.5
MUTATION = 0.1


class ParticleSwarm(Engine):
    """Geometric PSO: one particle per population member, each with its personal best."""

    def __init__(self, codec: GenomeCodec, population: int):
        super().__init__(codec, population)
        self.positions: list[Genome] = []
        self.personal_best: list[tuple[Genome, float]] = []
        self.swarm_best: tuple[Genome, float] | None = None

    @property
    def told(self) -> bool:
        return bool(self.positions)

    def tell(self, genomes: Sequence[Genome], scores: Sequence[Score]) -> None:
        self.positions = list(genomes)
        fitness = [s.fitness for s in scores]
        if not self.personal_best:
            self.personal_best = list(zip(self.positions, fitness))
        else:
            self.personal_best = [
                (g, f) if f > best[1] else best for g, f, best in zip(self.positions, fitness, self.personal_best)
            ]
        for entry in self.personal_best:
            if self.swarm_best is None or entry[1] > self.swarm_best[1]:
                self.swarm_best = entry

    def breed(self, rng: np.random.Generator) -> list[Genome]:
        weights = np.array([INERTIA, COGNITIVE, SOCIAL]) / (INERTIA + COGNITIVE + SOCIAL)
        moved = []
        for x, (p, _) in zip(self.positions, self.personal_best):
            parents = (x, p, self.swarm_best[0])
            source = rng.choice(3, size=len(x), p=weights)
            child = tuple(parents[s][i] for i, s in enumerate(source))
            moved.append(mutate(self.codec, child, rng, MUTATION))
        return moved

    def state(self) -> dict:
        return {
            "positions": [list(g) for g in self.positions],
            "personal_best": dump_entries(self.personal_best),
            "swarm_best": dump_entries([self.swarm_best])[0] if self.swarm_best else None,
        }

    def restore(self, state: dict) -> None:
        self.positions = [self.codec.check(g) for g in state["positions"]]
        self.personal_best = load_entries(self.codec, state["personal_best"])
        best = state["swarm_best"]
        self.swarm_best = load_entries(self.codec, [best])[0] if best else None
