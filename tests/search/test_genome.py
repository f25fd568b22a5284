import numpy as np
import pytest

from evoskill.fitness import AUTO, Candidate
from evoskill.search import GenomeSpace
from evoskill.search.genome import GenomeCodec, crossover, mutate

SPACE = GenomeSpace(
    groups=("a", "b", "c", "d"), states=(3, 6), auto_states=True,
    topologies=("ergodic", "left-right", "cyclic"), drop_thresholds=(1.0, 2.0), drop_modes=("harsh",),
)
CODEC = GenomeCodec(SPACE)


def test_a_genome_decodes_to_its_candidate_and_back():
    genome = (1, 0, 1, 0, 4, 2, 1, 0)
    candidate = CODEC.decode(genome)
    assert candidate == Candidate(("a", "c"), AUTO, "cyclic", 2.0, "harsh")
    assert CODEC.encode(candidate) == genome
    assert CODEC.sizes == (2, 2, 2, 2, 5, 3, 2, 1)


def test_random_genomes_fit_the_space_and_select_a_group():
    rng = np.random.default_rng(0)
    genomes = [CODEC.random(rng) for _ in range(300)]
    assert all(CODEC.check(g) == g for g in genomes)
    assert {g[4] for g in genomes} == set(range(5)) and {g[5] for g in genomes} == {0, 1, 2}



def test_random_genomes_draw_every_subset_size_alike():
    rng = np.random.default_rng(1)
    sizes = np.array([sum(CODEC.random(rng)[:4]) for _ in range(4000)])
    shares = np.bincount(sizes, minlength=5)[1:] / sizes.size
    # uniform over 1..4 groups; independent bits would give 4/15, 6/15, 4/15, 1/15
    np.testing.assert_allclose(shares, 0.25, atol=0.03)

def test_check_refuses_genomes_outside_the_space():
    for bad in [(1, 0, 0, 0, 5, 0, 0, 0), (0, 0, 0, 0, 1, 0, 0, 0), (1, 0, 0, 1, 0), (1, 0, 0, 0, 0, 0, 0, -1)]:
        with pytest.raises(ValueError):
            CODEC.check(bad)


def test_repair_gives_an_empty_mask_one_group():
    repaired = CODEC.repair((0, 0, 0, 0, 1, 1, 0, 0), np.random.default_rng(1))
    assert sum(repaired[:4]) == 1 and repaired[4:] == (1, 1, 0, 0)


def test_mutation_stays_in_bounds_and_moves_states_by_small_steps():
    rng = np.random.default_rng(2)
    start = (1, 1, 0, 0, 0, 0, 0, 0)  # 3 states
    moves = {mutate(CODEC, start, rng, rate=1.0)[4] for _ in range(400)}
    assert moves <= {0, 1, 2, 4} and {1, 2, 4} <= moves  # +1, +2 or auto; never +3 at once
    from_auto = {mutate(CODEC, (1, 0, 0, 0, 4, 0, 0, 0), rng, rate=1.0)[4] for _ in range(200)}
    assert from_auto == {0, 1, 2, 3}
    assert all(CODEC.check(mutate(CODEC, CODEC.random(rng), rng, 0.5)) for _ in range(300))
    topologies = {mutate(CODEC, start, rng, rate=1.0)[5] for _ in range(100)}
    assert topologies == {1, 2}  # a categorical gene always moves to another option


def test_uniform_crossover_takes_every_gene_from_a_parent():
    rng = np.random.default_rng(3)
    a, b = (1, 1, 1, 1, 0, 0, 0, 0), (0, 0, 0, 0, 3, 2, 1, 0)
    children = [crossover(a, b, rng) for _ in range(200)]
    assert all(all(x in (p, q) for x, p, q in zip(c, a, b)) for c in children)
    assert len(set(children)) > 50


def test_diversity_is_the_mean_pairwise_hamming_fraction():
    same = [(1, 0, 0, 0, 0, 0, 0, 0)] * 3
    assert CODEC.diversity(same) == 0.0
    apart = [(1, 0, 1, 0, 0, 0, 0, 0), (0, 1, 0, 1, 1, 1, 1, 0)]
    assert CODEC.diversity(apart) == pytest.approx(1.0)  # the constant drop-mode gene is left out
