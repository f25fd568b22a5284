from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from evoskill.data import Dataset, Recording, load_dataset
from evoskill import fitness, qs
from evoskill.feature_cache import cache_for
from evoskill.fitness import (Candidate, Settings, _clustering, candidate_seed, clustering_seed, coherent_groups, cross_explained, distinctness,
                             evaluate, fit_rca, gaussian_loglik, heldout_gain, selection_gains, state_moments,
                             structure_states, transits)
from evoskill.hmm import GaussianHMM
from evoskill.preprocess import Features

from dataset_helpers import ramp_walks

INFORMATIVE = ("SF", "SM", "T")


@pytest.fixture(scope="module")
def small_robonaut() -> Dataset:
    """Two repetitions at each of four locations: enough structure, quick to evaluate."""
    full = load_dataset("builtin:robonaut")
    keep = [r for r in full.recordings if r.location <= 4 and r.repetition <= 2]
    return Dataset(full.name, full.groups, keep, full.preprocess, full.metadata)


def test_candidate_seed_depends_on_run_seed_and_candidate_only():
    a = Candidate(("SF", "SM"), 6, "ergodic")
    assert candidate_seed(0, a) == candidate_seed(0, Candidate(("SF", "SM"), 6, "ergodic"))
    assert candidate_seed(0, a) != candidate_seed(1, a)
    assert candidate_seed(0, a) != candidate_seed(0, Candidate(("SF", "SM"), 5, "ergodic"))
    assert 0 <= candidate_seed(123, a) < 2**32


def test_the_clustering_seed_reads_only_the_genes_rca_reads():
    a = Candidate(("SF", "SM"), 6, "ergodic")
    for same in (Candidate(("SF", "SM"), 3, "symmetric"), Candidate(("SF", "SM"), "auto", covariance="full")):
        assert clustering_seed(0, same) == clustering_seed(0, a)
    for other in (Candidate(("SF", "T"), 6), Candidate(("SF", "SM"), 6, drop_threshold=3.0),
                  Candidate(("SF", "SM"), 6, drop_mode="soft")):
        assert clustering_seed(0, other) != clustering_seed(0, a)
    assert clustering_seed(1, a) != clustering_seed(0, a)


def test_one_subsets_selection_coherence_is_the_same_at_every_state_count(small_robonaut):
    """RCA reads the groups and the drop rule only, so the coherence of a subset cannot move
    with the state count or the topology (it did by chance with the candidate's own seed)."""
    scores = [evaluate(Candidate(("SF", "SM"), k, topology), small_robonaut, Settings())
              for k in (3, 4, 5) for topology in ("ergodic", "symmetric")]
    assert all(score.ok for score in scores), [score.failure for score in scores]
    assert len({score.metrics["selection_coherence"] for score in scores}) == 1


def test_a_kept_clustering_keeps_the_labels_the_selection_gains_read(small_robonaut):
    """The search keeps RCA's labels of the training samples, not its memberships, and they
    are the prototypes the samples are nearest to (what predict gives)."""
    candidate, settings = Candidate(("SF", "SM"), 4), Settings()
    cache = cache_for(small_robonaut, settings.preprocess)
    features, _ = cache.features(candidate.groups)
    kept = _clustering(candidate, features, cache, settings)
    assert not hasattr(kept, "memberships_") and kept.labels_.dtype == np.uint8
    fitted = fit_rca(candidate, features.X, settings)
    np.testing.assert_array_equal(kept.labels_, fitted.predict(features.X))
    assert (selection_gains(kept, features, candidate, small_robonaut, settings)
            == selection_gains(fitted, features, candidate, small_robonaut, settings))
    other, _ = cache.features(("T",))
    with pytest.raises(ValueError, match="fitted on"):
        selection_gains(fit_rca(candidate, other.X[:100], settings), features, candidate, small_robonaut, settings)


def test_evaluate_is_deterministic_and_scores_in_unit_interval(small_robonaut):
    candidate = Candidate(INFORMATIVE, 6, "ergodic")
    first, second = evaluate(candidate, small_robonaut, Settings()), evaluate(candidate, small_robonaut, Settings())
    assert first.ok, first.failure
    assert first.fitness == second.fitness and first.metrics == second.metrics
    assert 0.0 < first.fitness <= 1.0
    assert set(first.metrics) == {
        "transition_sparsity", "symmetry", "determinacy", "likelihood", "consistency",
        "recording_independence", "occupancy", "common_start", "selection_coherence",
        "selection_support", "distinctness",
    }
    assert all(0.0 <= v <= 1.0 for v in first.metrics.values())
    assert first.n_states == 6 and first.n_clusters >= 1 and first.seconds > 0


def test_informative_groups_score_above_all_groups(small_robonaut):
    settings = Settings()
    informative = evaluate(Candidate(INFORMATIVE, 6, "ergodic"), small_robonaut, settings)
    everything = evaluate(Candidate(tuple(small_robonaut.groups), 6, "ergodic"), small_robonaut, settings)
    assert informative.fitness > everything.fitness


def test_a_failure_inside_is_a_failed_score_not_an_exception(small_robonaut):
    score = evaluate(Candidate(("SF", "XX"), 4, "ergodic"), small_robonaut, Settings())
    assert not score.ok and score.fitness == 0.0
    assert "DatasetError" in score.failure and "no group 'XX'" in score.failure


def test_constant_features_are_degenerate():
    rng = np.random.default_rng(0)
    recordings = [
        Recording(f"r{i}", 1, i, ("a", "b", "c"), np.column_stack([np.full(50, 2.0), np.full(50, 2.0), rng.normal(size=50)]))
        for i in range(1, 4)
    ]
    dataset = Dataset("flat", {"flat": ("a", "b"), "noise": ("c",)}, recordings, {"smoothing_window": 5})
    score = evaluate(Candidate(("flat",), 3, "ergodic"), dataset, Settings())
    assert score.failure == "degenerate: the features are constant"


def test_a_state_count_of_one_is_degenerate(small_robonaut):
    score = evaluate(Candidate(INFORMATIVE, 1, "ergodic"), small_robonaut, Settings())
    assert score.failure == "degenerate: one state"


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
def test_gaussian_loglik_matches_scipy(covariance):
    rng = np.random.default_rng(1)
    train = rng.normal(size=(200, 3)) @ np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 0.2]])
    test = rng.normal(size=(50, 3))
    mean = train.mean(axis=0)
    if covariance == "full":
        cov = np.cov(train, rowvar=False, bias=True)
    elif covariance == "diag":
        cov = np.diag(train.var(axis=0))
    else:
        cov = np.eye(3) * train.var(axis=0).mean()
    expected = multivariate_normal(mean, cov).logpdf(test).sum()
    assert gaussian_loglik(train, test, covariance, 1e-12) == pytest.approx(expected, rel=1e-10)


def test_unreachable_chain_states_keep_stochastic_rows(small_robonaut):
    # Twelve left-right states on one group: the last states are never reached, and their
    # expected transition counts underflow; the fitted rows must still be distributions.
    from evoskill.fitness import segment

    seg = segment(Candidate(("T",), 12, "left-right"), small_robonaut, Settings())
    assert np.allclose(seg.model.transmat_.sum(axis=1), 1.0)
    score = evaluate(Candidate(("T",), 12, "left-right"), small_robonaut, Settings())
    assert score.failure is None or score.failure.startswith("degenerate: state")


def test_selection_coherence_penalises_a_passenger_and_a_missing_group(small_robonaut):
    # The simulated states live in SF, SM and T together; AF follows regimes of its own.
    settings = Settings()
    coherence = {
        groups: evaluate(Candidate(groups, 6, "ergodic"), small_robonaut, settings).metrics["selection_coherence"]
        for groups in [INFORMATIVE, (*INFORMATIVE, "AF"), ("SF", "SM")]
    }
    assert coherence[INFORMATIVE] > 0.5
    # RCA's clusters of the selection partly follow AF's own regimes, so AF is not wholly
    # unexplained (docs/scorer.md): the penalty is clear but milder than a pure passenger's.
    assert coherence[(*INFORMATIVE, "AF")] < 0.8 * coherence[INFORMATIVE]
    assert coherence[("SF", "SM")] < coherence[INFORMATIVE]


def test_selection_coherence_reads_the_clusters_whatever_the_state_count(small_robonaut):
    # A coarse model of SF and SM (2 states) hides nothing: their clusters still explain the
    # left-out T, as they do under 8 states, and the coherence stays low at both counts.
    settings = Settings()
    coherence = {K: evaluate(Candidate(("SF", "SM"), K, "ergodic"), small_robonaut, settings)
                 .metrics["selection_coherence"] for K in (2, 8)}
    informative = evaluate(Candidate(INFORMATIVE, 6, "ergodic"), small_robonaut, settings)
    assert abs(coherence[2] - coherence[8]) < 0.1
    assert max(coherence.values()) < informative.metrics["selection_coherence"]


def test_reference_groups_limit_what_the_selection_is_weighed_against(small_robonaut):
    candidate = Candidate(("SF", "SM"), 6, "ergodic")
    everything = evaluate(candidate, small_robonaut, Settings())
    only_shoulder = evaluate(candidate, small_robonaut, Settings(reference_groups=("SF", "SM")))
    # Left-out T is explained by the states and lowers the coherence; without T to weigh, it is high.
    assert only_shoulder.metrics["selection_coherence"] > everything.metrics["selection_coherence"]


def test_the_coherent_groups_of_one_informative_group_are_all_of_them(small_robonaut):
    # the clusters of SF alone explain SM and T nearly as well: the selection of highest
    # coherence under them is the skill's three groups; AF's own regimes stay alone
    settings = Settings()
    for group in INFORMATIVE:
        assert coherent_groups(Candidate((group,), 4), small_robonaut, settings) == INFORMATIVE
    assert coherent_groups(Candidate(("AF",), 4), small_robonaut, settings) == ("AF",)
    informative = evaluate(Candidate(INFORMATIVE, 6, "ergodic"), small_robonaut, settings)
    alone = evaluate(Candidate(("SF",), 6, "ergodic"), small_robonaut, settings)
    assert informative.metrics["selection_coherence"] > alone.metrics["selection_coherence"]


def test_the_rest_of_a_selection_explains_an_informative_group_and_not_a_passenger(small_robonaut):
    # SF's values follow the states that SM and T show as well; AF's regimes are its own
    settings = Settings()
    candidate = Candidate((*INFORMATIVE, "AF"), 6, "ergodic")
    cache = cache_for(small_robonaut, settings.preprocess)
    features, _ = cache.features(candidate.groups)
    rca = _clustering(candidate, features, cache, settings)
    shares = cross_explained(rca, features, candidate, small_robonaut)
    assert set(shares) == set(candidate.groups)
    assert min(shares[group] for group in INFORMATIVE) > 0.6
    assert shares["AF"] < 0.2
    assert cross_explained(rca, features, Candidate(("SF",), 6), small_robonaut) == {}


def test_the_cross_explained_shares_of_long_recordings_read_a_subsample(small_robonaut, monkeypatch):
    settings = Settings()
    candidate = Candidate(INFORMATIVE, 6, "ergodic")
    cache = cache_for(small_robonaut, settings.preprocess)
    features, _ = cache.features(candidate.groups)
    rca = _clustering(candidate, features, cache, settings)
    every = cross_explained(rca, features, candidate, small_robonaut)
    monkeypatch.setattr(fitness, "CROSS_SAMPLES", len(features.X) // 4)
    subsampled = cross_explained(rca, features, candidate, small_robonaut)
    assert subsampled != every
    assert subsampled == pytest.approx(every, abs=0.05)


def test_several_starts_find_a_better_segmentation_than_one(wiping):
    """Robust fits: RCA's prototypes plus screened k-means++ seeds beat RCA's start alone."""
    robust_hmm = {"n_restarts": 8, "screen_iter": 10, "screen_keep": 2}
    from dataclasses import replace

    from evoskill.fitness import segment

    candidate = Candidate(("force", "angvel"), 3, "ergodic")
    single, robust = [], []
    for seed in range(3):
        settings = Settings(seed=seed)
        several = replace(settings, hmm={**settings.hmm, **robust_hmm})
        single.append(segment(candidate, wiping, settings).model.history_[-1])
        robust.append(segment(candidate, wiping, several).model.history_[-1])
    assert np.mean(robust) > np.mean(single)


class _RecordingFit:
    """A stand-in for the HMM fit of heldout_gain: remembers what it trained on, scores 0."""

    min_covar = 1e-3

    def __init__(self):
        self.trained = []

    def __call__(self, X, lengths):
        self.trained.append((X.copy(), list(lengths)))
        return self

    def with_background(self, mean, covar, weight):
        return self

    def score(self, X, lengths):
        return 0.0


@pytest.mark.parametrize("lengths, folds, interleave", [
    ([10, 11, 12], 2, 1), ([9, 14, 7, 12], 3, 1), ([20], 2, 1), ([40, 33, 52], 2, 4), ([60, 45], 3, 2)])
def test_every_held_out_fold_trains_on_every_recording_and_each_sample_is_held_out_once(
        lengths, folds, interleave):
    # Sample t of recording i carries the value 1000 i + t, so each block is recognisable.
    X = np.concatenate([1000 * i + np.arange(n, dtype=float) for i, n in enumerate(lengths)])[:, None]
    features = Features(X, np.array(lengths), [f"r{i}" for i in range(len(lengths))], None, None)
    fit = _RecordingFit()
    gain = heldout_gain(features, fit, folds, "diag", interleave=interleave)
    assert len(fit.trained) == folds
    held_out = []
    for X_train, train_lengths in fit.trained:
        recordings = set((X_train[:, 0] // 1000).astype(int))
        assert recordings == set(range(len(lengths)))  # every recording is in every fold's training set
        assert sum(train_lengths) == len(X_train)
        # each training sequence is one unbroken stretch of one recording
        for stretch in np.split(X_train[:, 0], np.cumsum(train_lengths)[:-1]):
            assert np.all(np.diff(stretch) == 1)
        held = np.setdiff1d(X[:, 0], X_train[:, 0])
        # a fold holds `interleave` separate blocks of every recording
        for i in range(len(lengths)):
            mine = held[held // 1000 == i]
            assert np.count_nonzero(np.diff(mine) > 1) + 1 == interleave
        held_out.append(held)
    # the held-out blocks of the folds cover every sample exactly once
    assert np.array_equal(np.sort(np.concatenate(held_out)), np.sort(X[:, 0]))
    # the gain is the HMM's (0 here) minus the held-out log-likelihood of the Gaussian of all
    # samples, per value
    expected = 0.0
    for X_train, _ in fit.trained:
        X_test = X[~np.isin(X[:, 0], X_train[:, 0])]
        expected -= gaussian_loglik(X, X_test, "diag", 1e-3)
    assert gain == pytest.approx(expected / X.size)


def test_a_recording_too_short_for_the_blocks_gets_fewer_of_them():
    X = np.arange(20, dtype=float)[:, None]
    features = Features(X, np.array([20]), ["r0"], None, None)
    fit = _RecordingFit()
    heldout_gain(features, fit, 2, "diag", interleave=4, min_block=5)
    assert fit.trained[0][1] == [5, 5]  # 2 x 2 blocks of 5 samples, not 2 x 4 of 2-3


def test_alternating_blocks_score_both_phases_of_one_recording_as_two_known_postures():
    # One recording: a rest posture, then a working posture, 4 sd apart per axis. Contiguous
    # halves train on the working half alone and score the rest by extrapolation; alternating
    # blocks train on both postures, so the gain is that of two known postures over their
    # pooled Gaussian: 1/2 log((0.25 + 4) / 0.25) per value.
    rng = np.random.default_rng(1)
    X = np.repeat([[0.0, 0.0], [4.0, 4.0]], 200, axis=0) + 0.5 * rng.standard_normal((400, 2))
    features = Features(X, np.array([400]), ["r0"], None, None)

    def fit(X_train, lengths):
        return GaussianHMM(2, max_iter=30, random_state=0).fit(X_train, lengths)

    known = 0.5 * np.log(17)
    halves = heldout_gain(features, fit, 2, "diag", scored=1, interleave=1)
    for interleave in (2, 4, 8):
        alternating = heldout_gain(features, fit, 2, "diag", scored=1, interleave=interleave)
        assert alternating == pytest.approx(known, abs=0.1)
    assert abs(halves - known) > 0.5


def test_a_held_out_state_the_training_half_never_saw_costs_a_bounded_amount(monkeypatch):
    # Two recordings; the second ends in a posture that only its held-out half holds (a branch
    # taken once), half-way between the two others: one Gaussian explains it, no state does.
    rng = np.random.default_rng(0)
    postures = [np.repeat([[0.0, 0.0], [6.0, 0.0]], 100, axis=0),
                np.repeat([[0.0, 0.0], [6.0, 0.0], [0.0, 0.0], [3.0, 0.0]], 50, axis=0)]
    X = np.vstack(postures) + 0.3 * rng.standard_normal((400, 2))
    features = Features(X, np.array([200, 200]), ["r0", "r1"], None, None)

    def fit(X_train, lengths):
        return GaussianHMM(2, max_iter=30, random_state=0).fit(X_train, lengths)

    gain = heldout_gain(features, fit, 2, "diag", scored=1)
    # each held-out sample is explained at least as well as by the background Gaussian at
    # weight 1 / (n_train + 1), whatever the states: the gain per value is bounded below
    assert gain >= np.log(1 / 201) / 2
    monkeypatch.setattr(GaussianHMM, "with_background", lambda model, *args: model)
    undefended = heldout_gain(features, fit, 2, "diag", scored=1)
    assert undefended < -1 < 0 < gain  # without it, one unseen posture swamps every other sample


def test_a_walk_held_out_where_its_training_blocks_seldom_went_gains_no_more_than_its_postures():
    # Two recordings of a channel pinned at one rail (0) or the other (5), with three excursions
    # of 10 samples per half: the first fold trains on the halves pinned at 0 and holds out
    # those pinned at 5. Against the Gaussian of the training blocks the held-out rail lies
    # 3 sd away, and two states would gain by that Gaussian's failure; against the Gaussian of
    # all samples they gain at most what two postures explain of the pooled spread.
    rng = np.random.default_rng(3)

    def half(rail, n=300):
        x = np.full(n, rail)
        for start in rng.choice(n // 10, 3, replace=False) * 10:
            x[start:start + 10] = 5.0 - rail
        return x

    X = (np.r_[half(5.0), half(0.0), half(0.0), half(5.0)] + 0.2 * rng.standard_normal(1200))[:, None]
    features = Features(X, np.array([600, 600]), ["r0", "r1"], None, None)

    def fit(X_train, lengths):
        return GaussianHMM(2, max_iter=30, random_state=0).fit(X_train, lengths)

    gain = heldout_gain(features, fit, 2, "diag", scored=1)
    two_postures = 0.5 * np.log(X.var() / 0.2**2)  # in-sample, with the true means and spread
    assert 1 < gain <= two_postures
    held_out, trained = np.r_[X[:300], X[900:]], np.r_[X[300:900]]
    training_gaussian_loss = (gaussian_loglik(X, held_out, "diag", 1e-3)
                              - gaussian_loglik(trained, held_out, "diag", 1e-3)) / held_out.size
    assert training_gaussian_loss > 2  # what the training blocks' Gaussian would have added


@pytest.mark.parametrize("pattern, expected", [([0, 1, 2], 1.0), ([0, 1, 0], 2 / 3)])
def test_merge_test_counts_a_chain_position_that_revisits_a_state_as_that_state(pattern, expected):
    # Six recordings walk the left-right chain 0 -> 1 -> 2; in the second pattern the third
    # position emits what the first does, so the data hold two distinct states, not three.
    rng = np.random.default_rng(0)
    means = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    sequences = [means[np.repeat(pattern, rng.integers(40, 60, size=3))] for _ in range(6)]
    X = np.vstack([s + 0.5 * rng.standard_normal(s.shape) for s in sequences])
    lengths = np.array([len(s) for s in sequences])
    model = GaussianHMM(3, topology="left-right", max_iter=30, random_state=0).fit(X, lengths)
    fitted = SimpleNamespace(features=Features(X, lengths, [f"r{i}" for i in range(6)], None, None),
                             model=model, occupancy=model.predict_proba(X, lengths).sum(axis=0),
                             loglik=model.score(X, lengths))
    assert distinctness(fitted) == pytest.approx(expected)


def _walks(dwells, n=6):
    """``n`` recordings walking the states 0, 1, 2 with these run lengths."""
    return [np.repeat([0, 1, 2], dwells) for _ in range(n)]


VARIANCES = np.ones((3, 2))


@pytest.mark.parametrize("middle_mean, dwells, expected", [
    ([2.0, 0.0], [50, 6, 50], (1,)),  # brief, on the way from 0 to 2: a transit
    ([2.0, 0.5], [50, 6, 50], (1,)),  # half a standard deviation off the way: still one
    ([2.0, 3.0], [50, 6, 50], ()),  # brief but elsewhere: a state of its own (a grasp)
    ([2.0, 0.0], [50, 40, 50], ()),  # on the way but dwelt in: a stop half-way
    ([2.0, 0.0], [50, 3, 50], ()),  # shorter than min_dwell: sporadic, absorbed, not counted
])
def test_a_transit_is_a_brief_passage_on_the_way_between_two_states(middle_mean, dwells, expected):
    means = np.array([[0.0, 0.0], middle_mean, [4.0, 0.0]])
    assert transits(_walks(dwells), means, VARIANCES, min_dwell=5) == expected


def test_a_state_is_a_transit_only_if_most_of_its_samples_pass_briefly():
    means = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    # two recordings stop in state 1 for 40 samples, four pass it in 6: 80 of its 104 samples
    # are dwelt, however many brief visits the others make
    mostly_dwelt = _walks([50, 6, 50], n=4) + _walks([50, 40, 50], n=2)
    assert transits(mostly_dwelt, means, VARIANCES, min_dwell=5) == ()
    mostly_brief = _walks([50, 6, 50], n=6) + _walks([50, 20, 50], n=1)
    assert transits(mostly_brief, means, VARIANCES, min_dwell=5) == (1,)
    # a state the recordings end in is not passed through
    ending = [np.repeat([0, 2, 1], [50, 50, 6]) for _ in range(6)]
    assert transits(ending, means, VARIANCES, min_dwell=5) == ()
    # nor one they return from to where they came from (a brief excursion)
    excursion = [np.repeat([0, 1, 0, 2], [50, 6, 50, 50]) for _ in range(6)]
    assert transits(excursion, means, VARIANCES, min_dwell=5) == ()


def test_two_brief_states_in_a_row_on_the_way_are_both_transits():
    """A trail split in two: each brief state's visit looks past the other to the dwelt states
    around both."""
    means = np.array([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0], [4.5, 0.0]])
    trail = [np.repeat([0, 1, 2, 3], [50, 6, 6, 50]) for _ in range(6)]
    assert transits(trail, means, np.ones((4, 2)), min_dwell=5) == (1, 2)
    stops = [np.repeat([0, 1, 2, 3], [50, 30, 30, 50]) for _ in range(6)]  # dwelt on the way
    assert transits(stops, means, np.ones((4, 2)), min_dwell=5) == ()


def test_a_state_dwelt_in_beside_a_much_longer_one_is_no_transit():
    """Brief against its long neighbour, but not against the state on its other side."""
    means = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    walks = [np.repeat([0, 1, 2], [600, 100, 80]) for _ in range(6)]
    assert transits(walks, means, VARIANCES, min_dwell=5) == ()


def test_a_fitted_state_that_holds_the_ramps_between_two_postures_is_a_transit():
    sequences = ramp_walks()  # the likelihood rewards a state for the ramps
    X, lengths = np.vstack(sequences), np.array([len(s) for s in sequences])
    model = GaussianHMM(3, max_iter=50, random_state=0).fit(X, lengths)
    states = qs.split(model.predict(X, lengths), lengths)
    ramp_state = np.argsort(np.bincount(np.concatenate(states)))[0]  # the least occupied
    assert transits(states, model.means_, model.covars_, min_dwell=3) == (ramp_state,)


def test_a_mixture_states_moments_are_the_whole_mixtures():
    # one state, two equally weighted components at -1 and 3 with variance 1 and 2 (spherical)
    model = SimpleNamespace(means_=np.array([[[-1.0], [3.0]]]), covars_=np.array([[1.0, 2.0]]),
                            weights_=np.array([[0.5, 0.5]]), covariance="spherical", n_mix=2)
    means, variances = state_moments(model)
    samples = np.concatenate([np.random.default_rng(0).normal(-1, 1, 200_000),
                              np.random.default_rng(1).normal(3, np.sqrt(2), 200_000)])
    np.testing.assert_allclose(means, [[1.0]])
    np.testing.assert_allclose(variances, [[5.5]])
    assert samples.var() == pytest.approx(5.5, rel=0.01)


def test_scored_folds_fits_and_scores_the_first_folds_only():
    lengths = [10, 11, 12]
    X = np.concatenate([1000 * i + np.arange(n, dtype=float) for i, n in enumerate(lengths)])[:, None]
    features = Features(X, np.array(lengths), [f"r{i}" for i in range(len(lengths))], None, None)
    one, every = _RecordingFit(), _RecordingFit()
    first = heldout_gain(features, one, 2, "diag", scored=1)
    heldout_gain(features, every, 2, "diag")
    assert len(one.trained) == 1
    np.testing.assert_array_equal(one.trained[0][0], every.trained[0][0])  # the same first fold
    X_test = X[~np.isin(X[:, 0], one.trained[0][0][:, 0])]
    assert first == pytest.approx(-gaussian_loglik(X, X_test, "diag", 1e-3) / X_test.size)


def test_a_constrained_topology_is_scored_on_the_order_the_data_show():
    # Eight recordings toggle between two poses a different number of times. A left-right
    # model of those poses can only say "first pose, then second" (or one pose throughout);
    # the free decoding shows the toggling.
    rng = np.random.default_rng(0)
    means = np.array([[0.0, 0.0], [5.0, 5.0]])
    toggles = rng.integers(2, 7, size=8)
    runs = [np.arange(n) % 2 for n in toggles]
    sequences = [means[np.repeat(r, rng.integers(30, 50, size=r.size))] for r in runs]
    X = np.vstack([s + 0.5 * rng.standard_normal(s.shape) for s in sequences])
    lengths = np.array([len(s) for s in sequences])
    features = Features(X, lengths, [f"r{i}" for i in range(8)], None, None)
    for topology, transmat in (("left-right", [[0.97, 0.03], [0.0, 1.0]]), ("ergodic", [[0.97, 0.03], [0.03, 0.97]])):
        model = GaussianHMM(2, topology=topology)
        model.startprob_, model.transmat_ = np.array([1.0, 0.0]), np.array(transmat)
        model.means_, model.covars_ = means, np.full((2, 2), 0.25)
        states = model.predict(X, lengths)
        scored = structure_states(SimpleNamespace(features=features, model=model, states=states), Settings())
        if topology == "left-right":
            assert max(qs.collapse(s).size for s in qs.split(states, lengths)) <= 2
        else:  # an ergodic model's order is its own: its path is kept
            assert scored is states
        assert [qs.collapse(s).size for s in qs.split(scored, lengths)] == list(toggles)
        assert qs.consistency(qs.split(scored, lengths), 5) < 0.8
