"""The engine interface every search algorithm implements: ask / tell / state / restore.

An engine proposes genomes (``ask``), learns their scores (``tell``) and saves and restores
its memory as plain JSON values (``state`` / ``restore``) for the checkpoint. All randomness
comes from the generator passed to ``ask``: the run loop owns and checkpoints it. An engine
that has been told nothing yet proposes a random population.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from evoskill.fitness import Score
from evoskill.search.genome import Genome, GenomeCodec


class Engine(ABC):
    """A population-based search over one genome space."""

    def __init__(self, codec: GenomeCodec, population: int):
        self.codec, self.size = codec, population

    def ask(self, rng: np.random.Generator) -> list[Genome]:
        """The genomes to evaluate next: random ones before the first ``tell``."""
        if not self.told:
            return [self.codec.random(rng) for _ in range(self.size)]
        return self.breed(rng)

    @property
    @abstractmethod
    def told(self) -> bool:
        """Whether the engine has scores to breed from."""

    @abstractmethod
    def breed(self, rng: np.random.Generator) -> list[Genome]:
        """The next genomes, from what the engine was told."""

    @abstractmethod
    def tell(self, genomes: Sequence[Genome], scores: Sequence[Score]) -> None:
        """The scores of the genomes last asked for, in their order."""

    @abstractmethod
    def state(self) -> dict:
        """The engine's memory as JSON values."""

    @abstractmethod
    def restore(self, state: dict) -> None:
        """Load the memory ``state`` returned, genomes checked against the codec's space."""
