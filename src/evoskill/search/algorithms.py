"""The registry of search algorithms: ``[search] algorithm`` names one of :data:`ALGORITHMS`.

Each entry says how to build the engine and whether it optimises the metric vector
(multi-objective: the run keeps a Pareto front) or the fitness. To add an engine: a subclass
of :class:`evoskill.search.engine.Engine` and an entry here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from evoskill.search.engine import Engine
from evoskill.search.ga import GeneticAlgorithm
from evoskill.search.genome import GenomeCodec
from evoskill.search.nsga2 import NSGA2
from evoskill.search.pso import ParticleSwarm


@dataclass(frozen=True)
class Algorithm:
    make: Callable[[GenomeCodec, int, Sequence[str]], Engine]  # (codec, population, objectives)
    multi_objective: bool = False


ALGORITHMS = {
    "ga": Algorithm(lambda codec, size, objectives: GeneticAlgorithm(codec, size)),
    "pso": Algorithm(lambda codec, size, objectives: ParticleSwarm(codec, size)),
    "nsga2": Algorithm(NSGA2, multi_objective=True),
}
