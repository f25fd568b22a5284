"""Forward-backward and Viterbi recursions batched over restarts and sequences.

Arrays are ``(K, S, Tp, H)``: K parameter sets (restarts), S sequences padded to a common
length Tp, H hidden positions.  Padding carries the log-emission 0 (emission probability 1 in
every state): since transition rows sum to 1 the forward mass, and hence the likelihood, is
unchanged by padding, and the backward variable is 1 at every sequence's true end, so no
masks are needed inside the recursions; callers mask posteriors of padded steps.

Emissions are passed shifted per sample by their maximum over states (``log_b <= 0``); the
caller adds the shifts back to the log-likelihood.

The scaled recursion (Rabiner 1989, sec. V.A) is organised in time blocks of length L so that
Python loops run over about 3 sqrt(T) steps instead of 2 T:

1. for every block j, the product P_j = M_{jL+1} ... M_{jL+L} of M_t = A diag(b_t), row-scaled
   (row i is a scaled forward recursion started from state i, its log scale kept apart);
2. alpha at block starts, alpha_{(j+1)L} = alpha_{jL} P_j, and beta at block ends,
   beta_{jL} = P_j beta_{(j+1)L}, sequentially over blocks, combining row scales in log space;
3. alpha and beta inside all blocks at once (L steps on vectors).

Posteriors are normalised per time step, so every quantity is free of the scaling.  A lane
(restart, sequence) whose mass underflows despite scaling -- e.g. a sequence that no allowed
path explains -- is flagged and recomputed in log space, which is exact for any range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TINY = np.finfo(float).tiny
# A normaliser below this means the scaled recursion may have lost precision to underflow.
UNDERFLOW = 1e-250


def safe_log(p):
    """log p with log 0 = -inf, without a floating-point warning."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, -np.inf)
    np.log(p, out=out, where=p > 0)
    return out


def block_length(max_length: int) -> int:
    """Block length L for sequences of up to ``max_length`` samples (about sqrt(T))."""
    return max(1, int(np.ceil(np.sqrt(max(max_length - 1, 1)))))


def padded_length(max_length: int) -> int:
    """Padded length n_blocks * L + 1 >= max_length used by the blocked recursions."""
    block = block_length(max_length)
    n_blocks = max(1, -(-(max_length - 1) // block))
    return n_blocks * block + 1


@dataclass
class Posteriors:
    """Result of a forward-backward pass; ``loglik`` excludes the emission shifts."""

    loglik: np.ndarray  # (K, S)
    gamma: np.ndarray  # (K, S, Tp, H), normalised over H at every step (padding included)
    xi_sum: np.ndarray  # (K, H, H), expected transition counts summed over sequences


def loglikelihood(log_b, startprob, transmat):
    """Log-likelihood (K, S) of every lane by the blocked forward recursion."""
    b = np.exp(log_b)
    products, log_scale = _block_products(b, transmat)
    _, loglik, failed = _forward_block_starts(log_b[:, :, 0], startprob, products, log_scale)
    if failed.any():
        ks = np.nonzero(failed)
        loglik[ks] = _log_forward(log_b[ks], safe_log(startprob)[ks[0]],
                                  safe_log(transmat)[ks[0]])[0]
    return loglik


def forward_backward(log_b, startprob, transmat, valid_pair):
    """Posteriors of every lane.

    Parameters
    ----------
    log_b : (K, S, Tp, H) shifted log emission densities, 0 on padding
    startprob : (K, H)
    transmat : (K, H, H)
    valid_pair : (S, Tp - 1) bool, True where steps t and t+1 both lie inside the sequence
    """
    b = np.exp(log_b)
    products, log_scale = _block_products(b, transmat)
    alpha_starts, loglik, failed = _forward_block_starts(log_b[:, :, 0], startprob, products,
                                                         log_scale)
    beta_ends, failed_back = _backward_block_ends(products, log_scale)
    alpha, failed_fill = _fill_forward(alpha_starts, b, transmat)
    beta, failed_fill_back = _fill_backward(beta_ends, b, transmat)
    failed |= failed_back | failed_fill | failed_fill_back

    gamma = alpha * beta
    norm = gamma.sum(axis=-1)
    failed |= (norm < UNDERFLOW).any(axis=-1)
    gamma /= np.maximum(norm, TINY)[..., None]

    # xi_t(i, j) = alpha_t(i) a_ij b_{t+1}(j) beta_{t+1}(j) / sum_ij(...)  (Rabiner eq. 37)
    K, S, Tp, H = b.shape
    ahead = b[:, :, 1:] * beta[:, :, 1:]
    predicted = np.matmul(alpha[:, :, :-1].reshape(K, -1, H), transmat).reshape(K, S, Tp - 1, H)
    pair_norm = np.einsum("kstj,kstj->kst", predicted, ahead)
    failed |= ((pair_norm < UNDERFLOW) & valid_pair).any(axis=-1)
    weight = np.where(valid_pair & ~failed[..., None], 1.0 / np.maximum(pair_norm, TINY), 0.0)
    weighted = (alpha[:, :, :-1] * weight[..., None]).reshape(K, -1, H)
    xi_sum = transmat * np.matmul(weighted.transpose(0, 2, 1), ahead.reshape(K, -1, H))

    if failed.any():
        ks = np.nonzero(failed)
        loglik[ks], gamma[ks], xi_lanes = _log_forward_backward(
            log_b[ks], safe_log(startprob)[ks[0]], safe_log(transmat)[ks[0]], valid_pair[ks[1]])
        np.add.at(xi_sum, ks[0], xi_lanes)
    return Posteriors(loglik, gamma, xi_sum)


def viterbi(log_b, startprob, transmat, lengths):
    """Most likely hidden path of every sequence (Rabiner eqs. 32-35), one parameter set.

    Parameters
    ----------
    log_b : (S, Tp, H) log emission densities (any padding)
    startprob : (H,), transmat : (H, H)
    lengths : (S,) true lengths

    Returns
    -------
    log_prob : (S,) log-probability of each best path
    paths : (S, Tp) hidden positions (entries past a sequence's end are meaningless)
    """
    S, Tp, H = log_b.shape
    log_a = safe_log(transmat)
    delta = np.empty((S, Tp, H))
    backpointer = np.empty((S, Tp, H), dtype=np.intp)
    delta[:, 0] = safe_log(startprob) + log_b[:, 0]
    for t in range(1, Tp):
        scores = delta[:, t - 1, :, None] + log_a
        backpointer[:, t] = scores.argmax(axis=1)
        delta[:, t] = np.take_along_axis(scores, backpointer[:, t, None], axis=1)[:, 0]
        delta[:, t] += log_b[:, t]
    lanes = np.arange(S)
    last = np.asarray(lengths) - 1
    final = delta[lanes, last]
    paths = np.zeros((S, Tp), dtype=np.intp)
    state = final.argmax(axis=1)
    for t in range(Tp - 1, -1, -1):
        ended_here = last == t
        running = last > t
        state = np.where(ended_here, delta[:, t].argmax(axis=1), state)
        if t + 1 < Tp:
            follow = backpointer[lanes, t + 1, paths[:, t + 1]]
            state = np.where(running, follow, state)
        paths[:, t] = state
    return final.max(axis=1), paths


def _block_products(b, transmat):
    """Row-scaled block products P_j of M_t = A diag(b_t) and their row log scales."""
    K, S, Tp, H = b.shape
    L = block_length(Tp)
    n_blocks = (Tp - 1) // L
    if n_blocks * L != Tp - 1 or n_blocks == 0:
        raise ValueError(f"sequences must be padded to padded_length(), got length {Tp}")
    inner = b[:, :, 1:].reshape(K, S, n_blocks, L, H)
    products = transmat[:, None, None] * inner[:, :, :, 0, None, :]
    log_scale = np.zeros((K, S, n_blocks, H))
    _normalise_rows(products, log_scale)
    flat = products.reshape(K, -1, H)
    for step in range(1, L):
        flat = np.matmul(flat, transmat)
        products = flat.reshape(K, S, n_blocks, H, H)
        products *= inner[:, :, :, step, None, :]
        _normalise_rows(products, log_scale)
    return products, log_scale


def _normalise_rows(products, log_scale):
    rows = products.sum(axis=-1)
    log_scale += safe_log(rows)
    products /= np.maximum(rows, TINY)[..., None]


def _forward_block_starts(log_b0, startprob, products, log_scale):
    """Normalised alpha at t = 0, L, 2L, ... and the log-likelihood (without shifts)."""
    K, S, n_blocks, H = log_scale.shape
    alpha_starts = np.empty((K, S, n_blocks + 1, H))
    alpha_starts[:, :, 0], loglik, failed = _normalise_log(
        safe_log(startprob)[:, None, :] + log_b0)
    for j in range(n_blocks):
        weights, offset, bad = _normalise_log(
            safe_log(alpha_starts[:, :, j]) + log_scale[:, :, j], total=False)
        following = np.matmul(weights[..., None, :], products[:, :, j])[..., 0, :]
        total = following.sum(axis=-1)
        alpha_starts[:, :, j + 1] = following / np.maximum(total, TINY)[..., None]
        loglik += offset + np.log(np.maximum(total, TINY))
        failed |= bad
    return alpha_starts, loglik, failed


def _backward_block_ends(products, log_scale):
    """beta at t = nL, (n-1)L, ..., 0, each scaled to maximum 1."""
    K, S, n_blocks, H = log_scale.shape
    beta_ends = np.empty((K, S, n_blocks + 1, H))
    beta_ends[:, :, n_blocks] = 1.0
    failed = np.zeros((K, S), dtype=bool)
    for j in range(n_blocks - 1, -1, -1):
        following = np.matmul(products[:, :, j], beta_ends[:, :, j + 1, :, None])[..., 0]
        beta_ends[:, :, j], _, bad = _normalise_log(safe_log(following) + log_scale[:, :, j],
                                                    total=False)
        failed |= bad
    return beta_ends, failed


def _normalise_log(log_values, total=True):
    """exp(log_values - offset) scaled to sum 1 (total) or maximum 1, the offset, failures."""
    offset = log_values.max(axis=-1)
    bad = ~np.isfinite(offset)
    offset = np.where(bad, 0.0, offset)
    values = np.exp(log_values - offset[..., None])
    if total:
        norm = values.sum(axis=-1)
        values /= np.maximum(norm, TINY)[..., None]
        offset = offset + np.log(np.maximum(norm, TINY))
    return values, offset, bad


def _fill_forward(alpha_starts, b, transmat):
    """Normalised alpha at every step from the block starts (all blocks at once)."""
    K, S, Tp, H = b.shape
    n_blocks = alpha_starts.shape[2] - 1
    L = (Tp - 1) // n_blocks
    alpha = np.empty_like(b)
    alpha[:, :, 0] = alpha_starts[:, :, 0]
    inside = alpha[:, :, 1:].reshape(K, S, n_blocks, L, H)
    emissions = b[:, :, 1:].reshape(K, S, n_blocks, L, H)
    current = alpha_starts[:, :, :n_blocks]
    failed = np.zeros((K, S), dtype=bool)
    for step in range(L - 1):
        current = np.matmul(current.reshape(K, -1, H), transmat).reshape(K, S, n_blocks, H)
        current *= emissions[:, :, :, step]
        failed |= _normalise_sum(current)
        inside[:, :, :, step] = current
    inside[:, :, :, L - 1] = alpha_starts[:, :, 1:]
    return alpha, failed


def _fill_backward(beta_ends, b, transmat):
    """beta at every step (each scaled to sum 1) from the block ends."""
    K, S, Tp, H = b.shape
    n_blocks = beta_ends.shape[2] - 1
    L = (Tp - 1) // n_blocks
    transposed = np.ascontiguousarray(transmat.transpose(0, 2, 1))
    beta = np.empty_like(b)
    beta[:, :, 0] = beta_ends[:, :, 0]
    inside = beta[:, :, 1:].reshape(K, S, n_blocks, L, H)
    emissions = b[:, :, 1:].reshape(K, S, n_blocks, L, H)
    current = beta_ends[:, :, 1:]
    inside[:, :, :, L - 1] = current
    failed = np.zeros((K, S), dtype=bool)
    for step in range(L - 2, -1, -1):
        ahead = emissions[:, :, :, step + 1] * current
        current = np.matmul(ahead.reshape(K, -1, H), transposed).reshape(K, S, n_blocks, H)
        failed |= _normalise_sum(current)
        inside[:, :, :, step] = current
    return beta, failed


def _normalise_sum(vectors):
    """Scale (K, S, n_blocks, H) vectors to sum 1 in place; lanes where a sum underflowed."""
    norm = vectors.sum(axis=-1)
    vectors /= np.maximum(norm, TINY)[..., None]
    return (norm < UNDERFLOW).any(axis=-1)


def _logsumexp(values, axis):
    offset = values.max(axis=axis, keepdims=True)
    offset = np.where(np.isfinite(offset), offset, 0.0)
    summed = np.exp(values - offset).sum(axis=axis, keepdims=True)
    return np.squeeze(safe_log(summed) + offset, axis=axis)


def _log_forward(log_b, log_pi, log_a):
    """Log-space forward recursion for lanes (n, Tp, H) with their own parameters."""
    n, Tp, H = log_b.shape
    log_alpha = np.empty((n, Tp, H))
    log_alpha[:, 0] = log_pi + log_b[:, 0]
    for t in range(1, Tp):
        log_alpha[:, t] = _logsumexp(log_alpha[:, t - 1, :, None] + log_a, axis=1) + log_b[:, t]
    return _logsumexp(log_alpha[:, -1], axis=-1), log_alpha


def _log_forward_backward(log_b, log_pi, log_a, valid_pair):
    """Exact log-space posteriors for lanes that underflowed in the scaled recursion."""
    n, Tp, H = log_b.shape
    loglik, log_alpha = _log_forward(log_b, log_pi, log_a)
    log_beta = np.empty((n, Tp, H))
    log_beta[:, -1] = 0.0
    for t in range(Tp - 2, -1, -1):
        ahead = log_b[:, t + 1] + log_beta[:, t + 1]
        log_beta[:, t] = _logsumexp(log_a + ahead[:, None, :], axis=2)
    log_gamma = log_alpha + log_beta
    gamma = np.exp(log_gamma - _logsumexp(log_gamma, axis=-1)[..., None])
    log_xi = (log_alpha[:, :-1, :, None] + log_a[:, None]
              + (log_b[:, 1:] + log_beta[:, 1:])[:, :, None, :] - loglik[:, None, None, None])
    xi = np.where(valid_pair[:, :, None, None], np.exp(log_xi), 0.0)
    return loglik, gamma, xi.sum(axis=1)
