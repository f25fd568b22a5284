"""Baum-Welch behaviour: topologies, recovery, monotonicity, restarts, determinism."""

import numpy as np
import pytest
from sklearn.base import clone

from evoskill.hmm import GaussianHMM, emissions, from_mask, make_topology
from evoskill.hmm.sequences import make_grid

from .conftest import CHAIN_MEANS, repetitions, sample


@pytest.mark.parametrize("topology", ["ergodic", "left-right", "bakis", "cyclic", "symmetric"])
def test_topology_zeros_stay_zero_and_history_never_decreases(topology, chain_data):
    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, topology=topology, max_iter=15, tol=None, random_state=0)
    model.fit(X, lengths)
    mask = make_topology(topology, 3)
    assert np.all(model.transmat_[~mask.transitions] == 0.0)
    assert np.all(model.startprob_[~mask.start] == 0.0)
    np.testing.assert_allclose(model.transmat_.sum(axis=1), 1.0)
    assert model.n_iter_ == 15
    steps = np.diff(model.history_)
    assert steps.min() > -1e-8 * abs(model.history_[-1])
    assert np.all(np.isfinite(model.means_)) and np.all(model.covars_ >= model.min_covar)


def test_user_mask_zeros_stay_zero(chain_data):
    _, X, lengths, _ = chain_data
    mask = np.array([[True, True, False], [False, True, True], [True, False, True]])
    model = GaussianHMM(3, topology=mask, max_iter=10, tol=None, random_state=1)
    model.fit(X, lengths)
    assert np.all(model.transmat_[~mask] == 0.0)
    assert np.all(model.transmat_[mask] > 0.0)


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
def test_parameters_recovered_from_known_model(covariance):
    X, lengths, states = repetitions(CHAIN_MEANS, 12, seed=4)
    model = GaussianHMM(3, covariance=covariance, topology="left-right", random_state=0)
    model.fit(X, lengths)
    np.testing.assert_allclose(model.means_, CHAIN_MEANS, atol=0.1)
    # Transition frequencies of the true paths are what Baum-Welch should find.
    counts = np.zeros((3, 3))
    ends = np.cumsum(lengths) - 1
    inside = np.setdiff1d(np.arange(len(states) - 1), ends)
    np.add.at(counts, (states[inside], states[inside + 1]), 1)
    np.testing.assert_allclose(model.transmat_, counts / counts.sum(1, keepdims=True),
                               atol=0.01)
    np.testing.assert_allclose(model.startprob_, [1.0, 0.0, 0.0])
    variances = (np.diagonal(model.covars_, axis1=1, axis2=2) if covariance == "full"
                 else model.covars_)
    np.testing.assert_allclose(variances, 0.25, rtol=0.25)
    if covariance == "full":
        assert np.abs(model.covars_[:, 0, 1]).max() < 0.05
    assert np.mean(model.predict(X, lengths) == states) > 0.99


def test_ergodic_recovery_up_to_state_order():
    rng = np.random.default_rng(8)
    means = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
    transmat = np.array([[0.9, 0.05, 0.05], [0.1, 0.8, 0.1], [0.05, 0.15, 0.8]])
    X, lengths, _ = sample(np.full(3, 1 / 3), transmat, means, np.ones((3, 2)),
                           lengths=[400, 350, 300], seed=int(rng.integers(100)))
    model = GaussianHMM(3, n_restarts=3, random_state=0).fit(X, lengths)
    order = np.argsort(model.means_[:, 0] * 10 + model.means_[:, 1])
    expected = np.argsort(means[:, 0] * 10 + means[:, 1])
    to_true = np.empty(3, dtype=int)
    to_true[order] = expected
    np.testing.assert_allclose(model.means_[np.argsort(to_true)], means, atol=0.2)
    permuted = model.transmat_[np.ix_(np.argsort(to_true), np.argsort(to_true))]
    np.testing.assert_allclose(permuted, transmat, atol=0.05)


def test_tol_stops_early_and_none_runs_every_iteration(chain_data):
    _, X, lengths, _ = chain_data
    early = GaussianHMM(3, max_iter=200, tol=1e-2, random_state=0).fit(X, lengths)
    assert early.n_iter_ < 200
    assert early.history_[-1] - early.history_[-2] < 1e-2
    assert early.history_.shape == (early.n_iter_,)
    exact = GaussianHMM(3, max_iter=7, tol=None, random_state=0).fit(X, lengths)
    assert exact.n_iter_ == 7


def test_same_random_state_gives_identical_models(chain_data):
    _, X, lengths, _ = chain_data
    first = GaussianHMM(3, n_restarts=3, max_iter=10, random_state=11).fit(X, lengths)
    second = clone(first).fit(X, lengths)
    for name in ("startprob_", "transmat_", "means_", "covars_", "history_"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_restarts_keep_the_best_run_of_the_batch(chain_data):
    _, X, lengths, _ = chain_data
    batch = GaussianHMM(3, n_restarts=4, max_iter=5, tol=None, init="random", random_state=3)
    batch.fit(X, lengths)
    single = GaussianHMM(3, n_restarts=1, max_iter=5, tol=None, init="random", random_state=3)
    single.fit(X, lengths)
    # The first restart draws the same seeds as a single run; the kept one is at least as good.
    assert batch.history_[-1] >= single.history_[-1] - 1e-9
    assert batch.score(X, lengths) >= single.score(X, lengths) - 1e-6


def test_restarts_equal_separate_fits_with_the_same_seeds(chain_data):
    """Batching restarts changes nothing: each equals a one-restart fit from its seeds."""
    _, X, lengths, _ = chain_data
    # No screening: a restart screened out after 5 iterations would stop short of its
    # separate fit's 6, and may still be kept when both reach the same optimum.
    batch = GaussianHMM(3, n_restarts=2, max_iter=6, tol=None, screen_iter=None, random_state=5)
    batch.fit(X, lengths)
    fits = []
    for means in _restart_seeds(batch, X, lengths):
        fits.append(GaussianHMM(3, max_iter=6, tol=None).fit(X, lengths, init_means=means))
    # Both restarts reach the same optimum here, so which one is kept is decided by
    # round-off: the kept one must equal its separate fit and be the best up to round-off.
    kept = min(fits, key=lambda m: abs(m.history_[0] - batch.history_[0]))
    np.testing.assert_allclose(batch.history_, kept.history_, rtol=1e-10)
    np.testing.assert_allclose(batch.means_, kept.means_, atol=1e-8)
    assert batch.history_[-1] >= max(m.history_[-1] for m in fits) - 1e-10 * abs(
        batch.history_[-1])


def test_screening_continues_the_restarts_leading_after_screen_iter(chain_data):
    _, X, lengths, _ = chain_data
    batch = GaussianHMM(3, n_restarts=4, max_iter=8, tol=None, screen_iter=2, screen_keep=1,
                        init="random", random_state=2).fit(X, lengths)
    seeds = _restart_seeds(batch, X, lengths, 4, "random", 2)
    short = [GaussianHMM(3, max_iter=2, tol=None).fit(X, lengths, init_means=m) for m in seeds]
    leader = seeds[int(np.argmax([m.history_[-1] for m in short]))]
    continued = GaussianHMM(3, max_iter=8, tol=None).fit(X, lengths, init_means=leader)
    np.testing.assert_allclose(batch.history_, continued.history_, rtol=1e-10)
    assert batch.n_iter_ == 8


def _restart_seeds(model, X, lengths, n_sets=2, init="k-means++", seed=5):
    from evoskill.hmm.init import initial_params
    from evoskill.hmm.model import _generator

    origin = X.mean(axis=0)
    params = initial_params(X - origin, lengths, make_topology("ergodic", 3), "diag", 1,
                            model.min_covar, init, None, n_sets, _generator(seed))
    return [params.means[k] + origin for k in range(n_sets)]


@pytest.mark.parametrize("n_given", [2, 3, 5])
def test_init_means_of_any_row_count(chain_data, n_given):
    true_means, X, lengths, _ = chain_data
    given = np.vstack([true_means, true_means[:1] + 50.0, true_means[:1] - 50.0])[:n_given]
    model = GaussianHMM(3, max_iter=1, tol=None, random_state=0)
    model.fit(X, lengths, init_means=given)
    assert model.means_.shape == (3, 2)
    # Far-away extra rows attract no samples, so the three true means are the ones kept.
    if n_given >= 3:
        np.testing.assert_allclose(np.sort(model.means_[:, 0]), np.sort(true_means[:, 0]),
                                   atol=1.0)


def test_chain_topologies_put_given_means_in_chain_order(chain_data):
    means, X, lengths, _ = chain_data
    model = GaussianHMM(3, topology="left-right", max_iter=5, random_state=0)
    model.fit(X, lengths, init_means=means[[2, 0, 1]])
    np.testing.assert_allclose(model.means_, means, atol=0.3)


def test_symmetric_topology_ties_emissions_and_decodes_emission_states():
    rng = np.random.default_rng(0)
    means = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]])
    pattern = [0, 1, 2, 1, 0]
    X, lengths, truth = [], [], []
    for _ in range(4):
        durations = rng.integers(15, 25, size=5)
        states = np.repeat(pattern, durations)
        X.append(means[states] + 0.5 * rng.standard_normal((states.size, 2)))
        lengths.append(states.size)
        truth.append(states)
    X, truth = np.vstack(X), np.concatenate(truth)
    model = GaussianHMM(3, topology="symmetric", random_state=0).fit(X, lengths)
    assert model.transmat_.shape == (5, 5)
    assert model.means_.shape == (3, 2)
    np.testing.assert_allclose(model.means_, means, atol=0.3)
    _, states = model.decode(X, lengths)
    _, hidden = model.decode(X, lengths, hidden=True)
    assert np.mean(states == truth) > 0.97
    assert set(np.unique(hidden)) == set(range(5))
    np.testing.assert_array_equal(model.topology_.emission_of[hidden], states)
    assert model.predict_proba(X, lengths).shape == (X.shape[0], 3)


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
def test_merged_score_is_the_score_with_moment_matched_emissions(covariance, chain_data):
    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, covariance=covariance, max_iter=10, random_state=0).fit(X, lengths)
    occupancy = model.predict_proba(X, lengths).sum(axis=0)
    pairs = [(0, 1), (1, 2), (0, 2)]
    merged = model.score_merged(X, lengths, pairs, occupancy)
    for (a, b), total in zip(pairs, merged):
        by_hand = clone(model)
        for name in ("startprob_", "transmat_", "weights_", "means_", "covars_"):
            setattr(by_hand, name, getattr(model, name).copy())
        w = occupancy[[a, b]] / occupancy[[a, b]].sum()
        mean = w @ model.means_[[a, b]]
        spread = [np.outer(m - mean, m - mean) for m in model.means_[[a, b]]]
        if covariance == "full":
            covar = sum(wi * (model.covars_[i] + s) for wi, i, s in zip(w, (a, b), spread))
        elif covariance == "diag":
            covar = sum(wi * (model.covars_[i] + np.diag(s)) for wi, i, s in zip(w, (a, b), spread))
        else:
            covar = sum(wi * (model.covars_[i] + np.diag(s).mean()) for wi, i, s in zip(w, (a, b), spread))
        by_hand.means_[[a, b]] = mean
        by_hand.covars_[[a, b]] = covar
        assert total == pytest.approx(by_hand.score(X, lengths), rel=1e-10)
        assert total < model.score(X, lengths)  # the chain's states are distinct


def test_merging_two_states_with_one_emission_costs_nothing(chain_data):
    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, max_iter=10, random_state=0).fit(X, lengths)
    model.means_[2], model.covars_[2] = model.means_[1], model.covars_[1]
    merged = model.score_merged(X, lengths, [(1, 2)], np.ones(3))
    assert merged[0] == pytest.approx(model.score(X, lengths), rel=1e-12)
    with pytest.raises(ValueError, match="n_mix = 1"):
        GaussianHMM(2, n_mix=2, max_iter=2, random_state=0).fit(X, lengths).score_merged(X, lengths, [(0, 1)], [1, 1])


def test_mixture_emissions_fit_two_clusters_per_state():
    rng = np.random.default_rng(2)
    centres = np.array([[[-4.0, 0.0], [4.0, 0.0]], [[0.0, 10.0], [0.0, 16.0]]])
    states = np.repeat([0, 1, 0, 1], 100)
    mix = rng.integers(2, size=states.size)
    X = centres[states, mix] + 0.5 * rng.standard_normal((states.size, 2))
    model = GaussianHMM(2, n_mix=2, max_iter=50, random_state=0)
    model.fit(X, [200, 200], init_means=centres.mean(axis=1))
    assert model.means_.shape == (2, 2, 2) and model.weights_.shape == (2, 2)
    np.testing.assert_allclose(model.weights_.sum(axis=1), 1.0)
    found = np.sort(model.means_.reshape(4, 2)[:, 0] + 100 * model.means_.reshape(4, 2)[:, 1])
    expected = np.sort(centres.reshape(4, 2)[:, 0] + 100 * centres.reshape(4, 2)[:, 1])
    np.testing.assert_allclose(found, expected, atol=30)
    single = GaussianHMM(2, max_iter=50, random_state=0).fit(X, [200, 200])
    assert model.score(X, [200, 200]) > single.score(X, [200, 200]) + 50


def test_starved_state_is_reseeded_not_nan():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 2))
    far = np.array([[1e3, 1e3], [0.0, 0.0], [0.1, 0.0]])
    model = GaussianHMM(3, max_iter=5, tol=None, random_state=0)
    model.fit(X, init_means=far)
    assert np.all(np.isfinite(model.means_)) and np.all(np.isfinite(model.history_))
    assert np.abs(model.means_).max() < 10  # the state seeded far away was moved to the data


def test_full_covariance_floor_keeps_a_constant_feature_finite(chain_data):
    _, X, lengths, _ = chain_data
    with_constant = np.hstack([X, np.full((X.shape[0], 1), 3.0)])
    model = GaussianHMM(3, covariance="full", min_covar=1e-3, max_iter=10, tol=None,
                        random_state=0).fit(with_constant, lengths)
    lowest = np.linalg.eigvalsh(model.covars_).min(axis=1)
    np.testing.assert_allclose(lowest, 1e-3, rtol=1e-6)
    assert np.all(np.isfinite(model.history_))
    assert np.diff(model.history_).min() > -1e-8 * abs(model.history_[-1])


def test_sequences_of_different_lengths_and_single_samples(chain_data):
    _, X, lengths, _ = chain_data
    with_single = np.concatenate([X, X[:1]])
    model = GaussianHMM(3, max_iter=5, random_state=0).fit(with_single, list(lengths) + [1])
    scores = model.score_sequences(with_single, list(lengths) + [1])
    assert scores.shape == (5,) and np.all(np.isfinite(scores))
    assert model.score(with_single, list(lengths) + [1]) == pytest.approx(scores.sum())
    # Scoring sequences together equals scoring them one by one.
    separate = [model.score(X[s:e]) for s, e in zip(np.r_[0, np.cumsum(lengths)[:-1]],
                                                  np.cumsum(lengths))]
    np.testing.assert_allclose(scores[:4], separate, rtol=1e-12)


def test_sample_follows_the_model(chain_data):
    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, topology="left-right", random_state=0).fit(X, lengths)
    drawn, states = model.sample(2000, random_state=1)
    assert drawn.shape == (2000, 2) and states[0] == 0
    assert np.all(np.diff(states) >= 0)  # left-right never goes back
    for state in np.unique(states):
        np.testing.assert_allclose(drawn[states == state].mean(axis=0), model.means_[state],
                                   atol=0.3)
    again, _ = model.sample(2000, random_state=1)
    np.testing.assert_array_equal(drawn, again)


def test_warm_start_continues_from_current_parameters(chain_data):
    _, X, lengths, _ = chain_data
    full = GaussianHMM(3, max_iter=8, tol=None, random_state=0).fit(X, lengths)
    half = GaussianHMM(3, max_iter=4, tol=None, random_state=0).fit(X, lengths)
    half.set_params(warm_start=True)
    half.fit(X, lengths)
    np.testing.assert_allclose(half.means_, full.means_, rtol=1e-10)
    np.testing.assert_allclose(half.history_, full.history_[4:], rtol=1e-10)


def test_fit_leaves_hand_set_arrays_untouched(chain_data):
    means, X, lengths, _ = chain_data
    startprob, transmat = np.full(3, 1 / 3), np.full((3, 3), 1 / 3)
    start_means, covars = means + 1.0, np.ones((3, 2))
    model = GaussianHMM(3, max_iter=3, tol=None, warm_start=True)
    model.startprob_, model.transmat_, model.means_, model.covars_ = (
        startprob, transmat, start_means, covars)
    model.fit(X, lengths)
    np.testing.assert_array_equal(startprob, 1 / 3)
    np.testing.assert_array_equal(transmat, 1 / 3)
    np.testing.assert_array_equal(start_means, means + 1.0)
    np.testing.assert_array_equal(covars, 1.0)
    assert not np.allclose(model.means_, start_means)


def test_from_mask_and_named_topologies_describe_their_chains():
    symmetric = make_topology("symmetric", 3)
    np.testing.assert_array_equal(symmetric.emission_of, [0, 1, 2, 1, 0])
    assert symmetric.min_length == 5 and symmetric.tied
    assert make_topology("bakis", 5).min_length == 3
    assert make_topology("cyclic", 4).transitions[3, 0]
    assert make_topology("ergodic", 4).min_length == 1
    assert from_mask(np.eye(2, dtype=bool)).start.all()


def test_rtol_stops_on_a_relative_gain():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(0, 1, (300, 2)), rng.normal(4, 1, (300, 2))])
    loose = GaussianHMM(2, tol=None, rtol=1e-2, max_iter=200, random_state=0).fit(X)
    exact = GaussianHMM(2, tol=None, rtol=None, max_iter=40, random_state=0).fit(X)
    assert exact.n_iter_ == 40
    assert loose.n_iter_ < 40
    gains = np.diff(loose.history_)
    assert gains[-1] < 1e-2 * abs(loose.history_[-1])
    assert np.all(gains[:-1] >= 1e-2 * np.abs(loose.history_[1:-1]))


def test_rtol_must_be_non_negative():
    with pytest.raises(ValueError, match=r"rtol must be in \[0.0, inf\], got -1.0"):
        GaussianHMM(2, rtol=-1.0).fit(np.random.default_rng(0).normal(size=(50, 2)))


@pytest.mark.parametrize("topology", ["left-right", "symmetric"])
def test_the_unconstrained_model_keeps_the_emissions_and_drops_the_order(topology, chain_data):
    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, topology=topology, max_iter=10, random_state=0).fit(X, lengths)
    before = model.transmat_.copy()
    stay = np.array([0.9, 0.8, 0.95])
    free = model.unconstrained(stay)
    np.testing.assert_array_equal(model.transmat_, before)  # the fitted model is untouched
    assert free.topology == "ergodic"
    np.testing.assert_array_equal(free.means_, model.means_)
    np.testing.assert_array_equal(free.covars_, model.covars_)
    np.testing.assert_allclose(free.transmat_, [[0.9, 0.05, 0.05], [0.1, 0.8, 0.1], [0.025, 0.025, 0.95]])
    np.testing.assert_allclose(free.startprob_, 1 / 3)
    assert free.predict(X, lengths).shape == (X.shape[0],)
    with pytest.raises(ValueError, match="3 probabilities"):
        model.unconstrained([0.5, 1.5, 0.5])


def _forward_loglik(model, log_b):
    """log p(X) of one sequence by the forward recursion, from (T, n_hidden) log emissions."""
    from scipy.special import logsumexp

    alpha = np.log(model.startprob_) + log_b[0]
    for row in log_b[1:]:
        alpha = logsumexp(alpha[:, None] + np.log(model.transmat_), axis=0) + row
    return logsumexp(alpha)


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
def test_a_background_component_mixes_one_gaussian_into_every_state(covariance, chain_data):
    from scipy.stats import multivariate_normal

    _, X, lengths, _ = chain_data
    model = GaussianHMM(3, covariance=covariance, max_iter=10, random_state=0).fit(X, lengths)
    mean = X.mean(axis=0)
    covar = {"diag": X.var(axis=0), "full": np.cov(X, rowvar=False), "spherical": X.var()}[covariance]
    mixed = model.with_background(mean, covar, 0.01)
    assert mixed.n_mix == 2 and model.n_mix == 1
    np.testing.assert_allclose(mixed.weights_, [[0.99, 0.01]] * 3)
    # the forward recursion over the mixed densities (1 - w) b_s(x) + w g(x), by hand
    sequence = X[:lengths[0]]
    full_covar = {"diag": np.diag, "full": np.asarray, "spherical": lambda c: c * np.eye(X.shape[1])}[covariance]
    state_density = np.column_stack([
        multivariate_normal(model.means_[s], full_covar(model.covars_[s])).pdf(sequence) for s in range(3)])
    background = multivariate_normal(mean, full_covar(covar)).pdf(sequence)
    log_b = np.log(0.99 * state_density + 0.01 * background[:, None])
    assert mixed.score(sequence) == pytest.approx(_forward_loglik(model, log_b), rel=1e-9)
    # a sample unlike every state costs at most -log(w) nats below the background's density
    far = mean + 40.0
    bound = np.log(0.01) + multivariate_normal(mean, full_covar(covar)).logpdf(far)
    assert mixed.score(far[None]) == pytest.approx(bound, abs=1e-6)  # the states add ~nothing
    assert model.score(far[None]) < bound - 100
    with pytest.raises(ValueError, match=r"weight must lie in \(0, 1\)"):
        model.with_background(mean, covar, 1.0)


def test_full_covariance_design_of_products_equals_whitened_products():
    """Full-covariance densities and moments: the design of feature products (few features)
    and the whitened products (many) give the same numbers."""
    from evoskill.hmm import emissions
    from evoskill.hmm.sequences import make_grid

    rng = np.random.default_rng(0)
    D, C, lengths = 4, 3, np.array([7, 5])
    X = rng.normal(size=(lengths.sum(), D))
    means = rng.normal(size=(2, C, D))
    factors = rng.normal(size=(2, C, D, D))
    covars = factors @ np.swapaxes(factors, -1, -2) + 0.5 * np.eye(D)
    grids = [make_grid(X, lengths, np.zeros(D), products) for products in (True, False)]
    densities = [emissions.log_density(grid, means, covars, "full") for grid in grids]
    np.testing.assert_allclose(densities[0], densities[1], rtol=1e-12)
    posterior = rng.random((2, lengths.sum(), C))
    for products, whitened in zip(*(emissions.moments(grid, posterior, "full") for grid in grids)):
        np.testing.assert_allclose(products, whitened, rtol=1e-12)
