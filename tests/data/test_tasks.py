"""The simulated task suite: shapes, determinism, redundant groups, distractors, the suite file."""

import importlib.util
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import assert_same_dataset

from evoskill.cli import main
from evoskill.data import load_dataset
from evoskill.data.tasks import (
    DISTRACTOR_KINDS, SHAPES, TaskSpec, Truth, load_suite, make_task, spec_from_dict, state_codes,
)
from evoskill.errors import DatasetError, DatasetWarning

SUITE = Path(__file__).parents[2] / "benchmarks" / "suite.toml"
SMALL = TaskSpec(name="small", states=4, recordings=4, samples=400, channels=(2, 3))
EVERY_DISTRACTOR = replace(SMALL, informative=2, redundant=1, distractors=DISTRACTOR_KINDS)


def collapse(labels: np.ndarray) -> list[int]:
    keep = np.concatenate([[True], labels[1:] != labels[:-1]])
    return labels[keep].tolist()


def group(dataset, name: str) -> list[np.ndarray]:
    return dataset.arrays([name])


def canonical_correlations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    qa = np.linalg.qr(a - a.mean(axis=0))[0]
    qb = np.linalg.qr(b - b.mean(axis=0))[0]
    return np.linalg.svd(qa.T @ qb, compute_uv=False)


def test_chain_visits_the_states_in_order():
    dataset, truth = make_task(replace(SMALL, shape="chain", states=5), seed=1)
    for recording in dataset.recordings:
        assert collapse(recording.labels) == [1, 2, 3, 4, 5]
    assert truth.n_states == 5 and truth.shape == "chain"


def test_cycle_repeats_the_states_several_times_per_recording():
    dataset, truth = make_task(replace(SMALL, shape="cycle", states=3, loops=(2, 4), samples=600), seed=2)
    loops = []
    for recording, sequence in zip(dataset.recordings, truth.sequences):
        visited = collapse(recording.labels)
        assert visited == sequence and len(visited) % 3 == 0
        assert visited == [1, 2, 3] * (len(visited) // 3)
        loops.append(len(visited) // 3)
    assert min(loops) >= 2 and max(loops) <= 4


def test_mirrored_reads_one_to_k_and_back():
    dataset, _ = make_task(replace(SMALL, shape="mirrored", states=4), seed=3)
    for recording in dataset.recordings:
        assert collapse(recording.labels) == [1, 2, 3, 4, 3, 2, 1]


def test_branching_takes_one_of_two_disjoint_paths():
    dataset, truth = make_task(replace(SMALL, shape="branching", states=6, recordings=6), seed=4)
    paths = {tuple(collapse(r.labels)) for r in dataset.recordings}
    assert paths == {(1, 2, 3, 6), (1, 4, 5, 6)}
    assert {tuple(s) for s in truth.sequences} == paths


def test_same_seed_same_task_other_seed_other_task():
    dataset, truth = make_task(EVERY_DISTRACTOR, seed=5)
    again, truth_again = make_task(EVERY_DISTRACTOR, seed=5)
    assert_same_dataset(dataset, again)
    assert truth.to_dict() == truth_again.to_dict()
    other, _ = make_task(EVERY_DISTRACTOR, seed=6)
    assert not np.array_equal(other.recordings[0].values[:50], dataset.recordings[0].values[:50])


def test_labels_are_the_truth_and_groups_are_accounted_for():
    dataset, truth = make_task(EVERY_DISTRACTOR, seed=7)
    assert all(np.array_equal(r.labels, t) for r, t in zip(dataset.recordings, truth.labels))
    assert set(np.concatenate(truth.labels)) == {1, 2, 3, 4}
    assert sorted(truth.informative + tuple(truth.distractors)) == sorted(dataset.groups)
    assert sorted(truth.distractors.values()) == sorted(DISTRACTOR_KINDS)
    assert len(truth.redundant_sets) == 1 and set(truth.redundant_sets[0]) <= set(truth.informative)


@pytest.mark.parametrize("mirror", [False, True])
def test_redundant_groups_carry_the_same_information(mirror):
    dataset, truth = make_task(replace(EVERY_DISTRACTOR, mirror=mirror), seed=8)
    a, b = truth.redundant_sets[0]
    x, y = np.vstack(group(dataset, a)), np.vstack(group(dataset, b))
    assert canonical_correlations(x, y)[:2].min() > 0.95
    noise = next(g for g, kind in truth.distractors.items() if kind == "noise")
    assert canonical_correlations(x, np.vstack(group(dataset, noise)))[0] < 0.2
    if mirror:
        assert x.shape[1] == y.shape[1]


def test_without_one_group_sufficing_each_group_confuses_some_states():
    spec = replace(SMALL, states=6, informative=3, one_group_suffices=False)
    codes = state_codes(spec, np.random.default_rng(0))
    assert all(len(set(c)) < 6 for c in codes)
    assert len({tuple(c[s] for c in codes) for s in range(6)}) == 6
    assert all(len(set(c)) == 6 for c in state_codes(replace(spec, one_group_suffices=True), np.random.default_rng(0)))


def test_each_distractor_kind_has_its_property():
    dataset, truth = make_task(replace(EVERY_DISTRACTOR, recordings=8), seed=9)
    kind = {k: g for g, k in truth.distractors.items()}
    labels = np.concatenate(truth.labels)

    constant = np.vstack(group(dataset, kind["constant"]))
    assert np.all(constant == constant[0])

    means = np.array([r.mean(axis=0) for r in group(dataset, kind["offset"])])
    spread = np.mean([r.std(axis=0) for r in group(dataset, kind["offset"])], axis=0)
    assert np.all(means.std(axis=0) > 2 * spread)  # recordings differ by more than their own noise

    saturated = np.vstack(group(dataset, kind["saturated"]))
    at_rails = np.isclose(np.abs(saturated), np.abs(saturated).max(axis=0))
    assert at_rails.mean() > 0.7

    drift = np.vstack(group(dataset, kind["drift"]))
    noise = np.vstack(group(dataset, kind["noise"]))
    lag1 = lambda x: np.corrcoef(x[1:, 0], x[:-1, 0])[0, 1]  # noqa: E731
    assert lag1(drift) > 0.9 and abs(lag1(noise)) < 0.2

    # The sign-flip group: the state means pooled over recordings nearly vanish, while the
    # same means with each recording's sign undone tell the states apart.
    flipped = group(dataset, kind["signflip"])
    offset = np.vstack(flipped).mean(axis=0)
    first = flipped[0] - offset
    signs = [np.sign(np.sum((r[:len(first)] - offset) * first[:len(r)])) for r in flipped]
    assert sorted(signs) == [-1] * 4 + [1] * 4
    raw = np.vstack(flipped) - offset
    undone = np.vstack([s * (r - offset) for s, r in zip(signs, flipped)])
    pooled = np.array([raw[labels == s].mean(axis=0) for s in range(1, 5)])
    corrected = np.array([undone[labels == s].mean(axis=0) for s in range(1, 5)])
    assert np.abs(pooled).max() < 0.25 * np.abs(corrected).max()


def test_exactly_informative_counts_either_member_of_a_redundant_set():
    truth = Truth("t", 0, "chain", 3, ("a", "b", "c"), [("b", "c")], {"d": "noise"})
    assert truth.exactly_informative(["a", "b"]) and truth.exactly_informative(["a", "c"])
    assert truth.exactly_informative(["a", "b", "c"])
    assert not truth.exactly_informative(["b", "c"])  # a is missing
    assert not truth.exactly_informative(["a"])  # the redundant set is not met
    assert not truth.exactly_informative(["a", "b", "d"])  # a distractor


def test_the_suite_has_thirty_tasks_spanning_the_ranges():
    suite = load_suite(SUITE)
    assert len(suite) >= 30
    specs = [spec for spec, _ in suite.values()]
    assert {s.shape for s in specs} == set(SHAPES)
    assert min(s.states for s in specs) <= 3 and max(s.states for s in specs) == 10
    assert min(s.recordings for s in specs) == 2 and max(s.recordings for s in specs) == 40
    assert min(s.samples for s in specs) <= 400 and max(s.samples for s in specs) >= 2500
    assert min(s.n_groups for s in specs) == 2 and max(s.n_groups for s in specs) == 16
    assert min(s.channels[0] for s in specs) == 1 and max(s.channels[1] for s in specs) == 12
    assert {k for s in specs for k in s.distractors} == set(DISTRACTOR_KINDS)
    assert any(s.redundant and s.mirror for s in specs) and any(s.redundant and not s.mirror for s in specs)
    assert {s.one_group_suffices for s in specs} == {True, False}
    assert len({seed for _, seed in suite.values()}) == len(suite)


def test_a_drawn_held_out_suite_loads_is_reproducible_and_spans_the_ranges(tmp_path):
    module = importlib.util.spec_from_file_location("draw_suite", SUITE.with_name("draw_suite.py"))
    draw_suite = importlib.util.module_from_spec(module)
    module.loader.exec_module(draw_suite)
    first, second, other = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "c.toml"
    for path, seed in ((first, 4), (second, 4), (other, 6)):  # seed 4 once drew a spec that cannot build
        assert draw_suite.main(["--seed", str(seed), "--tasks", "40", "--out", str(path)]) == 0
    assert first.read_text() == second.read_text() != other.read_text()
    suite = load_suite(first)
    assert len(suite) == 40
    specs = [spec for spec, _ in suite.values()]
    assert {s.shape for s in specs} == set(SHAPES)
    assert all(s.recordings * s.samples <= draw_suite.MAX_TOTAL_SAMPLES for s in specs)
    assert all(s.samples >= draw_suite.MIN_SAMPLES_PER_SEGMENT * s.max_segments() for s in specs)
    assert any(s.redundant for s in specs) and any(s.recordings <= 3 for s in specs)
    assert len({seed for _, seed in suite.values()}) == len(suite)
    for spec, task_seed in suite.values():  # every drawn spec builds
        make_task(spec, task_seed)


def test_bad_specs_and_suites_get_one_line_errors(tmp_path):
    with pytest.raises(DatasetError, match="states must be an integer in \\[2, 10\\], got 11"):
        spec_from_dict({"states": 11})
    with pytest.raises(DatasetError, match="unknown shape 'cicle'; did you mean 'cycle'"):
        spec_from_dict({"shape": "cicle"})
    with pytest.raises(DatasetError, match="unknown distractor 'nosie'; did you mean 'noise'"):
        spec_from_dict({"distractors": ["nosie"]})
    with pytest.raises(DatasetError, match="unknown key 'state'; did you mean 'states'"):
        spec_from_dict({"state": 4})
    with pytest.raises(DatasetError, match="one_group_suffices = false needs at least 3 states"):
        spec_from_dict({"states": 2, "informative": 2, "one_group_suffices": False})
    with pytest.raises(DatasetError, match="fewer than 10 samples per segment"):
        spec_from_dict({"shape": "cycle", "states": 10, "loops": [5, 10], "samples": 300})
    suite = tmp_path / "suite.toml"
    suite.write_text('[[task]]\nname = "a"\nshape = "chain"\n')
    with pytest.raises(DatasetError, match="seed must be an integer"):
        load_suite(suite)


def test_simulate_writes_a_suite_task_that_loads(tmp_path, capsys):
    suite = tmp_path / "suite.toml"
    suite.write_text('[[task]]\nname = "tiny"\nseed = 11\nshape = "mirrored"\nstates = 3\nrecordings = 3\n'
                     'samples = 300\nredundant = 1\ndistractors = ["offset", "constant"]\n')
    out = tmp_path / "tiny"
    assert main(["simulate", str(out), "--task", "tiny", "--suite", str(suite)]) == 0
    assert "wrote simulated task 'tiny' (seed 11)" in capsys.readouterr().out
    expected, truth = make_task(*load_suite(suite)["tiny"])
    with pytest.warns(DatasetWarning, match="is constant"):  # the constant distractor
        loaded = load_dataset(out)
    assert_same_dataset(loaded, expected)
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(loaded.recordings, expected.recordings))
    written = json.loads((out / "truth.json").read_text())
    assert written["informative"] == list(truth.informative) and written["n_states"] == 3
    assert written["distractors"] == truth.distractors and written["spec"]["shape"] == "mirrored"

    assert main(["simulate", str(tmp_path / "x"), "--task", "tiyn", "--suite", str(suite)]) == 1
    assert "no task 'tiyn'; did you mean 'tiny'?" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "x"), "--task", "tiny", "--suite", str(suite), "--groups", "9"]) == 1
    assert "cannot be combined" in capsys.readouterr().err
