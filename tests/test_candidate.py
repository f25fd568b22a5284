"""The candidate module owns the field list: key, genome, grid, CSV rows and JSON, with the covariance gene."""

import json

import numpy as np
import pytest

from evoskill import fitness
from evoskill.automaton import Automaton, build
from evoskill.candidate import CANDIDATE_COLUMNS, GENES, Candidate, from_row, to_row
from evoskill.data import Dataset, load_dataset
from evoskill.errors import AutomatonError
from evoskill.fitness import Settings, candidate_seed, segment
from evoskill.search import GenomeSpace
from evoskill.search.genome import GenomeCodec, mutate
from evoskill.search.landscape import candidate_at, grid, grid_size

SPACE = GenomeSpace(groups=("a", "b", "c"), states=(3, 4), auto_states=False, topologies=("ergodic", "cyclic"))
BOTH = GenomeSpace(**{**SPACE.__dict__, "covariances": ("diag", "full")})


@pytest.fixture(scope="module")
def tiny_robonaut() -> Dataset:
    full = load_dataset("builtin:robonaut")
    keep = [r for r in full.recordings if r.location <= 2 and r.repetition <= 2]
    return Dataset(full.name, full.groups, keep, full.preprocess, full.metadata)


def test_keys_of_the_original_genes_are_unchanged_and_a_default_covariance_is_left_out():
    default = Candidate(("SF", "SM", "T"), 6, "ergodic", 2.0, "harsh")
    assert default.key() == "SF+SM+T|states=6|topology=ergodic|drop=2/harsh"
    assert Candidate(("SF",), "auto", "symmetric", 1.5, "soft", "diag").key() == "SF|states=auto|topology=symmetric|drop=1.5/soft"
    full = Candidate(("SF", "SM", "T"), 6, "ergodic", covariance="full")
    assert full.key() == "SF+SM+T|states=6|topology=ergodic|drop=2/harsh|covariance=full"
    assert candidate_seed(0, full) != candidate_seed(0, default)


def test_every_candidate_field_but_groups_is_a_gene():
    assert [g.name for g in GENES] == ["n_states", "topology", "drop_threshold", "drop_mode", "covariance"]
    assert CANDIDATE_COLUMNS == ("key", "groups", "n_groups", "states", "topology", "drop_threshold", "drop_mode", "covariance")


def test_csv_rows_round_trip_and_rows_without_a_covariance_column_read_as_diag():
    candidate = Candidate(("a", "c"), "auto", "cyclic", 1.5, "soft", "full")
    row = to_row(candidate)
    assert row["covariance"] == "full" and row["drop_threshold"] == "1.5" and row["states"] == "auto"
    assert from_row(row) == candidate
    old = {k: v for k, v in to_row(Candidate(("a",), 3)).items() if k != "covariance"}
    assert from_row(old) == Candidate(("a",), 3)


def test_a_single_covariance_is_not_in_the_genome_and_two_are_evolved():
    codec, both = GenomeCodec(SPACE), GenomeCodec(BOTH)
    assert codec.sizes == (2, 2, 2, 2, 2, 1, 1)  # mask, states, topology, threshold, mode: as before
    assert both.sizes == codec.sizes + (2,)
    assert both.decode((1, 0, 1, 1, 0, 0, 0, 1)) == Candidate(("a", "c"), 4, "ergodic", covariance="full")
    assert both.encode(Candidate(("b",), 3, "cyclic", covariance="full")) == (0, 1, 0, 0, 1, 0, 0, 1)
    with pytest.raises(ValueError, match="allows only covariance=diag"):
        codec.encode(Candidate(("b",), 3, "cyclic", covariance="full"))
    rng = np.random.default_rng(0)
    values = {both.decode(mutate(both, both.random(rng), rng, 0.5)).covariance for _ in range(50)}
    assert values == {"diag", "full"}


def test_the_grid_enumerates_covariances_fastest():
    assert grid_size(BOTH) == 2 * grid_size(SPACE) == 2 * 7 * 2 * 2
    assert [candidate_at(BOTH, i).covariance for i in range(4)] == ["diag", "full", "diag", "full"]
    assert [c.key() for c in grid(SPACE)] == [c.key() for c in grid(BOTH) if c.covariance == "diag"]


def test_the_covariance_reaches_the_hmm_the_heldout_baseline_and_the_automaton(tiny_robonaut, tmp_path, monkeypatch):
    candidate = Candidate(("SF", "SM"), 3, "ergodic", covariance="full")
    seg = segment(candidate, tiny_robonaut, Settings())
    d = seg.features.X.shape[1]
    assert seg.model.covariance == "full" and seg.model.covars_.shape == (3, d, d)
    baselines = []
    gaussian = fitness.gaussian_fit
    monkeypatch.setattr(fitness, "gaussian_fit", lambda *a: baselines.append(a[1]) or gaussian(*a))
    automaton = build(candidate, tiny_robonaut, Settings())
    assert baselines and set(baselines) == {"full"}  # the held-out Gaussian has the HMM's covariance type
    automaton.save(tmp_path / "a.json")
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["candidate"]["covariance"] == "full" and doc["hmm"]["covariance"] == "full"
    assert Automaton.load(tmp_path / "a.json").candidate == candidate

    # a file written before the gene existed has no candidate.covariance: the model's is taken
    del doc["candidate"]["covariance"]
    (tmp_path / "old.json").write_text(json.dumps(doc))
    assert Automaton.load(tmp_path / "old.json").candidate == candidate
    doc["candidate"]["covariance"] = "diag"
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(AutomatonError, match="candidate.covariance is 'diag', but hmm.covariance is 'full'"):
        Automaton.load(tmp_path / "bad.json")


def test_a_run_folder_from_before_the_covariance_column_keeps_its_header(tmp_path):
    from evoskill.fitness import Score
    from evoskill.search.fidelity import Evaluation
    from evoskill.search.store import EVALUATION_COLUMNS, RunFolder

    search = tmp_path / "s.toml"
    search.write_text('dataset = "builtin:robonaut"\n')
    folder = RunFolder.create(tmp_path / "run", search, {"name": "run"})
    old_header = [c for c in EVALUATION_COLUMNS if c != "covariance"]
    folder.evaluations_file.write_text(",".join(old_header) + "\n")  # as an older evoskill wrote it
    score = Score(Candidate(("SF",), 3), 0.5, {"symmetry": 0.25}, 3, 4, 1.0)
    extent = folder.append_evaluations(2, [Evaluation(score)])
    lines = folder.evaluations_file.read_text().splitlines()
    assert lines[0] == ",".join(old_header) and len(lines[1].split(",")) == len(old_header)
    [(generation, again)] = folder.read_evaluations(extent)
    assert generation == 2 and again.score.candidate == score.candidate and again.score.metrics == score.metrics
