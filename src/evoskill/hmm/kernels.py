"""Forward-backward and Viterbi recursions batched over restarts and sequences.

Arrays are time-major ``(Tp, K, S, H)``: Tp steps (sequences padded to the longest), K
parameter sets (restarts), S sequences, H hidden positions; a lane is one (restart,
sequence).  Padding carries the log-emission 0 and gets the posterior 0.  Emissions are passed
shifted per sample by their maximum over states (``log_b <= 0``, the caller adds the shifts
back to the log-likelihood), so with scaling (Rabiner 1989, sec. V.A) the forward mass only
shrinks between rescalings.  A lane whose mass falls below ``UNDERFLOW`` between rescalings
-- e.g. a sequence that no allowed path explains -- is flagged and recomputed in log space,
which is exact for any range.  So is a lane that may have lost a path below the double range
without any sum underflowing (``LOG_SAFE_MARGIN``, ``_compiled.PRECISION_LIMIT``): in a chain,
a path dropped at one step can be the only one that explains the samples after it.

Two implementations give the same results, up to round-off:

* compiled kernels (numba, :mod:`evoskill.hmm._compiled`, the default): each lane's time
  loop runs inside one compiled function, over the lane's true length, compiled once per H and
  rescaled whenever the forward or backward sum falls below ``_compiled.RESCALE_BELOW``.
  Chains (left-right and symmetric models, see :func:`is_chain`) run recursions that leave
  the structural zeros out, O(H) per step instead of O(H^2), with the same results;
* the numpy recursions below: the forward recursion and the backward one (run in reversed
  time) share one Python loop, each step one matrix product and one multiplication on a
  contiguous ``(K, S, 2H)`` slab holding both, so the per-step interpreter cost is paid once
  for every lane and direction.  On padding (emission probability 1 in every state) the
  forward mass is unchanged, since transition rows sum to 1, and the backward variable is 1
  at every sequence's true end, so the recursions need no masks.  Rescaling every
  ``RESCALE_EVERY`` steps instead of every step saves most of the per-step cost; posteriors
  are normalised per step, so they do not depend on the scaling.

``EVOSKILL_KERNELS=numpy`` in the environment (read at import) or ``kernels.BACKEND =
"numpy"`` selects the numpy recursions.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

BACKENDS = ("numba", "numpy")
BACKEND = os.environ.get("EVOSKILL_KERNELS", "numba")

TINY = np.finfo(float).tiny
# A rescaling factor below this means the scaled recursion may have lost precision. Above it,
# the largest entry of the scaled vector (at least factor / H) is a normal double with full
# precision, and entries that are subnormal weigh less than 1e-26 of the sum.  Bad candidates
# (a left-right or symmetric chain that cannot follow the data) fall below 1e-200 often, and
# with a threshold there the exact log-space lanes took 60 % of such an evaluation.
UNDERFLOW = 1e-280
RESCALE_EVERY = 16
# The compiled kernels take exp(max(log_b, EXP_FLOOR)): their exp builds 2^k in the exponent
# bits, which needs k >= -1022 (a normal double), and a third of the emissions of a fitted
# model often lie below -745 nats, where exp would underflow anyway.
# What the floor adds is bounded with the other losses below the double range
# (LOG_SAFE_MARGIN below); a lane where they could matter is recomputed in log space from the
# exact log_b.
EXP_FLOOR = -700.0
# Losses below the double range (a dropped or floored emission, a rounded subnormal) change a
# step's forward variables by at most H^2 1e-303 of the unscaled mass, itself at most 1: a lane
# whose log-likelihood (shifts excluded) is below log(n H^2) + LOG_SAFE_MARGIN might have lost
# more than 1e-13 of its likelihood. Such lanes are checked further by their backward variables
# (_lost_paths here, _compiled.PRECISION_LIMIT in the compiled kernels).
LOG_SAFE_MARGIN = np.log(1e-290)
# The numpy recursions rescale every RESCALE_EVERY steps, so between rescalings the mass may
# fall to UNDERFLOW, and a subnormal's round-off (5e-324) is then up to 5e-44 of it: their
# check (_lost_paths) allows a smaller ratio than the compiled kernels' PRECISION_LIMIT, one
# that keeps the loss below 1e-13 of the likelihood for H <= 100 and up to 1e6 steps.
NUMPY_PRECISION_LIMIT = 1e20


def last_axis_max(values):
    """Maximum over a short last axis (far faster than ``max(axis=-1)`` for H ~ 10)."""
    out = values[..., 0].copy()
    for column in range(1, values.shape[-1]):
        np.maximum(out, values[..., column], out=out)
    return out


def last_axis_sum(values):
    """Sum over a short last axis, as a matrix-vector product."""
    return values @ np.ones(values.shape[-1])


def safe_log(p):
    """log p with log 0 = -inf, without a floating-point warning."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, -np.inf)
    np.log(p, out=out, where=p > 0)
    return out


class Workspace:
    """Arrays kept between calls of the same shapes.

    Fresh large arrays come from the operating system as untouched pages, and filling them
    costs as much as the arithmetic done in them; an EM loop reuses one workspace.
    """

    def __init__(self):
        self._arrays = {}

    def array(self, name, shape):
        array = self._arrays.get(name)
        if array is None or array.shape != shape:
            array = self._arrays[name] = np.empty(shape)
        return array


@dataclass
class Posteriors:
    """Result of a forward-backward pass; ``loglik`` excludes the emission shifts."""

    loglik: np.ndarray  # (K, S)
    gamma: np.ndarray  # (Tp, K, S, H), normalised over H inside sequences, 0 on padding
    xi_sum: np.ndarray  # (K, H, H), expected transition counts summed over sequences


def compiled():
    """The compiled kernels module, or None when the numpy recursions are selected."""
    if BACKEND not in BACKENDS:
        raise ValueError(f"EVOSKILL_KERNELS must be one of {BACKENDS}, got {BACKEND!r}")
    return _import_compiled() if BACKEND == "numba" else None


@functools.cache
def _import_compiled():
    from . import _compiled  # numba compiles (or loads its cache) on first use

    return _compiled


def shift_emissions(log_hidden, rows, valid, n_sequences, workspace, chain=False):
    """Emissions shifted by their maximum over hidden positions, time-major, 0 on padding.

    ``log_hidden`` (K, n, H) holds the samples of a grid (see sequences.Grid) in the order
    of X, ``rows`` (n,) their grid rows (t * S + s) and ``valid`` (padded * S,) marks the
    rows holding samples.  Returns log_b (Tp, K, S, H), living in the workspace until the
    next call, and the shifts (K, padded * S) on the grid, 0 on padding.  ``chain``: the
    transitions are a chain (:func:`is_chain`), whose recursions use the kernel for any H.
    """
    K, _, H = log_hidden.shape
    log_b = workspace.array("log_b", (valid.size // n_sequences, K, n_sequences, H))
    shift = np.zeros((K, valid.size))
    fast = compiled()
    if fast is not None:
        fast.specialised(H, chain).shift_emissions(np.ascontiguousarray(log_hidden),
                                                   np.ascontiguousarray(rows, dtype=np.intp),
                                                   np.ascontiguousarray(valid), log_b, shift)
        return log_b, shift
    shift[:, rows] = last_axis_max(log_hidden)
    shifted = np.zeros((K, valid.size, H))
    shifted[:, rows] = log_hidden - shift[:, rows, None]
    log_b[:] = shifted.reshape(K, -1, n_sequences, H).transpose(1, 0, 2, 3)
    return log_b, shift


_NO_GAMMA, _NO_XI = np.empty((0, 0, 0, 0)), np.empty((0, 0, 0))  # what a likelihood leaves alone


def loglikelihood(log_b, startprob, transmat, lengths):
    """Log-likelihood (K, S) of every lane by the scaled forward recursion.

    ``lengths`` (S,) are the true sequence lengths.
    """
    fast = compiled()
    if fast is not None:
        loglik = np.empty(log_b.shape[1:3])
        log_b, startprob, transmat, lengths = _contiguous(log_b, startprob, transmat, lengths)
        chain = is_chain(transmat)
        fast.specialised(log_b.shape[-1], chain).lanes(log_b, startprob, transmat, lengths, chain,
                                                       False, _NO_GAMMA, _NO_XI, loglik,
                                                       _lane_scratch(Workspace(), log_b.shape, fast))
        return loglik
    b = np.exp(log_b)
    loglik, failed = _recurse(np.empty_like(b), np.empty_like(b), log_b[0], b, startprob,
                              transmat, n_chains=1)
    if failed.any():
        k, s = np.nonzero(failed)
        loglik[k, s] = _log_forward(log_b[:, k, s].transpose(1, 0, 2),
                                    safe_log(startprob)[k], safe_log(transmat)[k])[0]
    # Lanes the forward bound cannot clear get the backward check of forward_backward (which
    # recomputes them in log space if it finds a possible loss).
    uncertain = _may_have_lost(loglik, lengths, log_b.shape[-1]) & ~failed
    for k in np.flatnonzero(uncertain.any(axis=1)):
        s = np.flatnonzero(uncertain[k])
        loglik[k, s] = forward_backward(log_b[:, k:k + 1][:, :, s], startprob[k:k + 1],
                                        transmat[k:k + 1], np.asarray(lengths)[s]).loglik[0]
    return loglik


def _lost_paths(predicted, b, alpha, beta, norm, lengths):
    """Lanes (K, S) whose scaled recursions may have lost a path below the double range.

    As in the compiled kernels (``_compiled.PRECISION_LIMIT``): at a step t >= 1, the mass
    carried into the step (``sum(alpha_{t-1}) = sum(predicted_t)``, brought to alpha_t's scale)
    times the best backward variable must not exceed the posterior normaliser by
    ``NUMPY_PRECISION_LIMIT``.
    """
    predicted, b, alpha, beta, norm = predicted[1:], b[1:], alpha[1:], beta[1:], norm[1:]
    unscaled = last_axis_sum(predicted * b)
    carried = last_axis_sum(predicted) * last_axis_sum(alpha) / np.maximum(unscaled, TINY)
    risky = carried * last_axis_max(beta) > NUMPY_PRECISION_LIMIT * norm
    inside = np.arange(1, risky.shape[0] + 1)[:, None] < np.asarray(lengths)[None, :]
    return (risky & inside[:, None, :]).any(axis=0)


def _may_have_lost(loglik, lengths, H):
    """Lanes (K, S) whose scaled recursion may have lost more than 1e-13 of the likelihood."""
    return loglik < np.log(np.asarray(lengths) * H * H) + LOG_SAFE_MARGIN


def is_chain(transmat):
    """Whether every matrix of ``transmat`` (K, H, H) allows only ``i -> i`` and ``i -> i + 1``
    (left-right and symmetric topologies).

    Baum-Welch keeps structural zeros exactly (the re-estimate of a_ij is proportional to
    a_ij), so a chain stays a chain for the whole fit.
    """
    rows, columns = np.nonzero(np.any(transmat != 0.0, axis=0))
    offsets = columns - rows
    return bool(offsets.size and offsets.min() >= 0 and offsets.max() <= 1)


def forward_backward(log_b, startprob, transmat, lengths, workspace=None):
    """Posteriors of every lane.

    Parameters
    ----------
    log_b : (Tp, K, S, H) shifted log emission densities, 0 on padding
    startprob : (K, H)
    transmat : (K, H, H)
    lengths : (S,) true sequence lengths
    workspace : Workspace, optional; the returned gamma lives in it until the next call
    """
    space = Workspace() if workspace is None else workspace
    Tp, K, S, H = log_b.shape
    fast = compiled()
    if fast is not None:
        gamma = space.array("gamma", log_b.shape)
        xi_sum, loglik = np.empty((K, H, H)), np.empty((K, S))
        log_b, startprob, transmat, lengths = _contiguous(log_b, startprob, transmat, lengths)
        chain = is_chain(transmat)
        fast.specialised(H, chain).lanes(log_b, startprob, transmat, lengths, chain, True,
                                         gamma, xi_sum, loglik, _lane_scratch(space, log_b.shape, fast))
        return Posteriors(loglik, gamma, xi_sum)
    valid_pair = np.arange(Tp - 1)[:, None] < (np.asarray(lengths)[None, :] - 1)
    # One loop runs both recursions (Rabiner eqs. 20, 25), side by side in the last axis:
    # forwards alpha_t = (alpha_{t-1} A) * b_t; backwards beta_t = u_{t+1} A^T and
    # u_t = beta_t * b_t, in reversed time.
    paired = space.array("paired", (Tp, K, S, 2 * H))
    np.exp(log_b, out=paired[..., :H])
    paired[..., H:] = paired[::-1, ..., :H]
    both = np.zeros((K, 2 * H, 2 * H))
    both[:, :H, :H] = transmat
    both[:, H:, H:] = transmat.transpose(0, 2, 1)
    after, before = space.array("after", paired.shape), space.array("before", paired.shape)
    loglik, failed = _recurse(after, before, log_b[0], paired, startprob, both, n_chains=2)
    alpha, beta = after[..., :H], before[::-1, ..., H:]
    gamma = np.multiply(alpha, beta, out=space.array("gamma", log_b.shape))
    norm = last_axis_sum(gamma)
    failed |= (norm < UNDERFLOW).any(axis=0)
    failed |= _lost_paths(before[..., :H], paired[..., :H], alpha, beta, norm, lengths)
    gamma /= np.maximum(norm, TINY)[..., None]
    # xi_t(i, j) = alpha_t(i) a_ij u_{t+1}(j) / sum_i alpha_t(i) beta_t(i)  (Rabiner eq. 37)
    weight = np.where(valid_pair[:, None, :] & ~failed, 1.0 / np.maximum(norm[:-1], TINY), 0.0)
    # Pair t with u_{t+1}, stored at reversed step Tp-2-t: walk alpha backwards instead of
    # copying u, so that both operands of the product are plain strided views.
    weighted = np.multiply(alpha[-2::-1], weight[::-1, ..., None],
                           out=space.array("weighted", (Tp - 1, K, S, H)))
    following = after[:-1, ..., H:]
    counts = np.stack([weighted[:, k].reshape(-1, H).T @ following[:, k].reshape(-1, H)
                       for k in range(K)])
    xi_sum = transmat * counts
    if failed.any():
        k, s = np.nonzero(failed)
        loglik[k, s], lane_gamma, lane_xi = _log_forward_backward(
            log_b[:, k, s].transpose(1, 0, 2), safe_log(startprob)[k], safe_log(transmat)[k],
            valid_pair[:, s].T)
        gamma[:, k, s] = lane_gamma.transpose(1, 0, 2)
        np.add.at(xi_sum, k, lane_xi)
    padding = np.arange(Tp)[:, None] >= np.asarray(lengths)[None, :]
    if padding.any():
        gamma.transpose(0, 2, 1, 3)[padding] = 0.0
    return Posteriors(loglik, gamma, xi_sum)


def viterbi(log_b, startprob, transmat, lengths):
    """Most likely hidden path of every sequence (Rabiner eqs. 32-35), one parameter set.

    Parameters
    ----------
    log_b : (Tp, S, H) log emission densities (any padding)
    startprob : (H,), transmat : (H, H)
    lengths : (S,) true lengths

    Returns
    -------
    log_prob : (S,) log-probability of each best path
    paths : (Tp, S) hidden positions (entries past a sequence's end are meaningless)
    """
    Tp, S, H = log_b.shape
    fast = compiled()
    if fast is not None:
        log_prob, paths = np.empty(S), np.empty((Tp, S), dtype=np.intp)
        fast.viterbi(*_contiguous(log_b, startprob, transmat, lengths), log_prob, paths)
        return log_prob, paths
    log_a = safe_log(transmat)
    delta = np.empty((Tp, S, H))
    backpointer = np.empty((Tp, S, H), dtype=np.intp)
    delta[0] = safe_log(startprob) + log_b[0]
    for t in range(1, Tp):
        scores = delta[t - 1, :, :, None] + log_a
        backpointer[t] = scores.argmax(axis=1)
        scores.max(axis=1, out=delta[t])
        delta[t] += log_b[t]
    lanes = np.arange(S)
    last = np.asarray(lengths) - 1
    final = delta[last, lanes]
    paths = np.zeros((Tp, S), dtype=np.intp)
    state = final.argmax(axis=1)
    for t in range(Tp - 1, -1, -1):
        state = np.where(last == t, delta[t].argmax(axis=1), state)
        if t + 1 < Tp:
            state = np.where(last > t, backpointer[t + 1, lanes, paths[t + 1]], state)
        paths[t] = state
    return final.max(axis=1), paths


def _lane_scratch(workspace, shape, fast):
    """The compiled recursions' scratch for emissions log_b of ``shape`` (Tp, K, S, H)."""
    return workspace.array("lanes", (fast.lane_scratch_size(shape[0], shape[-1]),))


def _contiguous(log_b, startprob, transmat, lengths):
    """The kernels' arguments in the one memory layout they are compiled for."""
    return (np.ascontiguousarray(log_b, dtype=float), np.ascontiguousarray(startprob, dtype=float),
            np.ascontiguousarray(transmat, dtype=float),
            np.ascontiguousarray(lengths, dtype=np.intp))


def _recurse(after, before, log_b0, b, startprob, matrices, n_chains):
    """Scaled recursions z_t = (z_{t-1} M) * b_t for chains side by side, in place.

    ``after``, ``before`` and ``b`` are (Tp, K, S, n_chains * H) and ``matrices``
    (K, n_chains * H, n_chains * H) block-diagonal: ``before[t] = after[t-1] M`` and
    ``after[t] = before[t] * b[t]``, ``before[0] = 1``.  The first chain is the forward one
    and starts from startprob * b_0 (in log space: the allowed start states may all be
    improbable); the others start from b_0.  Every RESCALE_EVERY steps (and at the last)
    each chain of ``after[t]`` is rescaled to sum 1.

    Returns the forward log-likelihood without shifts and the lanes that underflowed.
    """
    Tp, K, S, width = b.shape
    H = width // n_chains
    before[0] = 1.0
    after[0] = b[0]
    after[0, ..., :H], loglik, failed = _normalise_log(safe_log(startprob)[:, None, :] + log_b0)
    rescaled = [t for t in range(1, Tp) if t % RESCALE_EVERY == 0 or t == Tp - 1]
    factors = np.empty((len(rescaled), K, S, n_chains))
    chain_of = np.repeat(np.eye(n_chains), H, axis=0)  # (width, n_chains) indicator
    product = np.matmul
    if K == 1:  # plain 2-D products are cheaper than stacked ones
        after, before, b, matrices, factors = after[:, 0], before[:, 0], b[:, 0], matrices[0], \
            factors[:, 0]
        product = np.dot
    position = 0
    next_rescale = rescaled[0] if rescaled else Tp
    multiply = np.multiply
    # Per-step views made once: indexing inside the loop costs as much as the arithmetic.
    after_steps, before_steps, b_steps = list(after), list(before), list(b)
    previous = after_steps[0]
    for t in range(1, Tp):
        current, predicted = after_steps[t], before_steps[t]
        product(previous, matrices, out=predicted)
        multiply(predicted, b_steps[t], out=current)
        previous = current
        if t == next_rescale:
            factor = factors[position]
            np.matmul(current, chain_of, out=factor)
            factor += TINY  # never zero; negligible otherwise
            chains = current.reshape(current.shape[:-1] + (n_chains, H))
            chains /= factor[..., None]
            position += 1
            next_rescale = rescaled[position] if position < len(rescaled) else Tp
    if rescaled:
        factors = factors.reshape(len(rescaled), K, S, n_chains)
        failed |= (factors < UNDERFLOW).any(axis=(0, 3))
        loglik += np.log(factors[..., 0]).sum(axis=0)
    return loglik, failed


def _normalise_log(log_values):
    """exp(log_values) scaled to sum 1 over the last axis, the log normaliser, failures."""
    offset = last_axis_max(log_values)
    bad = ~np.isfinite(offset)
    offset = np.where(bad, 0.0, offset)
    values = np.exp(log_values - offset[..., None])
    norm = last_axis_sum(values)
    values /= np.maximum(norm, TINY)[..., None]
    return values, offset + np.log(np.maximum(norm, TINY)), bad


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
