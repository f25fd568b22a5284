"""Compiled (numba) recursions: the time loop runs inside one compiled function per call.

Same inputs and results as the numpy recursions of :mod:`evoskill.hmm.kernels` (see there for
the layout, padding and emission shift).  Lanes (restart, sequence) are processed one after
the other, each over its true length only; both recursions are rescaled (Rabiner 1989,
sec. V.A) whenever their sum falls below ``RESCALE_BELOW``, the backward one by its own sum,
so neither can overflow.  A lane whose sum or posterior normaliser falls below ``UNDERFLOW``,
or that may have lost a path below the double range (``PRECISION_LIMIT``), is recomputed in
log space, which is exact for any range; the log-space recursions sum over
the allowed moves only (finite log transitions), so a chain's lane costs O(H) per step there
too.

The kernels are single-threaded: the search already runs one worker process per core.
Compiled code is cached next to this file (or in numba's user cache directory); where
neither is writable, it is compiled once per process instead.
"""

from __future__ import annotations

import collections
import functools
import math
import os
import platform
import sys

if "numba" not in sys.modules:  # numba reads its thread count once, at import
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numba
import numpy as np
from llvmlite import ir
from numba.cpython.unsafe.tuple import tuple_setitem
from numba.extending import intrinsic
from numba.np.unsafe.ndarray import to_fixed_tuple

UNDERFLOW = 1e-280  # the threshold of evoskill.hmm.kernels (this module must not import it)
EXP_FLOOR = -700.0  # kernels.EXP_FLOOR: the kernels take exp(max(log_b, EXP_FLOOR))
# A sum of the forward or backward variables is rescaled to 1 only below this, far above
# UNDERFLOW.  Neither can overflow: emissions are at most 1 and transition rows sum to 1, so
# the forward sum and the largest backward variable never grow.
RESCALE_BELOW = 1e-20
# The scaled recursions lose what falls below the double range: an emission below e^-745 is 0,
# one below e^-700 is raised to e^-700 (kernels.EXP_FLOOR), products of subnormals round. Per
# step, that changes a forward variable by at most H * 1e-303 of the mass carried into the step
# (RESCALE_BELOW bounds that mass from below). In an ergodic model such a loss never matters:
# a path can leave a poorly explained state at once. In a chain (or a fitted model whose
# transitions have vanished) a path dropped at step t can be the only one that explains the
# samples after t, and the scaled recursion then follows a far less likely path without any
# sum underflowing. So a lane is recomputed in log space when, at some step, the carried mass
# times the best backward variable exceeds the posterior normaliser by PRECISION_LIMIT: then
# what was dropped could weigh more than 1e-13 of the likelihood (for H <= 100 and up to 1e6
# steps).
PRECISION_LIMIT = 1e280
# Without a backward pass (loglikelihood), the unscaled forward and backward variables are at
# most 1 (emissions shifted to at most 1), so the loss is at most n H^2 1e-303 of the likelihood
# e^loglik: below 1e-13 of it when loglik >= log(n H^2) + LOG_SAFE_MARGIN.
LOG_SAFE_MARGIN = np.log(1e-290)


def _jit(function=None, **options):
    if function is None:  # used as @_jit(option=...)
        return functools.partial(_jit, **options)
    try:
        return numba.njit(cache=True, nogil=True, **options)(function)
    except RuntimeError:  # no writable cache location (read-only install)
        return numba.njit(cache=False, nogil=True, **options)(function)


def _inline(function):
    """Compiled into each caller (inlined in numba's IR), so that the number of hidden
    positions ``H`` the caller passes is a compile-time constant there (see specialised)."""
    return _jit(function, inline="always")


# ------------------------------------------------------------------ subnormals
# The forward, backward and posterior values of improbable states fall below 1e-300, and
# products of them are subnormal: on x86 every operation on a subnormal costs tens of cycles.
# On the Robonaut demo's SF+SM+T model (6 states, fitted) the recursions took 97 ns per step,
# 47 with subnormals flushed to zero, the same as on emissions that never underflow
# (measured). So the recursions (``lanes``) run with MXCSR's flush-to-zero and
# denormals-are-zero bits set, and restore the caller's MXCSR on return. A flushed value is
# below 2.2e-308 of a step's mass of at least RESCALE_BELOW: far below the losses that
# PRECISION_LIMIT already neglects.
FLUSH_SUBNORMALS = 0x8040  # MXCSR bits FTZ (15) and DAZ (6)
_I32, _BYTE_POINTER = ir.IntType(32), ir.IntType(8).as_pointer()


def _mxcsr_call(builder, name, slot):
    function = builder.module.declare_intrinsic(
        name, fnty=ir.FunctionType(ir.VoidType(), [_BYTE_POINTER]))
    builder.call(function, [builder.bitcast(slot, _BYTE_POINTER)])


@intrinsic
def _read_mxcsr(typingctx):
    def codegen(context, builder, signature, args):
        slot = builder.alloca(_I32)
        _mxcsr_call(builder, "llvm.x86.sse.stmxcsr", slot)
        return builder.load(slot)
    return numba.types.uint32(), codegen


@intrinsic
def _write_mxcsr(typingctx, value):
    def codegen(context, builder, signature, args):
        slot = builder.alloca(_I32)
        builder.store(args[0], slot)
        _mxcsr_call(builder, "llvm.x86.sse.ldmxcsr", slot)
        return context.get_dummy_value()
    return numba.types.void(numba.types.uint32), codegen


if platform.machine().lower() in ("x86_64", "amd64"):
    @_inline
    def _flush_subnormals():
        """Sets MXCSR's flush bits; returns the caller's MXCSR for :func:`_restore`."""
        caller = _read_mxcsr()
        _write_mxcsr(caller | np.uint32(FLUSH_SUBNORMALS))
        return caller

    @_inline
    def _restore(caller):
        _write_mxcsr(caller)
else:  # other processors keep their flush bits elsewhere (ARM: FPCR): left alone
    @_inline
    def _flush_subnormals():
        return np.uint32(0)

    @_inline
    def _restore(caller):
        pass


# ------------------------------------------------------------------ log-space helpers
@_jit
def _logsumexp(values):
    peak = values.max()
    if not np.isfinite(peak):
        return peak
    total = 0.0
    for v in values:
        if v != -np.inf:
            total += np.exp(v - peak)
    return peak + np.log(total)


@_jit
def _allowed_moves(log_a):
    """For every position, the positions it may come from (``sources[j, :n_sources[j]]``)
    and go to (``targets[i, :n_targets[i]]``), ascending: the finite entries of ``log_a``.
    The log-space recursions loop over these only, so a chain's step costs O(H)."""
    H = log_a.shape[0]
    sources = np.empty((H, H), dtype=np.intp)
    targets = np.empty((H, H), dtype=np.intp)
    n_sources = np.zeros(H, dtype=np.intp)
    n_targets = np.zeros(H, dtype=np.intp)
    for i in range(H):
        for j in range(H):
            if log_a[i, j] != -np.inf:
                sources[j, n_sources[j]] = i
                n_sources[j] += 1
                targets[i, n_targets[i]] = j
                n_targets[i] += 1
    return sources, n_sources, targets, n_targets


@_jit
def _log_forward_lane(log_b, log_pi, log_a, n, log_alpha):
    """Log-space forward recursion (Rabiner eq. 20) of one lane; fills log_alpha[:n]."""
    H = log_pi.size
    sources, n_sources, _, _ = _allowed_moves(log_a)
    for j in range(H):
        log_alpha[0, j] = log_pi[j] + log_b[0, j]
    for t in range(1, n):
        for j in range(H):
            peak = -np.inf
            for m in range(n_sources[j]):
                i = sources[j, m]
                peak = max(peak, log_alpha[t - 1, i] + log_a[i, j])
            if peak == -np.inf:
                log_alpha[t, j] = -np.inf
                continue
            total = 0.0
            for m in range(n_sources[j]):
                i = sources[j, m]
                value = log_alpha[t - 1, i] + log_a[i, j]
                if value != -np.inf:
                    total += np.exp(value - peak)
            log_alpha[t, j] = peak + np.log(total) + log_b[t, j]
    return _logsumexp(log_alpha[n - 1])


@_jit
def _log_forward_backward_lane(log_b, log_pi, log_a, n, gamma, xi):
    """Exact log-space posteriors of one lane: gamma[:n] is set, xi (H, H) incremented."""
    H = log_pi.size
    log_alpha = np.empty((n, H))
    log_beta = np.empty((n, H))
    loglik = _log_forward_lane(log_b, log_pi, log_a, n, log_alpha)
    _, _, targets, n_targets = _allowed_moves(log_a)
    log_beta[n - 1] = 0.0
    for t in range(n - 2, -1, -1):  # Rabiner eq. 25
        for i in range(H):
            peak = -np.inf
            for m in range(n_targets[i]):
                j = targets[i, m]
                peak = max(peak, log_a[i, j] + log_b[t + 1, j] + log_beta[t + 1, j])
            if peak == -np.inf:
                log_beta[t, i] = -np.inf
                continue
            total = 0.0
            for m in range(n_targets[i]):
                j = targets[i, m]
                value = log_a[i, j] + log_b[t + 1, j] + log_beta[t + 1, j]
                if value != -np.inf:
                    total += np.exp(value - peak)
            log_beta[t, i] = peak + np.log(total)
    terms = np.empty(H)
    for t in range(n):
        for i in range(H):
            terms[i] = log_alpha[t, i] + log_beta[t, i]
        norm = _logsumexp(terms)
        for i in range(H):
            gamma[t, i] = np.exp(terms[i] - norm)
    for t in range(n - 1):  # Rabiner eq. 37
        for i in range(H):
            for m in range(n_targets[i]):
                j = targets[i, m]
                xi[i, j] += np.exp(log_alpha[t, i] + log_a[i, j] + log_b[t + 1, j]
                                   + log_beta[t + 1, j] - loglik)
    return loglik


@_jit
def _safe_log(p):
    out = np.empty_like(p)
    for index in range(p.size):
        out.flat[index] = np.log(p.flat[index]) if p.flat[index] > 0 else -np.inf
    return out


# ------------------------------------------------------------------ scaled recursions
@_jit
def _start(log_b0, log_pi, alpha0):
    """alpha_0 = pi * b_0 scaled to sum 1, in log space (the allowed start states may all be
    improbable); returns its log normaliser, -inf if no start state is possible."""
    H = log_pi.size
    peak = -np.inf
    for j in range(H):
        peak = max(peak, log_pi[j] + log_b0[j])
    if not np.isfinite(peak):
        return -np.inf
    total = 0.0
    for j in range(H):
        alpha0[j] = np.exp(log_pi[j] + log_b0[j] - peak)
        total += alpha0[j]
    for j in range(H):
        alpha0[j] /= total
    return peak + np.log(total)


# exp(v) = 2^k exp(r) with k = round(v / ln 2) and |r| <= ln(2) / 2 (Cody-Waite range
# reduction with fdlibm's split of ln 2, e_exp.c); exp(r) by its Taylor series to degree 13,
# whose truncation error is below 4e-18 of the result; 2^k is written into the exponent bits.
# Every step vectorises (libm's exp does not): 1.5 against 8.3 ns per value on 250,000 values
# in [-745, 0], within one ulp of numpy's exp (benchmarks/results/speed-0.9.0.md).
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
INV_LN2 = 1.44269504088896338700e+00
# Adding 1.5 * 2^52 rounds a double below 2^51 in magnitude to the nearest integer, held in
# the low bits of the sum: its bits minus the constant's bits are that integer.
ROUND = 6755399441055744.0
ROUND_BITS = np.array([ROUND]).view(np.int64)[0]
TAYLOR = tuple(1.0 / math.factorial(power) for power in range(13, -1, -1))


@_jit(fastmath={"contract"})  # fused multiply-adds: faster, and rounded once
def _exp_floored(values, scale):
    """values = exp(max(values, EXP_FLOOR)) in place, for values <= 700; ``scale`` is scratch
    of the same size.  NaN stays NaN."""
    scale_bits = scale.view(np.int64)
    for i in range(values.size):
        v = values[i]
        if v < EXP_FLOOR:
            v = EXP_FLOOR
        rounded = v * INV_LN2 + ROUND
        scale[i] = rounded
        k = rounded - ROUND
        r = (v - k * LN2_HI) - k * LN2_LO
        p = 0.0
        for coefficient in TAYLOR:
            p = p * r + coefficient
        values[i] = p
    for i in range(values.size):
        scale_bits[i] = (scale_bits[i] - ROUND_BITS + 1023) << 52  # 2^k, k >= EXP_FLOOR / ln 2
        values[i] *= scale[i]


@_jit
def _exp_lane(log_b, k, s, n, lane, scale):
    """lane[:n] = exp(max(log_b[:n, k, s], EXP_FLOOR)): one lane's emissions, contiguous
    (``scale``: scratch of ``lane.size``)."""
    H = lane.shape[1]
    for t in range(n):
        for j in range(H):
            lane[t, j] = log_b[t, k, s, j]
    _exp_floored(lane.reshape(lane.size)[:n * H], scale[:n * H])


@_inline
def _scaled_forward(b, log_b0, log_pi, a, n, alpha, carried, H):
    """Scaled forward recursion (Rabiner eqs. 19-20, 91-92) over alpha[:n]; carried[t] is
    the mass of alpha[t - 1] in the scale of alpha[t] (see PRECISION_LIMIT).

    Returns the log-likelihood and whether a sum underflowed.
    """
    loglik = _start(log_b0, log_pi, alpha[0])
    if not np.isfinite(loglik):
        return loglik, True
    total = 1.0
    for t in range(1, n):
        carried[t] = total
        total = 0.0
        for j in range(H):
            predicted = 0.0
            for i in range(H):
                predicted += alpha[t - 1, i] * a[i, j]
            alpha[t, j] = predicted * b[t, j]
            total += alpha[t, j]
        if total < RESCALE_BELOW:
            if total < UNDERFLOW:
                return loglik, True
            inverse = 1.0 / total
            for j in range(H):
                alpha[t, j] *= inverse
            loglik += np.log(total)
            carried[t] *= inverse
            total = 1.0
    return loglik + np.log(total), False


@_inline
def _scaled_backward(b, a, n, alpha, carried, gamma, counts, H):
    """Backward recursion, posteriors gamma[:n] and the transition counts
    sum_t alpha_t(i) u_{t+1}(j) / norm_t added to ``counts`` (times a_ij gives xi, eq. 37).

    Overwrites alpha[t] with alpha_t / norm_t and b[t + 1] with u_{t+1}, so that the counts
    are one matrix product.  Returns False if a normaliser underflowed or the scaled
    recursions may have lost precision (PRECISION_LIMIT; ``counts`` is then left unchanged).
    """
    beta = np.ones(H)
    last = 0.0
    for i in range(H):
        last += alpha[n - 1, i]
    if n > 1 and carried[n - 1] > PRECISION_LIMIT * last:
        return False
    for i in range(H):
        gamma[n - 1, i] = alpha[n - 1, i] / last
    for t in range(n - 2, -1, -1):
        # beta_t = A u_{t+1}, u_{t+1} = b_{t+1} * beta_{t+1}  (Rabiner eq. 25)
        for j in range(H):
            b[t + 1, j] *= beta[j]
        beta_sum, norm, beta_max = 0.0, 0.0, 0.0
        for i in range(H):
            value = 0.0
            for j in range(H):
                value += a[i, j] * b[t + 1, j]
            beta[i] = value
            beta_sum += value
            beta_max = max(beta_max, value)
            norm += alpha[t, i] * value
        if norm < UNDERFLOW or (t > 0 and carried[t] * beta_max > PRECISION_LIMIT * norm):
            return False
        inverse = 1.0 / norm
        for i in range(H):
            alpha[t, i] *= inverse
            gamma[t, i] = alpha[t, i] * beta[i]
        if beta_sum < RESCALE_BELOW:
            if beta_sum < UNDERFLOW:
                return False
            inverse = 1.0 / beta_sum
            for i in range(H):
                beta[i] *= inverse
    counts += np.dot(alpha[:n - 1].T, b[1:n])
    return True


# ------------------------------------------------------------------ registers
# The two recursions above for H known at compile time, with the vector carried from step to
# step held in a tuple (rebuilt by tuple_setitem), which LLVM keeps in registers. The array
# form reloads alpha[t - 1, i] for every j, since a store to alpha[t] might alias it: 72 loads
# a step instead of 36 for H = 6. Same operations in the same order, so the same results to the
# bit; forward and backward pass over 14,000 steps, H = 6: 13 -> 8 and 39 -> 29 ns per step
# (measured).
@_inline
def _register_forward(b, log_b0, log_pi, a, n, alpha, carried, H):
    """:func:`_scaled_forward` for a compile-time constant ``H``."""
    loglik = _start(log_b0, log_pi, alpha[0])
    if not np.isfinite(loglik):
        return loglik, True
    total = 1.0
    previous = to_fixed_tuple(alpha[0], H)
    for t in range(1, n):
        carried[t] = total
        current = previous
        total = 0.0
        for j in range(H):
            predicted = 0.0
            for i in range(H):
                predicted += previous[i] * a[i, j]
            value = predicted * b[t, j]
            current = tuple_setitem(current, j, value)
            total += value
        if total < RESCALE_BELOW:
            if total < UNDERFLOW:
                return loglik, True
            inverse = 1.0 / total
            for j in range(H):
                current = tuple_setitem(current, j, current[j] * inverse)
            loglik += np.log(total)
            carried[t] *= inverse
            total = 1.0
        for j in range(H):
            alpha[t, j] = current[j]
        previous = current
    return loglik + np.log(total), False


@_inline
def _register_backward(b, a, n, alpha, carried, gamma, counts, H):
    """:func:`_scaled_backward` for a compile-time constant ``H``."""
    last = 0.0
    for i in range(H):
        last += alpha[n - 1, i]
    if n > 1 and carried[n - 1] > PRECISION_LIMIT * last:
        return False
    for i in range(H):
        gamma[n - 1, i] = alpha[n - 1, i] / last
    beta = to_fixed_tuple(np.ones(H), H)
    for t in range(n - 2, -1, -1):
        u = beta
        for j in range(H):
            value = b[t + 1, j] * beta[j]
            u = tuple_setitem(u, j, value)
            b[t + 1, j] = value
        beta_sum, norm, beta_max = 0.0, 0.0, 0.0
        for i in range(H):
            value = 0.0
            for j in range(H):
                value += a[i, j] * u[j]
            beta = tuple_setitem(beta, i, value)
            beta_sum += value
            beta_max = max(beta_max, value)
            norm += alpha[t, i] * value
        if norm < UNDERFLOW or (t > 0 and carried[t] * beta_max > PRECISION_LIMIT * norm):
            return False
        inverse = 1.0 / norm
        for i in range(H):
            scaled = alpha[t, i] * inverse
            alpha[t, i] = scaled
            gamma[t, i] = scaled * beta[i]
        if beta_sum < RESCALE_BELOW:
            if beta_sum < UNDERFLOW:
                return False
            inverse = 1.0 / beta_sum
            for i in range(H):
                beta = tuple_setitem(beta, i, beta[i] * inverse)
    counts += np.dot(alpha[:n - 1].T, b[1:n])
    return True


# ------------------------------------------------------------------ chains
# Left-right and symmetric models move from position i only to i or i + 1: a step of their
# recursions needs two terms per position, not H. The loops below are the scaled recursions
# above with the structural zeros left out; the terms kept are summed in the same order, so
# the forward variables, posteriors and log-likelihood are the same to the bit. Their rescaling
# tails repeat the dense ones on purpose: moved into shared inlined helpers, both the dense and
# the chain kernels ran about half as fast (measured: ergodic H = 6, 0.90 -> 1.72 ms; left-right
# H = 6, 0.78 -> 1.41 ms per pass over 45 x 600 samples).
@_jit
def _chain_forward(b, log_b0, log_pi, a, n, alpha, carried):
    """:func:`_scaled_forward` for ``a[i, j] = 0`` unless ``j`` is ``i`` or ``i + 1``."""
    H = log_pi.size
    loglik = _start(log_b0, log_pi, alpha[0])
    if not np.isfinite(loglik):
        return loglik, True
    total = 1.0
    for t in range(1, n):
        carried[t] = total
        alpha[t, 0] = alpha[t - 1, 0] * a[0, 0] * b[t, 0]
        total = alpha[t, 0]
        for j in range(1, H):
            alpha[t, j] = (alpha[t - 1, j - 1] * a[j - 1, j] + alpha[t - 1, j] * a[j, j]) * b[t, j]
            total += alpha[t, j]
        if total < RESCALE_BELOW:
            if total < UNDERFLOW:
                return loglik, True
            inverse = 1.0 / total
            for j in range(H):
                alpha[t, j] *= inverse
            loglik += np.log(total)
            carried[t] *= inverse
            total = 1.0
    return loglik + np.log(total), False


@_jit
def _chain_backward(b, a, n, alpha, carried, gamma, counts):
    """:func:`_scaled_backward` for a chain; ``counts`` gets the allowed moves only."""
    H = alpha.shape[1]
    beta = np.ones(H)
    last = 0.0
    for i in range(H):
        last += alpha[n - 1, i]
    if n > 1 and carried[n - 1] > PRECISION_LIMIT * last:
        return False
    for i in range(H):
        gamma[n - 1, i] = alpha[n - 1, i] / last
    for t in range(n - 2, -1, -1):
        for j in range(H):
            b[t + 1, j] *= beta[j]
        beta_sum, norm, beta_max = 0.0, 0.0, 0.0
        for i in range(H):
            value = a[i, i] * b[t + 1, i]
            if i + 1 < H:
                value += a[i, i + 1] * b[t + 1, i + 1]
            beta[i] = value
            beta_sum += value
            beta_max = max(beta_max, value)
            norm += alpha[t, i] * value
        if norm < UNDERFLOW or (t > 0 and carried[t] * beta_max > PRECISION_LIMIT * norm):
            return False
        inverse = 1.0 / norm
        for i in range(H):
            alpha[t, i] *= inverse
            gamma[t, i] = alpha[t, i] * beta[i]
        if beta_sum < RESCALE_BELOW:
            if beta_sum < UNDERFLOW:
                return False
            inverse = 1.0 / beta_sum
            for i in range(H):
                beta[i] *= inverse
    for t in range(n - 1):
        for i in range(H - 1):
            counts[i, i] += alpha[t, i] * b[t + 1, i]
            counts[i, i + 1] += alpha[t, i] * b[t + 1, i + 1]
        counts[H - 1, H - 1] += alpha[t, H - 1] * b[t + 1, H - 1]
    return True


def lane_scratch_size(Tp, H):
    """Values of the scratch of :func:`_lane_scratch` for lanes of up to Tp steps."""
    return 5 * Tp * H + Tp


@_jit
def _lane_scratch(scratch, Tp, H):
    """One lane's scratch, as views of ``scratch`` (lane_scratch_size values): emissions, the
    exp's scale, forward variables, log emissions (for the log-space fallback), the carried
    masses and the posteriors of a backward pass run as a check only (strided like a lane of
    gamma, so that both have one type)."""
    size = Tp * H
    return (scratch[:size].reshape((Tp, H)), scratch[size:2 * size],
            scratch[2 * size:3 * size].reshape((Tp, H)), scratch[3 * size:4 * size].reshape((Tp, H)),
            scratch[4 * size:4 * size + Tp],
            scratch[4 * size + Tp:5 * size + Tp].reshape((Tp, 1, 1, H))[:, 0, 0])


Specialised = collections.namedtuple("Specialised", "shift_emissions lanes")


# Hidden positions up to which dense transitions get kernels of their own.
UNROLLED_UP_TO = 12


def specialised(H, chain=False):
    """The emission shift and the recursions (forward-backward, or the log-likelihood alone)
    for ``H`` hidden positions: compiled for this H up to ``UNROLLED_UP_TO``, beyond it, and
    for ``chain`` transitions, one pair of kernels that reads H from the arrays. A chain's
    recursion visits two predecessors per position, so unrolling gains nothing there (per
    pass, generic / unrolled: 0.67-1.08 on chains of 6-23 positions, 1.1-1.8 on dense
    transitions of 3-12), and the symmetric chains of a search (3-23 positions) compiled a
    kernel each. A chain's emission shift takes the generic kernel too, so that a chain
    length no dense model shares compiles nothing (the unrolled shift alone takes 1-2 s)."""
    return _compile(H if H <= UNROLLED_UP_TO and not chain else 0)


@functools.cache
def _compile(fixed):
    """The kernels for ``fixed`` hidden positions (0: any): numba caches each; compiling both
    takes about 4 s, measured.  One kernel serves both recursions, so that each H compiles
    them once.

    With H a compile-time constant the loops over positions are unrolled; together with
    rescaling only when a sum falls below ``RESCALE_BELOW`` (the division then leaves the
    chain of dependent operations from step to step) this halves the time per step.
    """

    @_jit
    def lanes(log_b, startprob, transmat, lengths, chain, posteriors, gamma, xi_sum, loglik, scratch):
        """The log-likelihood (K, S) of every lane into ``loglik`` and, if ``posteriors``, the
        posteriors; see :func:`evoskill.hmm.kernels.forward_backward`.

        ``chain``: every transmat[k] is a chain, whose recursions leave the structural zeros
        out (:func:`_chain_forward`).  With ``posteriors``, fills gamma (Tp, K, S, H) (0 on
        padding) and xi_sum (K, H, H); without, leaves both untouched (they may be empty), and
        a lane whose log-likelihood is too low for the scaled recursion's losses to be
        negligible whatever the backward variables (LOG_SAFE_MARGIN) gets the backward pass as
        a check only (and is recomputed in log space if that finds a possible loss,
        PRECISION_LIMIT).  ``lengths`` (S,) are the true sequence lengths.

        ``scratch`` holds lane_scratch_size(Tp, H) values, from the caller's workspace:
        arrays of a long lane's size allocated in here may come back as untouched pages on
        every call, depending on the process's allocation history. In a fresh process, a lane
        of 21,000 steps took 120-150 ns per step so, against 48 with the scratch passed in
        (measured). Runs with subnormals flushed to zero (FLUSH_SUBNORMALS).
        """
        Tp, K, S, H = log_b.shape
        H = fixed if fixed else H
        b, scale, alpha, lane_log_b, carried, check_gamma = _lane_scratch(scratch, Tp, H)
        counts = np.empty((H, H))
        caller = _flush_subnormals()
        if posteriors:
            xi_sum[:] = 0.0
        for k in range(K):
            a = transmat[k]
            log_pi, log_a = _safe_log(startprob[k]), _safe_log(a)
            counts[:] = 0.0
            for s in range(S):
                n = lengths[s]
                lane_gamma = gamma[:, k, s] if posteriors else check_gamma
                if posteriors:
                    lane_gamma[n:] = 0.0
                _exp_lane(log_b, k, s, n, b, scale)
                if chain:
                    ll, failed = _chain_forward(b, log_b[0, k, s], log_pi, a, n, alpha, carried)
                elif fixed:
                    ll, failed = _register_forward(b, log_b[0, k, s], log_pi, a, n, alpha, carried,
                                                   fixed)
                else:
                    ll, failed = _scaled_forward(b, log_b[0, k, s], log_pi, a, n, alpha, carried, H)
                if not failed and (posteriors or ll < np.log(n * H * H) + LOG_SAFE_MARGIN):
                    if chain:
                        failed = not _chain_backward(b, a, n, alpha, carried, lane_gamma, counts)
                    elif fixed:
                        failed = not _register_backward(b, a, n, alpha, carried, lane_gamma, counts,
                                                        fixed)
                    else:
                        failed = not _scaled_backward(b, a, n, alpha, carried, lane_gamma, counts,
                                                      H)
                if failed:
                    for t in range(n):  # by element: an array assignment compiles numba's
                        for j in range(H):  # shape-mismatch message, seconds per kernel
                            lane_log_b[t, j] = log_b[t, k, s, j]
                    if posteriors:
                        ll = _log_forward_backward_lane(lane_log_b, log_pi, log_a, n, lane_gamma,
                                                        xi_sum[k])
                    else:
                        ll = _log_forward_lane(lane_log_b, log_pi, log_a, n, alpha)
                loglik[k, s] = ll
            if posteriors:
                for i in range(H):
                    for j in range(H):
                        xi_sum[k, i, j] += a[i, j] * counts[i, j]
        _restore(caller)

    @_jit
    def shift_emissions(log_hidden, rows, valid, log_b, shift):
        """Time-major emissions (Tp, K, S, H) shifted by their per-sample maximum into the
        shifts (K, Tp * S), which must hold zeros; see
        :func:`evoskill.hmm.kernels.shift_emissions`."""
        Tp, K, S, H = log_b.shape
        H = fixed if fixed else H
        for k in range(K):
            for row in range(Tp * S):
                if not valid[row]:
                    log_b[row // S, k, row % S] = 0.0
            for sample in range(rows.size):
                row = rows[sample]
                t, s = row // S, row % S
                peak = log_hidden[k, sample, 0]
                for j in range(1, H):
                    peak = max(peak, log_hidden[k, sample, j])
                shift[k, row] = peak
                for j in range(H):
                    log_b[t, k, s, j] = log_hidden[k, sample, j] - peak

    return Specialised(shift_emissions, lanes)


# ------------------------------------------------------------------ diagonal emissions
# Single-Gaussian diagonal (and spherical) states, straight from the samples (in the order of
# X, sequence after sequence; the recursions' arrays are time-major, see
# evoskill.hmm.kernels). Both kernels copy BLOCK samples of a sequence feature-major into
# scratch, so that their innermost loops run over contiguous samples and vectorise; their sums
# may be reassociated, so results differ from the numpy path's matrix products by round-off.
# Per pass over 45 x 600 samples x 25 features, 6 states, against the numpy path's products
# (one thread): emissions 1.4 ms for 3.7 ms, moments 1.4 ms for 3.0 ms (measured).
BLOCK = 64


@_jit
def _blocks(lengths):
    """(sequence, its first sample's row in X, first step, steps) of every block of at most
    BLOCK steps of a sequence, in time-major order (every sequence's first block, then every
    second block, ...), so that consecutive blocks read and write neighbouring memory of the
    time-major (Tp, K, S, H) arrays."""
    count = 0
    for n in lengths:
        count += (n + BLOCK - 1) // BLOCK
    table = np.empty((count, 4), dtype=np.intp)
    first = np.zeros(lengths.size, dtype=np.intp)
    for s in range(1, lengths.size):
        first[s] = first[s - 1] + lengths[s - 1]
    i = 0
    for t0 in range(0, lengths.max(), BLOCK):
        for s in range(lengths.size):
            if t0 < lengths[s]:
                table[i, 0], table[i, 1], table[i, 2] = s, first[s], t0
                table[i, 3] = min(BLOCK, lengths[s] - t0)
                i += 1
    return table


@_jit
def _feature_major(X, row, m, block):
    """block[:, :m] = X[row:row + m].T"""
    for b in range(m):
        for d in range(X.shape[1]):
            block[d, b] = X[row + b, d]


@_inline
def _shift_block(density, emission_of, k, s, t0, m, log_b, shift):
    """Steps t0 .. t0 + m - 1 of lane (k, s): the densities (C, BLOCK) of a block's samples,
    shifted by their maximum over hidden positions, into the time-major log_b; the maxima
    into ``shift``."""
    S, H = log_b.shape[2], log_b.shape[3]
    for b in range(m):
        t = t0 + b
        peak = density[emission_of[0], b]
        for j in range(1, H):
            peak = max(peak, density[emission_of[j], b])
        shift[k, t * S + s] = peak
        for j in range(H):
            log_b[t, k, s, j] = density[emission_of[j], b] - peak


@_inline
def _zero_padding(lengths, log_b):
    """log_b = 0 past every sequence's end."""
    Tp, K, S, H = log_b.shape
    for s in range(S):
        for t in range(lengths[s], Tp):
            for k in range(K):
                for j in range(H):
                    log_b[t, k, s, j] = 0.0


@_inline
def _block_weights(gamma, emission_of, k, s, t0, m, weight, occupancy):
    """weight[c, b]: the posterior of emission component c at step t0 + b of lane (k, s), the
    posteriors of the hidden positions emitting it summed; their sums over the block added to
    occupancy[k, c]."""
    weight[:] = 0.0
    for b in range(m):
        for j in range(gamma.shape[3]):
            weight[emission_of[j], b] += gamma[t0 + b, k, s, j]
    for c in range(weight.shape[0]):
        w = weight[c]
        total = 0.0
        for b in range(m):
            total += w[b]
        occupancy[k, c] += total


@_jit(fastmath={"reassoc", "contract"})
def diagonal_emissions(X, lengths, linear, quadratic, constant, emission_of, log_b, shift):
    """Shifted time-major emissions (Tp, K, S, H) of X (n, D) into ``log_b``, their shifts
    into ``shift`` (K, Tp * S), which must hold zeros.

    A component's log-density is ``constant + sum_d x_d (quadratic_d x_d + linear_d)``
    (coefficients (K, C, D) and (K, C)); hidden position j emits component emission_of[j].
    Each block of samples is copied feature-major once for all K models; the sum over
    features takes four at a time, which halves the passes over the block's densities.
    """
    D = X.shape[1]
    K = log_b.shape[1]
    C = constant.shape[1]
    block, density = np.empty((D, BLOCK)), np.empty((C, BLOCK))
    D4 = D - D % 4
    for s, row, t0, m in _blocks(lengths):
        _feature_major(X, row + t0, m, block)
        for k in range(K):
            for c in range(C):
                out = density[c]
                for b in range(m):
                    out[b] = constant[k, c]
                q, l = quadratic[k, c], linear[k, c]
                for d in range(0, D4, 4):
                    x0, x1, x2, x3 = block[d], block[d + 1], block[d + 2], block[d + 3]
                    for b in range(m):
                        out[b] += ((x0[b] * (q[d] * x0[b] + l[d]) + x1[b] * (q[d + 1] * x1[b] + l[d + 1]))
                                   + (x2[b] * (q[d + 2] * x2[b] + l[d + 2])
                                      + x3[b] * (q[d + 3] * x3[b] + l[d + 3])))
                for d in range(D4, D):
                    x = block[d]
                    for b in range(m):
                        out[b] += x[b] * (q[d] * x[b] + l[d])
            _shift_block(density, emission_of, k, s, t0, m, log_b, shift)
    _zero_padding(lengths, log_b)


@_jit(fastmath={"reassoc", "contract"})
def diagonal_moments(X, lengths, gamma, emission_of, occupancy, first, second):
    """Per component (K, C): occupancy, first and second moments (K, C, D) of X (n, D)
    weighted by the hidden posteriors ``gamma`` (Tp, K, S, H) of the positions emitting it.
    Each block of samples is copied feature-major once for all K models; each pass over a
    feature serves two components."""
    D = X.shape[1]
    K, C = occupancy.shape
    block, weight = np.empty((D, BLOCK)), np.empty((C, BLOCK))
    occupancy[:] = 0.0
    first[:] = 0.0
    second[:] = 0.0
    C2 = C - C % 2
    for s, row, t0, m in _blocks(lengths):
        _feature_major(X, row + t0, m, block)
        for k in range(K):
            _block_weights(gamma, emission_of, k, s, t0, m, weight, occupancy)
            for d in range(D):
                x = block[d]
                for c in range(0, C2, 2):
                    w0, w1 = weight[c], weight[c + 1]
                    linear0, square0, linear1, square1 = 0.0, 0.0, 0.0, 0.0
                    for b in range(m):
                        square = x[b] * x[b]
                        linear0 += w0[b] * x[b]
                        square0 += w0[b] * square
                        linear1 += w1[b] * x[b]
                        square1 += w1[b] * square
                    first[k, c, d] += linear0
                    second[k, c, d] += square0
                    first[k, c + 1, d] += linear1
                    second[k, c + 1, d] += square1
                for c in range(C2, C):
                    w0 = weight[c]
                    linear0, square0 = 0.0, 0.0
                    for b in range(m):
                        linear0 += w0[b] * x[b]
                        square0 += w0[b] * (x[b] * x[b])
                    first[k, c, d] += linear0
                    second[k, c, d] += square0


# ------------------------------------------------------------------ full covariances
# Single-Gaussian states with full covariances, straight from the samples, blocks as above.
# Per pass over 45 x 600 samples, 6 states, one thread, against the numpy path (the design's
# products up to 16 features, beyond a whitening product and one symmetric product per
# component): emissions and moments 2.2 + 1.6 ms for 4.0 + 3.1 at 10 features, 4.3 + 3.6 for
# 7.9 + 7.0 at 16; 2 x 10,500 samples x 6 features, 0.9 + 0.6 for 1.1 + 0.8 (measured).
@_jit(fastmath={"reassoc", "contract"})
def full_emissions(X, lengths, whiten, offset, constant, emission_of, log_b, shift):
    """Shifted time-major emissions (Tp, K, S, H) of X (n, D) into ``log_b``, their shifts
    into ``shift`` (K, Tp * S), which must hold zeros.

    A component's log-density is ``constant - ||whiten x - offset||^2 / 2`` with ``whiten``
    (K, C, D, D) the lower-triangular inverse of its covariance's Cholesky factor, ``offset``
    (K, C, D) whiten times its mean, and ``constant`` (K, C); the triangle above the diagonal
    is never read.  Hidden position j emits component emission_of[j].  Two whitened
    coordinates are computed side by side, so that each pass over a feature serves both.
    """
    D = X.shape[1]
    K = log_b.shape[1]
    C = constant.shape[1]
    block, density = np.empty((D, BLOCK)), np.empty((C, BLOCK))
    y0, y1 = np.empty(BLOCK), np.empty(BLOCK)
    D2 = D - D % 2
    for s, row, t0, m in _blocks(lengths):
        _feature_major(X, row + t0, m, block)
        for k in range(K):
            for c in range(C):
                out = density[c]
                for b in range(m):
                    out[b] = 0.0
                w = whiten[k, c]
                for e in range(0, D2, 2):  # coordinates e and e + 1 of whiten x - offset
                    o0, o1 = offset[k, c, e], offset[k, c, e + 1]
                    for b in range(m):
                        y0[b] = -o0
                        y1[b] = -o1
                    for d in range(e + 1):
                        x, w0, w1 = block[d], w[e, d], w[e + 1, d]
                        for b in range(m):
                            y0[b] += w0 * x[b]
                            y1[b] += w1 * x[b]
                    x, w1 = block[e + 1], w[e + 1, e + 1]
                    for b in range(m):
                        y1[b] += w1 * x[b]
                        out[b] += y0[b] * y0[b] + y1[b] * y1[b]
                if D % 2:
                    e = D - 1
                    for b in range(m):
                        y0[b] = -offset[k, c, e]
                    for d in range(D):
                        x, w0 = block[d], w[e, d]
                        for b in range(m):
                            y0[b] += w0 * x[b]
                    for b in range(m):
                        out[b] += y0[b] * y0[b]
                for b in range(m):
                    out[b] = constant[k, c] - 0.5 * out[b]
            _shift_block(density, emission_of, k, s, t0, m, log_b, shift)
    _zero_padding(lengths, log_b)


@_jit(fastmath={"reassoc", "contract"})
def full_moments(X, lengths, gamma, emission_of, occupancy, first, second):
    """Per component (K, C): occupancy, first moments (K, C, D) and second moments
    sum_t w_t x_t x_t^T (K, C, D, D) of X (n, D) weighted by the hidden posteriors ``gamma``
    (Tp, K, S, H) of the positions emitting it.  Two rows of the upper triangle are summed
    side by side, so that each pass over a feature serves both."""
    D = X.shape[1]
    K, C = occupancy.shape
    block, weight, weighted = np.empty((D, BLOCK)), np.empty((C, BLOCK)), np.empty((D, BLOCK))
    occupancy[:] = 0.0
    first[:] = 0.0
    second[:] = 0.0
    D2 = D - D % 2
    for s, row, t0, m in _blocks(lengths):
        _feature_major(X, row + t0, m, block)
        for k in range(K):
            _block_weights(gamma, emission_of, k, s, t0, m, weight, occupancy)
            for c in range(C):
                w = weight[c]
                for d in range(D):
                    x, wx = block[d], weighted[d]
                    linear = 0.0
                    for b in range(m):
                        wx[b] = w[b] * x[b]
                        linear += wx[b]
                    first[k, c, d] += linear
                for d in range(0, D2, 2):  # rows d and d + 1
                    u0, u1, x = weighted[d], weighted[d + 1], block[d]
                    product = 0.0
                    for b in range(m):
                        product += u0[b] * x[b]
                    second[k, c, d, d] += product
                    for e in range(d + 1, D):
                        x = block[e]
                        p0, p1 = 0.0, 0.0
                        for b in range(m):
                            p0 += u0[b] * x[b]
                            p1 += u1[b] * x[b]
                        second[k, c, d, e] += p0
                        second[k, c, d + 1, e] += p1
                if D % 2:
                    u0, x = weighted[D - 1], block[D - 1]
                    product = 0.0
                    for b in range(m):
                        product += u0[b] * x[b]
                    second[k, c, D - 1, D - 1] += product
    for k in range(K):
        for c in range(C):
            for d in range(D):
                for e in range(d + 1, D):
                    second[k, c, e, d] = second[k, c, d, e]


@_jit
def viterbi(log_b, startprob, transmat, lengths, log_prob, paths):
    """Viterbi (Rabiner eqs. 32-35) of every sequence of (Tp, S, H) log_b, one parameter set.

    Ties go to the lowest state, as numpy's argmax does.
    """
    Tp, S, H = log_b.shape
    log_pi, log_a = _safe_log(startprob), _safe_log(transmat)
    delta = np.empty((Tp, H))
    backpointer = np.zeros((Tp, H), dtype=np.intp)
    paths[:] = 0
    for s in range(S):
        n = lengths[s]
        for j in range(H):
            delta[0, j] = log_pi[j] + log_b[0, s, j]
        for t in range(1, n):
            for j in range(H):
                best, arg = delta[t - 1, 0] + log_a[0, j], 0
                for i in range(1, H):
                    score = delta[t - 1, i] + log_a[i, j]
                    if score > best:
                        best, arg = score, i
                delta[t, j] = best + log_b[t, s, j]
                backpointer[t, j] = arg
        state = 0
        for j in range(1, H):
            if delta[n - 1, j] > delta[n - 1, state]:
                state = j
        log_prob[s] = delta[n - 1, state]
        for t in range(n - 1, -1, -1):
            paths[t, s] = state
            state = backpointer[t, state]
