"""Membership and prototype updates shared by FCM, PCM and RCA.

All matrices are cluster-major, shape (n_clusters, n_samples). The ``out``/``scratch``
arguments let the iteration loops reuse buffers: allocating fresh n x c arrays every step costs
more than the arithmetic itself.
"""

import numpy as np


def power_inplace(a, exponent):
    """``a **= exponent`` with fast paths for the exponents the fuzzifiers 1.5, 2 and 3 give."""
    if exponent == 2.0:
        np.multiply(a, a, out=a)
    elif exponent == 0.5:
        np.sqrt(a, out=a)
    elif exponent != 1.0:
        np.power(a, exponent, out=a)
    return a


def fuzzy_power(U, m, out=None):
    """``U ** m`` into ``out`` (which must not be ``U``), fast for m = 1.5 and 2."""
    if m == 2.0:
        return np.multiply(U, U, out=out)
    if m == 1.5:
        out = np.sqrt(U, out=out)
        out *= U
        return out
    return np.power(U, m, out=out)


def fcm_memberships(d2, m, out=None):
    """FCM memberships ``u_ij = 1 / sum_k (d2_ij / d2_kj)^(1/(m-1))`` (thesis 3.1.3).

    ``d2`` must be positive (the metrics clip it at ``_distances.FLOOR``). Computed from ratios
    to each sample's smallest distance, so no power ever exceeds 1 and nothing overflows. A
    sample lying on one or more prototypes (distance FLOOR) gets ratio 1 there and ~0
    elsewhere: it is shared equally by the prototypes it lies on instead of producing 0/0.
    """
    ratios = np.divide(d2.min(axis=0), d2, out=out)
    power_inplace(ratios, 1.0 / (m - 1.0))
    ratios /= ratios.sum(axis=0)
    return ratios


def possibilistic_memberships(d2, bandwidths, m):
    """PCM typicalities ``u_ij = 1 / (1 + (d2_ij / eta_i)^(1/(m-1)))`` (Krishnapuram & Keller 1993).

    ``r^p`` is only evaluated for ``r <= 1`` (``1/r`` is used above 1), so large ratios
    underflow harmlessly towards 0 instead of overflowing.
    """
    ratios = d2 / bandwidths[:, None]
    far = ratios > 1.0
    small = np.where(far, 1.0 / np.where(far, ratios, 1.0), ratios)
    powered = power_inplace(small, 1.0 / (m - 1.0))
    return np.where(far, powered, 1.0) / (1.0 + powered)


def weighted_means(X, weights, previous):
    """Prototypes ``v_i = sum_j w_ij x_j / sum_j w_ij``.

    A cluster with zero total weight keeps its ``previous`` prototype and is flagged in the
    returned mask; the caller decides whether to re-seed or drop it.
    """
    totals = weights.sum(axis=1)
    empty = ~(totals > 0.0)
    centers = weights @ X
    centers[~empty] /= totals[~empty, None]
    centers[empty] = previous[empty]
    return centers, empty
