"""The scaled recursions against exact log-space ones, including underflowing lanes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evoskill.hmm import GaussianHMM, kernels

pytestmark = pytest.mark.usefixtures("backend")


def lanes(seed, K=2, S=3, T=40, H=4):
    rng = np.random.default_rng(seed)
    log_b = rng.normal(scale=3.0, size=(T, K, S, H))
    log_b -= log_b.max(axis=-1, keepdims=True)
    startprob = rng.dirichlet(np.ones(H), size=K)
    transmat = rng.dirichlet(np.ones(H), size=(K, H))
    lengths = rng.integers(min(2, T), T + 1, size=S)
    lengths[0] = T
    for s, length in enumerate(lengths):
        log_b[length:, :, s] = 0.0  # padding convention
    valid_pair = np.arange(T - 1)[:, None] < (lengths[None, :] - 1)
    return log_b, startprob, transmat, lengths, valid_pair


def exact(log_b, startprob, transmat, lengths, valid_pair):
    """Log-space results per lane on the true (unpadded) lengths; gamma 0 on padding."""
    T, K, S, H = log_b.shape
    loglik = np.empty((K, S))
    gamma = np.zeros((T, K, S, H))
    xi = np.zeros((K, H, H))
    for k in range(K):
        for s in range(S):
            n = lengths[s]
            ll, g, x = kernels._log_forward_backward(
                log_b[None, :n, k, s], kernels.safe_log(startprob[k])[None],
                kernels.safe_log(transmat[k])[None],
                valid_pair[None, :n - 1, s])
            loglik[k, s], gamma[:n, k, s], xi[k] = ll[0], g[0], xi[k] + x[0]
    return loglik, gamma, xi


@pytest.mark.parametrize("seed", range(4))
def test_scaled_recursion_equals_log_space_with_padding(seed):
    log_b, startprob, transmat, lengths, valid_pair = lanes(seed)
    post = kernels.forward_backward(log_b, startprob, transmat, lengths)
    loglik, gamma, xi = exact(log_b, startprob, transmat, lengths, valid_pair)
    np.testing.assert_allclose(post.loglik, loglik, rtol=1e-12)
    np.testing.assert_allclose(kernels.loglikelihood(log_b, startprob, transmat, lengths),
                               loglik, rtol=1e-12)
    np.testing.assert_allclose(post.gamma, gamma, atol=1e-12)
    np.testing.assert_allclose(post.xi_sum, xi, rtol=1e-10, atol=1e-12)



def test_steps_far_below_1e_200_keep_full_precision_in_the_scaled_recursion():
    """A step where every reachable state is 600 nats (a factor 1e-261) worse than the best
    one: above UNDERFLOW the scaled recursion keeps every digit of the exact result."""
    T, H = 30, 3
    transmat = np.array([[[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]]])
    startprob = np.array([[1.0, 0.0, 0.0]])
    log_b = np.random.default_rng(1).normal(scale=0.5, size=(T, 1, 1, H))
    log_b[:3, 0, 0, 1:] = -2000.0  # the chain stays in its first state for three steps,
    log_b[3, 0, 0] = [-600.0, -600.0, 0.0]  # then fits only the state it cannot reach yet
    log_b -= log_b.max(axis=-1, keepdims=True)
    valid_pair = np.ones((T - 1, 1), dtype=bool)
    post = kernels.forward_backward(log_b, startprob, transmat, np.array([T]))
    loglik, gamma, xi = exact(log_b, startprob, transmat, np.array([T]), valid_pair)
    assert loglik[0, 0] < -600.0
    np.testing.assert_allclose(post.loglik, loglik, rtol=1e-12)
    np.testing.assert_allclose(kernels.loglikelihood(log_b, startprob, transmat, np.array([T])),
                               loglik, rtol=1e-12)
    np.testing.assert_allclose(post.gamma, gamma, atol=1e-12)
    np.testing.assert_allclose(post.xi_sum, xi, rtol=1e-10, atol=1e-12)

def test_lane_that_underflows_falls_back_to_exact_log_space():
    """A left-right lane whose only allowed state is ~3000 nats worse than the best one."""
    T, H = 30, 3
    transmat = np.array([[[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]]])
    startprob = np.array([[1.0, 0.0, 0.0]])
    log_b = np.zeros((T, 1, 2, H))
    log_b[:, 0, 0, 0] = -3000.0  # sequence 0: data always fits the unreachable-first states
    log_b[:, 0, 1] = np.random.default_rng(0).normal(scale=0.5, size=(T, H))
    log_b -= log_b.max(axis=-1, keepdims=True)
    valid_pair = np.ones((T - 1, 2), dtype=bool)
    post = kernels.forward_backward(log_b, startprob, transmat, np.array([T, T]))
    loglik, gamma, xi = exact(log_b, startprob, transmat, np.array([T, T]), valid_pair)
    assert np.all(np.isfinite(post.loglik)) and np.all(np.isfinite(post.gamma))
    np.testing.assert_allclose(post.loglik, loglik, rtol=1e-12)
    assert post.loglik[0, 0] < -3000.0
    np.testing.assert_allclose(post.gamma, gamma, atol=1e-12)
    np.testing.assert_allclose(post.xi_sum, xi, rtol=1e-10, atol=1e-12)
    assert np.all(post.xi_sum[transmat == 0] == 0)


def test_scoring_a_sequence_no_path_explains_is_finite_and_exact():
    """Reversed data under a left-right model: each sample far from every reachable state."""
    means = np.array([[0.0], [40.0], [80.0]])
    model = GaussianHMM(3, topology="left-right")
    model.startprob_ = np.array([1.0, 0.0, 0.0])
    model.transmat_ = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    model.means_, model.covars_ = means, np.full((3, 1), 0.01)
    X = np.repeat(means[::-1], 10, axis=0)
    score = model.score(X)
    # Brute force over the few monotone paths: log-sum-exp of every path's log-probability.
    log_emission = -0.5 * (np.log(2 * np.pi * 0.01) + (X - means.T) ** 2 / 0.01)
    log_a = np.log(np.where(model.transmat_ > 0, model.transmat_, 1e-300))
    paths = [np.repeat([0, 1, 2], [i, j - i, 30 - j]) for i in range(1, 30)
             for j in range(i, 31)]
    totals = [log_emission[np.arange(30), p].sum() + log_a[p[:-1], p[1:]].sum() for p in paths]
    top = max(totals)
    assert np.isfinite(score)
    assert score == pytest.approx(top + np.log(np.exp(np.array(totals) - top).sum()), rel=1e-10)


def test_viterbi_respects_lengths_and_beats_every_other_path():
    log_b, startprob, transmat, lengths, _ = lanes(7, K=1, S=2, T=6, H=2)
    log_prob, paths = kernels.viterbi(log_b[:, 0], startprob[0], transmat[0], lengths)
    for s, n in enumerate(lengths):
        best = -np.inf
        for code in range(2 ** n):
            path = np.array([(code >> t) & 1 for t in range(n)])
            value = (np.log(startprob[0, path[0]]) + log_b[np.arange(n), 0, s, path].sum()
                     + np.log(transmat[0][path[:-1], path[1:]]).sum())
            best = max(best, value)
        assert log_prob[s] == pytest.approx(best, rel=1e-12)
        path = paths[:n, s]
        value = (np.log(startprob[0, path[0]]) + log_b[np.arange(n), 0, s, path].sum()
                 + np.log(transmat[0][path[:-1], path[1:]]).sum())
        assert value == pytest.approx(best, rel=1e-12)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), K=st.integers(1, 3), S=st.integers(1, 4),
       T=st.integers(1, 25), H=st.integers(1, 5), sparse=st.booleans())
def test_scaled_recursion_equals_log_space_property(seed, K, S, T, H, sparse):
    log_b, startprob, transmat, lengths, valid_pair = lanes(seed, K=K, S=S, T=T, H=H)
    if sparse:  # a left-right structure with zeros
        transmat = transmat * (np.triu(np.ones((H, H))) - np.triu(np.ones((H, H)), 2))
        transmat /= transmat.sum(axis=-1, keepdims=True)
        startprob = np.broadcast_to(np.eye(H)[0], (K, H)).copy()
    post = kernels.forward_backward(log_b, startprob, transmat, lengths)
    loglik, gamma, xi = exact(log_b, startprob, transmat, lengths, valid_pair)
    np.testing.assert_allclose(post.loglik, loglik, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(post.gamma, gamma, atol=1e-10)
    np.testing.assert_allclose(post.xi_sum, xi, rtol=1e-9, atol=1e-10)
    assert np.all(post.xi_sum[transmat == 0] == 0)
