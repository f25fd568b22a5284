"""The compiled kernels and the numpy recursions give the same results."""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evoskill.hmm import GaussianHMM, kernels, make_topology

from .conftest import CHAIN_MEANS, repetitions


def random_lanes(seed, K, S, T, H, topology="ergodic", underflow=False):
    """Shifted emissions (T, K, S, H) with padding and parameters obeying the topology's zeros.

    With ``underflow`` (chain topologies), sequence 0 of every restart fits only the last
    hidden position, 3000 nats better than the others, where it must start: the scaled
    recursion underflows at its second step and the lane is recomputed in log space.
    """
    rng = np.random.default_rng(seed)
    mask = make_topology(topology, H).transitions if topology != "ergodic" else np.ones((H, H))
    H = mask.shape[0]
    transmat = rng.dirichlet(np.ones(H), size=(K, H)) * mask
    transmat /= transmat.sum(axis=-1, keepdims=True)
    startprob = rng.dirichlet(np.ones(H), size=K)
    if topology != "ergodic":
        startprob = np.broadcast_to(np.eye(H)[0], (K, H)).copy()
    log_b = rng.normal(scale=3.0, size=(T, K, S, H))
    if underflow:
        log_b[:, :, 0, :-1] -= 3000.0
    log_b -= log_b.max(axis=-1, keepdims=True)
    lengths = rng.integers(max(1, T // 2), T + 1, size=S)
    lengths[-1] = T
    for s, length in enumerate(lengths):
        log_b[length:, :, s] = 0.0
    return log_b, startprob, transmat, lengths


def both(function, *args):
    results = []
    for backend in kernels.BACKENDS:
        kernels.BACKEND = backend
        results.append(function(*args))
    return results


@pytest.fixture(autouse=True)
def restore_backend(monkeypatch):
    monkeypatch.setattr(kernels, "BACKEND", kernels.BACKEND)


def assert_same_posteriors(args):
    fast, reference = both(kernels.forward_backward, *args)
    np.testing.assert_allclose(fast.loglik, reference.loglik, rtol=1e-12)
    np.testing.assert_allclose(fast.gamma, reference.gamma, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.xi_sum, reference.xi_sum, rtol=1e-10, atol=1e-12)
    fast_ll, reference_ll = both(kernels.loglikelihood, *args)
    np.testing.assert_allclose(fast_ll, reference_ll, rtol=1e-12)
    np.testing.assert_allclose(fast_ll, fast.loglik, rtol=1e-12)
    return fast


CASES = [("ergodic", False), ("left-right", False), ("bakis", False), ("symmetric", False),
         ("left-right", True), ("bakis", True), ("symmetric", True)]


@pytest.mark.parametrize("topology, underflow", CASES)
@pytest.mark.parametrize("K", [1, 3])
def test_forward_backward_and_likelihood_agree(topology, K, underflow):
    args = random_lanes(K * 10 + len(topology), K, S=4, T=60, H=4, topology=topology,
                        underflow=underflow)
    post = assert_same_posteriors(args)
    transmat = args[2]
    assert np.all(post.xi_sum[transmat == 0] == 0)
    if underflow:  # the first two steps at least are spent in poorly fitting positions
        assert np.all(post.loglik[:, 0] < -2 * 2900)
        assert np.all(np.isfinite(post.gamma))


@pytest.mark.parametrize("topology, underflow", CASES)
def test_viterbi_agrees(topology, underflow):
    log_b, startprob, transmat, lengths = random_lanes(3, 1, S=5, T=50, H=4, topology=topology,
                                                       underflow=underflow)
    (fast_prob, fast_paths), (ref_prob, ref_paths) = both(
        kernels.viterbi, log_b[:, 0], startprob[0], transmat[0], lengths)
    np.testing.assert_allclose(fast_prob, ref_prob, rtol=1e-12)
    for s, n in enumerate(lengths):
        np.testing.assert_array_equal(fast_paths[:n, s], ref_paths[:n, s])


def test_viterbi_breaks_ties_alike():
    """Uniform parameters and equal emissions: every path ties; both take the lowest state."""
    T, S, H = 7, 2, 3
    (fast_prob, fast_paths), (ref_prob, ref_paths) = both(
        kernels.viterbi, np.zeros((T, S, H)), np.full(H, 1 / H), np.full((H, H), 1 / H),
        np.array([T, 4]))
    np.testing.assert_array_equal(fast_prob, ref_prob)
    np.testing.assert_array_equal(fast_paths[:, 0], ref_paths[:, 0])
    np.testing.assert_array_equal(fast_paths[:4, 1], ref_paths[:4, 1])
    assert np.all(fast_paths[:, 0] == 0)


def test_a_sequence_of_one_sample():
    assert_same_posteriors(random_lanes(1, 2, S=3, T=1, H=3))


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), K=st.integers(1, 3), S=st.integers(1, 4),
       T=st.integers(1, 30), H=st.integers(1, 6),
       case=st.sampled_from(CASES))
def test_backends_agree_property(seed, K, S, T, H, case):
    assert_same_posteriors(random_lanes(seed, K, S, T, H, *case))


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
@pytest.mark.parametrize("topology", ["ergodic", "symmetric"])
def test_whole_fit_agrees(covariance, topology):
    X, lengths, _ = repetitions(CHAIN_MEANS, 5, seed=2)

    def fit():
        model = GaussianHMM(3, covariance=covariance, topology=topology, max_iter=12, tol=None,
                            random_state=0).fit(X, lengths)
        return model, model.decode(X, lengths), model.score_samples(X, lengths)

    (fast, fast_path, fast_post), (ref, ref_path, ref_post) = both(fit)
    np.testing.assert_allclose(fast.history_, ref.history_, rtol=1e-10)
    np.testing.assert_allclose(fast.transmat_, ref.transmat_, atol=1e-9)
    np.testing.assert_allclose(fast.means_, ref.means_, atol=1e-9)
    np.testing.assert_array_equal(fast_path[1], ref_path[1])
    assert fast_path[0] == pytest.approx(ref_path[0], rel=1e-12)
    np.testing.assert_allclose(fast_post[1], ref_post[1], atol=1e-10)


def run_python(code, **env):
    environment = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "EVOSKILL_"))}
    environment.update(env)
    done = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_environment_selects_the_numpy_recursions():
    code = ("import sys; import numpy as np; from evoskill.hmm import GaussianHMM, kernels; "
            "GaussianHMM(2, max_iter=2).fit(np.arange(20.0)[:, None]); "
            "print(kernels.compiled() is None, 'numba' in sys.modules)")
    assert run_python(code, EVOSKILL_KERNELS="numpy") == ["True", "False"]


def test_unknown_kernels_name_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(kernels, "BACKEND", "fortran")
    with pytest.raises(ValueError, match="EVOSKILL_KERNELS must be one of"):
        kernels.loglikelihood(np.zeros((2, 1, 1, 2)), np.full((1, 2), 0.5),
                              np.full((1, 2, 2), 0.5), np.array([2]))


def test_both_implementations_flag_underflow_alike():
    from evoskill.hmm import _compiled

    assert _compiled.UNDERFLOW == kernels.UNDERFLOW
    assert _compiled.EXP_FLOOR == kernels.EXP_FLOOR
    assert _compiled.LOG_SAFE_MARGIN == kernels.LOG_SAFE_MARGIN


def test_a_fit_its_scores_and_decoding_compile_one_kernel_per_state_count():
    """Forward-backward and the log-likelihood share one compiled kernel per H (numba compiles
    each signature anew, about 4 s): fitting, scoring and decoding must all call it with the
    same argument types. Chains, and more than UNROLLED_UP_TO positions, share one kernel; the
    diagonal and the full emissions and moments one kernel each for every H."""
    from evoskill.hmm import _compiled

    X = np.random.default_rng(0).normal(size=(60, 2))
    for topology, n_states, covariance, n_mix in (("ergodic", 3, "diag", 1), ("left-right", 3, "diag", 1),
                                                  ("symmetric", 7, "spherical", 1), ("ergodic", 3, "full", 1),
                                                  ("ergodic", 3, "diag", 2)):
        model = GaussianHMM(n_states, topology=topology, covariance=covariance, n_mix=n_mix,
                            max_iter=3, random_state=0).fit(X, [40, 20])
        model.score(X, [40, 20])
        model.predict(X, [40, 20])
    assert _compiled.specialised(3, chain=True) is _compiled.specialised(13) is _compiled._compile(0)
    assert len(_compiled.specialised(3).lanes.signatures) == 1
    assert len(_compiled.specialised(3).shift_emissions.signatures) == 1  # the mixture's
    assert len(_compiled._compile(0).lanes.signatures) == 1  # the left-right fit and the symmetric
    assert len(_compiled._compile(0).shift_emissions.signatures) <= 1  # share it (single
    # Gaussians do not call it; other tests may have)
    assert len(_compiled.diagonal_emissions.signatures) == 1
    assert len(_compiled.diagonal_moments.signatures) == 1
    assert len(_compiled.full_emissions.signatures) == 1
    assert len(_compiled.full_moments.signatures) == 1
    # a chain of positions that no dense model has compiles no kernel of its own
    before = len(_compiled._compile(11).shift_emissions.signatures) + len(_compiled._compile(11).lanes.signatures)
    X = np.random.default_rng(1).normal(size=(120, 2))
    model = GaussianHMM(11, topology="left-right", max_iter=2, random_state=0).fit(X, [70, 50])
    model.score(X, [70, 50])
    model.predict(X, [70, 50])
    assert len(_compiled._compile(11).shift_emissions.signatures) + len(_compiled._compile(11).lanes.signatures) == before


@pytest.mark.parametrize("topology, H", [("ergodic", 2), ("ergodic", 5), ("ergodic", 12),
                                         ("left-right", 5)])
def test_the_kernel_for_any_count_equals_the_unrolled_one_to_the_bit(topology, H):
    # the unrolled dense kernels carry their vectors in registers (_register_forward)
    from evoskill.hmm import _compiled

    log_b, startprob, transmat, lengths = random_lanes(5, 2, S=3, T=60, H=H, topology=topology)
    log_b[:, 1, 2] -= 800.0  # a lane whose scaled recursion underflows: recomputed in log space
    chain = kernels.is_chain(transmat)
    results = []
    for fixed in (H, 0):
        gamma, xi_sum, loglik = np.empty_like(log_b), np.empty((2, H, H)), np.empty((2, 3))
        scratch = np.empty(_compiled.lane_scratch_size(60, H))
        _compiled._compile(fixed).lanes(log_b, startprob, transmat, lengths, chain, True,
                                        gamma, xi_sum, loglik, scratch)
        results.append((gamma, xi_sum, loglik))
    assert np.isfinite(results[0][2]).all()
    for unrolled, generic in zip(*results):
        np.testing.assert_array_equal(generic, unrolled)


@pytest.mark.parametrize("posteriors", [True, False])
def test_the_recursions_read_nothing_from_their_scratch_before_writing_it(posteriors):
    # the scratch is reused between calls (a workspace's): what a call leaves in it, here
    # NaN, must not reach the next call's results
    from evoskill.hmm import _compiled

    log_b, startprob, transmat, lengths = random_lanes(2, 2, S=3, T=60, H=4, underflow=True)
    log_b[:, 1, 2] -= 800.0  # a lane recomputed in log space, which uses more of the scratch
    results = []
    for fill in (0.0, np.nan):
        gamma, xi_sum, loglik = np.empty_like(log_b), np.empty((2, 4, 4)), np.empty((2, 3))
        scratch = np.full(_compiled.lane_scratch_size(60, 4), fill)
        _compiled.specialised(4).lanes(log_b, startprob, transmat, lengths, False, posteriors,
                                       gamma, xi_sum, loglik, scratch)
        results.append((gamma, xi_sum, loglik) if posteriors else (loglik,))
    assert np.isfinite(results[0][-1]).all()
    for fresh, reused in zip(*results):
        np.testing.assert_array_equal(reused, fresh)


def test_the_compiled_exp_is_within_one_ulp_of_numpy():
    from evoskill.hmm import _compiled

    rng = np.random.default_rng(0)
    edges = [0.0, -1e-300, -np.log(2) / 2, -np.log(2) / 2 - 1e-12, -699.9, -700.0, -745.0,
             -np.inf]
    values = np.concatenate([edges, rng.uniform(-750.0, 0.0, 20_000),
                             -np.abs(rng.normal(scale=5.0, size=20_000)), [3.0, 700.0]])
    expected = np.exp(np.maximum(values, kernels.EXP_FLOOR))
    result = values.copy()
    _compiled._exp_floored(result, np.empty_like(values))
    assert np.all(np.abs(result - expected) <= np.spacing(expected))
    assert result[0] == 1.0 and result[-1] == np.exp(700.0)
    assert np.all(result[5:8] == np.exp(kernels.EXP_FLOOR))  # floored, -inf included
    with_nan = np.array([np.nan, -1.0])
    _compiled._exp_floored(with_nan, np.empty(2))
    assert np.isnan(with_nan[0]) and abs(with_nan[1] - np.exp(-1.0)) <= np.spacing(np.exp(-1.0))


def _exact_left_right(means, X):
    """Log-likelihood and posteriors of a 1-D left-right chain (a_ii = a_i,i+1 = 1/2, unit
    variances) by the log-space recursions, written out here independently."""
    from scipy.special import logsumexp
    from scipy.stats import norm

    H = len(means)
    log_a = np.full((H, H), -np.inf)
    for i in range(H - 1):
        log_a[i, i] = log_a[i, i + 1] = np.log(0.5)
    log_a[-1, -1] = 0.0
    log_b = norm.logpdf(X, np.asarray(means)[None, :], 1.0)
    log_alpha = np.empty_like(log_b)
    log_beta = np.zeros_like(log_b)
    log_alpha[0] = np.where(np.arange(H) == 0, 0.0, -np.inf) + log_b[0]
    for t in range(1, len(X)):
        log_alpha[t] = logsumexp(log_alpha[t - 1][:, None] + log_a, axis=0) + log_b[t]
    for t in range(len(X) - 2, -1, -1):
        log_beta[t] = logsumexp(log_a + (log_b[t + 1] + log_beta[t + 1])[None, :], axis=1)
    loglik = logsumexp(log_alpha[-1])
    return loglik, np.exp(log_alpha + log_beta - loglik)


@pytest.mark.parametrize("backend", kernels.BACKENDS)
def test_a_chain_path_dropped_below_the_double_range_is_not_lost(backend):
    """The chain's best path stays in position 0 at the second sample, where that position is
    846 nats worse than position 1 (its shifted emission is 0 in doubles), because the next
    three samples fit position 0. The only path left moves to position 1 at once and pays
    276-352 nats at each of those samples: never enough for a sum to underflow. The scaled
    recursion used to follow it and returned a log-likelihood 92 nats too low, with wrong
    posteriors."""
    means = [-26.0, -7.0]
    X = np.array([13.0, 28.0, -35.0, -31.0, -33.0, 38.0, 25.0, 25.0, 50.0, 15.0, -16.0])[:, None]
    model = GaussianHMM(2, topology="left-right")
    model.startprob_, model.transmat_ = np.array([1.0, 0.0]), np.array([[0.5, 0.5], [0.0, 1.0]])
    model.means_, model.covars_, model.n_features_in_ = np.array(means)[:, None], np.ones((2, 1)), 1
    loglik, gamma = _exact_left_right(means, X)
    kernels.BACKEND = backend
    try:
        assert model.score(X) == pytest.approx(loglik, rel=1e-12)
        scored, posteriors = model.score_samples(X)
    finally:
        kernels.BACKEND = "numba"
    assert scored == pytest.approx(loglik, rel=1e-12)
    np.testing.assert_allclose(posteriors, gamma, atol=1e-10)


def test_the_recursions_flush_subnormals_and_leave_the_callers_mode_alone():
    """Subnormal arithmetic is slow on x86, so the recursions flush it to zero there, and
    restore the caller's floating-point mode (which keeps subnormals) on return."""
    import platform

    import numba

    from evoskill.hmm import _compiled

    @numba.njit
    def product_inside_the_kernels(x, y):
        caller = _compiled._flush_subnormals()
        product = x * y
        _compiled._restore(caller)
        return product

    x86 = platform.machine().lower() in ("x86_64", "amd64")
    assert product_inside_the_kernels(1e-300, 1e-10) == (0.0 if x86 else 1e-300 * 1e-10)
    kernels.forward_backward(*random_lanes(0, 1, 2, 50, 4))
    assert np.array([1e-300]) * 1e-10 > 0.0  # the caller's mode: subnormals kept


def test_compiled_kernels_use_one_thread():
    code = "import evoskill.hmm._compiled, numba; print(numba.config.NUMBA_NUM_THREADS)"
    assert run_python(code) == ["1"]


def test_kernels_work_where_no_cache_can_be_written():
    """A read-only install: numba finds no cache location and compiles in memory instead."""
    code = ("import numpy as np; from evoskill.hmm import _compiled; "
            "print(_compiled._safe_log(np.array([0.0, 1.0])))")
    # No locator but the IPython one, which declines outside IPython: nowhere to cache.
    assert run_python(code, NUMBA_CACHE_LOCATOR_CLASSES="IPythonCacheLocator") == ["[-inf", "0.]"]


@pytest.mark.parametrize("K", [1, 2])
def test_shifted_emissions_agree(K):
    from evoskill.hmm.sequences import make_grid

    rng = np.random.default_rng(K)
    lengths = np.array([5, 3, 4])
    T, S, H = lengths.max(), lengths.size, 3
    grid = make_grid(np.zeros((lengths.sum(), 1)), lengths, np.zeros(1))
    log_hidden = rng.normal(scale=10.0, size=(K, lengths.sum(), H))
    (fast_b, fast_shift), (ref_b, ref_shift) = both(
        lambda: [a.copy() for a in kernels.shift_emissions(log_hidden, grid.rows, grid.valid, S,
                                                           kernels.Workspace())])
    np.testing.assert_array_equal(fast_b, ref_b)
    np.testing.assert_array_equal(fast_shift, ref_shift)
    assert fast_b.shape == (T, K, S, H)
    valid = grid.valid.reshape(T, S)[:, None, :].repeat(K, 1)
    np.testing.assert_array_equal(fast_b.max(axis=-1)[valid], 0.0)
    np.testing.assert_array_equal(fast_b[~valid], 0.0)
    np.testing.assert_array_equal(fast_shift[:, ~grid.valid], 0.0)
    on_grid = np.zeros((K, T * S, H))
    on_grid[:, grid.rows] = log_hidden
    np.testing.assert_allclose(fast_b + fast_shift.reshape(K, T, S, 1).transpose(1, 0, 2, 3),
                               on_grid.reshape(K, T, S, H).transpose(1, 0, 2, 3))


@pytest.mark.parametrize("topology, expected", [("ergodic", False), ("left-right", True),
                                                ("symmetric", True), ("bakis", False),
                                                ("cyclic", False)])
def test_chains_are_told_from_their_structural_zeros(topology, expected):
    transitions = make_topology(topology, 5).transitions
    transmat = np.stack([transitions / transitions.sum(axis=1, keepdims=True)] * 2)
    assert kernels.is_chain(transmat) is expected


@pytest.mark.parametrize("topology, underflow", [("left-right", False), ("symmetric", False),
                                                 ("symmetric", True)])
def test_the_chain_kernel_equals_the_dense_one(topology, underflow):
    """Leaving a chain's structural zeros out changes no forward variable: the log-likelihood
    and posteriors are equal to the bit, the transition counts up to the summation order."""
    from evoskill.hmm import _compiled

    log_b, startprob, transmat, lengths = random_lanes(7, 2, S=3, T=80, H=6, topology=topology,
                                                       underflow=underflow)
    H = log_b.shape[-1]
    results = []
    for chain in (False, True):
        gamma, xi_sum, loglik = np.empty_like(log_b), np.empty((2, H, H)), np.empty((2, 3))
        _compiled.specialised(H).lanes(log_b, startprob, transmat, lengths, chain, True,
                                       gamma, xi_sum, loglik, np.empty(_compiled.lane_scratch_size(80, H)))
        results.append((gamma, xi_sum, loglik))
    (dense_gamma, dense_xi, dense_loglik), (chain_gamma, chain_xi, chain_loglik) = results
    np.testing.assert_array_equal(chain_loglik, dense_loglik)
    np.testing.assert_array_equal(chain_gamma, dense_gamma)
    np.testing.assert_allclose(chain_xi, dense_xi, rtol=1e-12, atol=1e-300)
    assert np.all(chain_xi[transmat == 0] == 0)


@pytest.mark.parametrize("covariance, D", [("diag", 4), ("spherical", 4), ("full", 5), ("full", 18)])
@pytest.mark.parametrize("topology", ["ergodic", "symmetric"])
def test_emissions_and_moments_from_the_samples_agree(covariance, D, topology):
    """The compiled kernels read the samples themselves; the numpy path goes through the
    design's products (for full covariances of more than 16 features, a whitening product and
    one symmetric product per component). Two restarts, sequences of unequal lengths
    (padding), and for the symmetric chain hidden positions that share an emission state."""
    from evoskill.hmm import em
    from evoskill.hmm.emissions import design_products
    from evoskill.hmm.sequences import make_grid

    rng = np.random.default_rng(3)
    lengths = np.array([70, 130, 1, 128, 65])  # compiled blocks of 64 steps: partial, whole
    X = rng.normal(size=(lengths.sum(), D)) * rng.uniform(0.5, 3.0, size=D)
    shape = make_topology(topology, 3)
    K, H, C = 2, shape.n_hidden, shape.n_emission
    grid = make_grid(X, lengths, X.mean(axis=0), products=design_products(covariance, D))
    if covariance == "full":
        factors = rng.normal(size=(K, C, D, D))
        covars = factors @ np.swapaxes(factors, -1, -2) / D + 0.5 * np.eye(D)
    else:
        covars = rng.uniform(0.5, 2.0, size=(K, C, D) if covariance == "diag" else (K, C))
    params = em.Params(startprob=np.full((K, H), 1.0 / H), transmat=np.full((K, H, H), 1.0 / H),
                       weights=np.ones((K, C, 1)), means=rng.normal(size=(K, C, D)),
                       covars=covars)
    gamma = rng.dirichlet(np.ones(H), size=(lengths.max(), K, lengths.size))
    padding = np.arange(lengths.max())[:, None] >= lengths
    gamma.transpose(0, 2, 1, 3)[padding] = 0.0
    stats = em.Expectations(loglik=None, start=None, xi_sum=None, gamma=gamma,
                            responsibility=None, best_state_log_density=None)

    def run():
        log_b, shift, _ = em.shifted_emissions(params, grid, shape, covariance, kernels.Workspace())
        return log_b.copy(), shift, em._moments(params, stats, grid, shape, covariance)

    (fast_b, fast_shift, fast_moments), (ref_b, ref_shift, ref_moments) = both(run)
    np.testing.assert_allclose(fast_b, ref_b, rtol=0, atol=1e-11)
    np.testing.assert_allclose(fast_shift, ref_shift, rtol=1e-13, atol=1e-11)
    for fast, reference in zip(fast_moments, ref_moments):
        np.testing.assert_allclose(fast, reference, rtol=1e-12)
    assert np.all(fast_b.transpose(0, 2, 1, 3)[padding] == 0.0)
    occupancy = fast_moments[0]
    np.testing.assert_allclose(occupancy.sum(axis=1), lengths.sum())  # every sample once
