"""The genome: what the engines evolve, and the variation operators the GA and NSGA-II share.

A genome is a tuple of option indices, one per gene: one bit per allowed group (the mask),
then one index per gene of evoskill.candidate.GENES that the space encodes (the state value
first: the range, then "auto"), each into the genome space's choices. Every genome decodes to
exactly one :class:`Candidate`, so the candidate's key also keys the genome.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evoskill.candidate import AUTO, GENES, Candidate, encoded, options

Genome = tuple[int, ...]


@dataclass(frozen=True)
class GenomeSpace:
    """[genome]: the candidates a search or a landscape may visit."""

    groups: tuple[str, ...] | None = None  # None: every group of the dataset
    states: tuple[int, int] = (3, 8)
    auto_states: bool = True
    topologies: tuple[str, ...] = ("ergodic", "left-right", "symmetric")
    drop_thresholds: tuple[float, ...] = (2.0,)
    drop_modes: tuple[str, ...] = ("harsh",)
    covariances: tuple[str, ...] = ("diag",)

    def state_values(self) -> tuple[int | str, ...]:
        """The state counts of the range, then "auto" if allowed."""
        low, high = self.states
        return tuple(range(low, high + 1)) + ((AUTO,) if self.auto_states else ())


class GenomeCodec:
    """Encoding of one genome space (its groups already resolved against the dataset)."""

    def __init__(self, space: GenomeSpace):
        if not space.groups:
            raise ValueError("the genome space has no groups")
        self.space = space
        self.n_groups = len(space.groups)
        self.genes = tuple(g for g in GENES if encoded(space, g))
        self.options = {g.name: options(space, g) for g in GENES}
        # genes left out of the genome have one value
        self.fixed = {g.name: self.options[g.name][0] for g in GENES if g not in self.genes}
        self.states = self.options["n_states"]
        self.sizes = (2,) * self.n_groups + tuple(len(self.options[g.name]) for g in self.genes)

    @property
    def state_gene(self) -> int:
        return self.n_groups + [g.name for g in self.genes].index("n_states")

    def decode(self, genome: Sequence[int]) -> Candidate:
        values = {g.name: self.options[g.name][i] for g, i in zip(self.genes, genome[self.n_groups:])}
        return Candidate(groups=tuple(g for g, bit in zip(self.space.groups, genome) if bit), **values, **self.fixed)

    def encode(self, candidate: Candidate) -> Genome:
        for name, value in self.fixed.items():
            if getattr(candidate, name) != value:
                raise ValueError(f"{candidate.key()}: the genome space allows only {name}={value}")
        return tuple(int(g in candidate.groups) for g in self.space.groups) + tuple(
            self.options[g.name].index(getattr(candidate, g.name)) for g in self.genes
        )

    def check(self, genome: Sequence[int]) -> Genome:
        """``genome`` as a tuple, or ValueError if it does not belong to this space."""
        genome = tuple(int(v) for v in genome)
        if len(genome) != len(self.sizes) or not all(0 <= v < n for v, n in zip(genome, self.sizes)):
            raise ValueError(f"genome {list(genome)} does not fit the genome space (option counts {list(self.sizes)})")
        if not any(genome[: self.n_groups]):
            raise ValueError(f"genome {list(genome)} selects no group")
        return genome

    def random(self, rng: np.random.Generator) -> Genome:
        """A random genome: the number of groups uniform in 1..n_groups, then which ones.

        Independent bits would make most subsets hold about half the groups (a binomial
        count), and the one-group subsets that often carry a skill would be rare in a first
        population: with 7 groups, 1 genome in 18 against 1 in 7 here. The other genes are
        uniform over their options.
        """
        mask = np.zeros(self.n_groups, dtype=int)
        size = int(rng.integers(1, self.n_groups + 1))
        mask[rng.choice(self.n_groups, size, replace=False)] = 1
        others = tuple(int(rng.integers(n)) for n in self.sizes[self.n_groups:])
        return tuple(mask.tolist()) + others

    def repair(self, genome: Sequence[int], rng: np.random.Generator) -> Genome:
        """An empty mask gets one group, chosen at random: every candidate selects a group."""
        genome = [int(v) for v in genome]
        if not any(genome[: self.n_groups]):
            genome[int(rng.integers(self.n_groups))] = 1
        return tuple(genome)

    def diversity(self, genomes: Sequence[Genome]) -> float:
        """Mean pairwise Hamming distance over the genes that can vary, as a fraction."""
        varying = [i for i, n in enumerate(self.sizes) if n > 1]
        if len(genomes) < 2 or not varying:
            return 0.0
        values = np.array(genomes)[:, varying]
        distances = (values[:, None, :] != values[None, :, :]).mean(axis=2)
        n = len(genomes)
        return float(distances.sum() / (n * (n - 1)))


def dump_entries(entries: Sequence[tuple[Genome, object]]) -> list:
    """(genome, fitness) pairs as JSON lists; the fitness is a number or a list of numbers."""
    return [[list(g), list(f) if isinstance(f, tuple) else f] for g, f in entries]


def load_entries(codec: GenomeCodec, entries: list) -> list[tuple[Genome, object]]:
    """The pairs of :func:`dump_entries`, genomes checked against the space."""
    return [(codec.check(g), tuple(f) if isinstance(f, list) else float(f)) for g, f in entries]


def crossover(a: Genome, b: Genome, rng: np.random.Generator) -> Genome:
    """Uniform crossover: each gene from either parent with probability 1/2."""
    take_a = rng.random(len(a)) < 0.5
    return tuple(x if keep else y for x, y, keep in zip(a, b, take_a))


def mutate(codec: GenomeCodec, genome: Genome, rng: np.random.Generator, rate: float) -> Genome:
    """Flip each mask bit with probability 1/n_groups; change each other gene with ``rate``.

    The state count moves by a bounded step of 1 or 2 inside its range (or jumps to or from
    "auto" with probability 1 / number of state values); the other genes are categorical and
    move to another option drawn uniformly.
    """
    genes = list(genome)
    for i in range(codec.n_groups):
        if rng.random() < 1.0 / codec.n_groups:
            genes[i] = 1 - genes[i]
    for i in range(codec.n_groups, len(genes)):
        n = codec.sizes[i]
        if n < 2 or rng.random() >= rate:
            continue
        if i == codec.state_gene:
            genes[i] = _mutate_states(codec, genes[i], rng)
        else:
            genes[i] = (genes[i] + 1 + int(rng.integers(n - 1))) % n
    return codec.repair(genes, rng)


def _mutate_states(codec: GenomeCodec, index: int, rng: np.random.Generator) -> int:
    numeric = [i for i, v in enumerate(codec.states) if v != AUTO]
    auto = [i for i, v in enumerate(codec.states) if v == AUTO]
    if auto and (index in auto or rng.random() < 1.0 / len(codec.states)):
        return int(rng.choice(numeric)) if index in auto else auto[0]
    step = int(rng.choice([-2, -1, 1, 2]))
    return int(np.clip(index + step, numeric[0], numeric[-1]))
