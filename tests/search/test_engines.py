import json

import numpy as np
import pytest

from evoskill.fitness import Score
from evoskill.search import GenomeSpace
from evoskill.search.ga import GeneticAlgorithm, best_distinct
from evoskill.search.genome import GenomeCodec
from evoskill.search.nsga2 import NSGA2, pareto_front
from evoskill.search.pso import ParticleSwarm

CODEC = GenomeCodec(GenomeSpace(groups=tuple("abcdef"), states=(2, 7), auto_states=False, topologies=("ergodic", "cyclic")))
TARGET = (1, 0, 1, 1, 0, 0, 3, 1, 0, 0)  # groups a, c, d; 5 states; cyclic


def toy_score(genome) -> Score:
    """Fitness = fraction of genes equal to TARGET's; two conflicting metrics for NSGA-II."""
    match = float(np.mean([x == t for x, t in zip(genome, TARGET)]))
    mask = sum(genome[:6]) / 6
    return Score(CODEC.decode(genome), match, {"x": match, "y": 1 - mask}, 3, 3, 0.0)


ENGINES = {
    "ga": lambda: GeneticAlgorithm(CODEC, 12),
    "pso": lambda: ParticleSwarm(CODEC, 12),
    "nsga2": lambda: NSGA2(CODEC, 12, ["x", "y"]),
}


def run(engine, rng, generations, population=None):
    population = population or engine.ask(rng)
    for _ in range(generations):
        engine.tell(population, [toy_score(g) for g in population])
        population = engine.ask(rng)
    return population


@pytest.mark.parametrize("name", sorted(ENGINES))
def test_engines_climb_towards_the_target(name):
    rng = np.random.default_rng(0)
    engine = ENGINES[name]()
    first = engine.ask(rng)
    last = run(engine, rng, 25, first)
    assert len(last) == 12 and all(CODEC.check(g) == g for g in last)
    assert max(toy_score(g).fitness for g in last) > max(toy_score(g).fitness for g in first)
    if name == "ga":
        assert engine.hall_of_fame[0][0] == TARGET


@pytest.mark.parametrize("name", sorted(ENGINES))
def test_an_engine_restored_from_json_continues_identically(name):
    rng = np.random.default_rng(5)
    engine = ENGINES[name]()
    population = run(engine, rng, 3)
    saved = json.loads(json.dumps({"engine": engine.state(), "rng": rng.bit_generator.state}))

    expected = run(engine, rng, 4, population)
    restored, rng2 = ENGINES[name](), np.random.default_rng()
    restored.restore(saved["engine"])
    rng2.bit_generator.state = saved["rng"]
    assert run(restored, rng2, 4, population) == expected


def test_the_hall_of_fame_keeps_the_best_distinct_genomes_in_a_fixed_order():
    a, b, c = (1, 0), (0, 1), (1, 1)
    assert best_distinct([(b, 0.5), (a, 0.9), (a, 0.9), (c, 0.5)], 2) == [(a, 0.9), (b, 0.5)]


def test_nsga2_survivors_are_the_non_dominated_first():
    engine = NSGA2(CODEC, 4, ["x", "y"])
    rng = np.random.default_rng(1)
    population = [CODEC.random(rng) for _ in range(10)]
    front = pareto_front([toy_score(g) for g in population], ["x", "y"])
    assert 1 <= len(front) < 4
    engine.tell(population, [toy_score(g) for g in population])
    survivors = [g for g, _ in engine.parents]
    assert len(survivors) == 4
    assert {CODEC.encode(s.candidate) for s in front} <= set(survivors)


def test_the_pareto_front_drops_dominated_and_failed_candidates():
    def score(x, y, failure=None):
        return Score(CODEC.decode((1, 0, 0, 0, 0, 0, 0, 0, 0, 0)), 0.0, {"x": x, "y": y}, 3, 3, 0.0, failure)

    scores = [score(0.9, 0.1), score(0.5, 0.5), score(0.4, 0.4), score(0.1, 0.9), score(1.0, 1.0, "degenerate")]
    front = pareto_front(scores, ["x", "y"])
    assert front == [scores[0], scores[1], scores[3]]


def test_every_registered_engine_starts_from_the_same_random_population():
    from evoskill.search.algorithms import ALGORITHMS
    from evoskill.search.engine import Engine

    assert [n for n, a in ALGORITHMS.items() if a.multi_objective] == ["nsga2"]
    expected = [CODEC.random(rng) for rng in [np.random.default_rng(5)] for _ in range(8)]
    for algorithm in ALGORITHMS.values():
        engine = algorithm.make(CODEC, 8, ["consistency", "occupancy"])
        assert isinstance(engine, Engine) and not engine.told
        assert engine.ask(np.random.default_rng(5)) == expected
