"""Initial parameters: seeds for the emission means, flat transitions, data covariance."""

from __future__ import annotations

import numpy as np

from . import emissions
from .em import Params

INIT_METHODS = ("k-means++", "random")
# Spread of a state's mixture components around its seed, in data standard deviations.
MIX_SPREAD = 0.1


def initial_params(X, lengths, topology, kind, n_mix, min_covar, init, init_means, n_sets,
                   rng) -> Params:
    """``n_sets`` initial parameter sets; the first uses ``init_means`` when given.

    ``X`` is the (shifted) training data; seeds of chain topologies are put in chain order.
    """
    N, H, D = topology.n_emission, topology.n_hidden, X.shape[1]
    phase = sample_phase(lengths, topology.chain_order)
    seeds = np.empty((n_sets, N, D))
    for k in range(n_sets):
        if k == 0 and init_means is not None:
            seeds[k] = seeds_from_given(X, init_means, N, rng)
        elif init == "random":
            seeds[k] = X[rng.choice(X.shape[0], N, replace=X.shape[0] < N)]
        else:
            seeds[k] = kmeans_plusplus(X, N, rng)
        if phase is not None:
            seeds[k] = seeds[k][order_along_chain(X, seeds[k], phase)]
    base = emissions.data_covariance(X, kind, min_covar)
    means = np.repeat(seeds, n_mix, axis=1)
    if n_mix > 1:
        spread = np.sqrt(np.diag(emissions.full_matrices(base, kind, D)))
        means = means + MIX_SPREAD * spread * rng.standard_normal(means.shape)
    C = N * n_mix
    covars = np.broadcast_to(base, (n_sets, C) + np.shape(base)).copy()
    weights = np.full((n_sets, N, n_mix), 1.0 / n_mix)
    startprob = np.broadcast_to(topology.start / topology.start.sum(), (n_sets, H)).copy()
    transmat = np.broadcast_to(initial_transmat(topology, lengths.mean()),
                               (n_sets, H, H)).copy()
    return Params(startprob, transmat, weights, means, covars)


def initial_transmat(topology, mean_length):
    """Allowed transitions with a self-transition matching an even split of the sequence.

    Each of the H hidden positions is expected to last ``mean_length / H`` steps, i.e. stays
    with probability ``1 - H / mean_length`` (at least 0.5); the rest is spread evenly over
    the other allowed moves.
    """
    allowed = topology.transitions
    H = allowed.shape[0]
    stay = max(0.5, 1.0 - H / max(mean_length, 1.0))
    transmat = np.zeros((H, H))
    for i in range(H):
        others = allowed[i].copy()
        others[i] = False
        if allowed[i, i] and others.any():
            transmat[i, i] = stay
            transmat[i, others] = (1.0 - stay) / others.sum()
        else:
            transmat[i, allowed[i]] = 1.0 / allowed[i].sum()
    return transmat


def kmeans_plusplus(X, n_seeds, rng, given=None):
    """k-means++ seeding (Arthur & Vassilvitskii 2007), optionally continuing ``given`` seeds."""
    seeds = [] if given is None else list(given)
    if not seeds:
        seeds.append(X[rng.integers(X.shape[0])])
    squared = (X ** 2).sum(axis=1)
    nearest = np.min([_squared_distances(X, squared, s) for s in seeds], axis=0)
    while len(seeds) < n_seeds:
        total = nearest.sum()
        if total > 0:
            chosen = rng.choice(X.shape[0], p=nearest / total)
        else:  # every sample already coincides with a seed
            chosen = rng.integers(X.shape[0])
        seeds.append(X[chosen])
        np.minimum(nearest, _squared_distances(X, squared, X[chosen]), out=nearest)
    return np.array(seeds[:n_seeds])


def _squared_distances(X, squared, point):
    return np.maximum(squared - 2.0 * (X @ point) + point @ point, 0.0)


def seeds_from_given(X, init_means, n_seeds, rng):
    """Seeds from given means (e.g. RCA prototypes) for ``n_seeds`` emission states.

    As many rows as states: used as they are.  Fewer: completed by k-means++.  More: the
    ``n_seeds`` rows nearest to the most samples are kept, in their given order.
    """
    if init_means.shape[0] < n_seeds:
        return kmeans_plusplus(X, n_seeds, rng, given=init_means)
    if init_means.shape[0] > n_seeds:
        counts = np.bincount(nearest_seed(X, init_means), minlength=init_means.shape[0])
        keep = np.sort(np.argsort(-counts, kind="stable")[:n_seeds])
        return init_means[keep]
    return init_means.copy()


def nearest_seed(X, seeds):
    distances = (X ** 2).sum(axis=1)[:, None] - 2.0 * X @ seeds.T + (seeds ** 2).sum(axis=1)
    return distances.argmin(axis=1)


def sample_phase(lengths, chain_order):
    """Where each sample lies along its sequence for a chain order, in [0, 1]; or None."""
    if chain_order is None:
        return None
    relative = np.concatenate([np.linspace(0.0, 1.0, n) if n > 1 else [0.0] for n in lengths])
    if chain_order == "mirror":
        return 1.0 - np.abs(2.0 * relative - 1.0)
    return relative


def order_along_chain(X, seeds, phase):
    """Permutation of the seeds by the mean phase of the samples nearest to each."""
    assigned = nearest_seed(X, seeds)
    counts = np.bincount(assigned, minlength=seeds.shape[0])
    mean_phase = np.bincount(assigned, weights=phase, minlength=seeds.shape[0])
    mean_phase = mean_phase / np.maximum(counts, 1)
    for empty in np.flatnonzero(counts == 0):
        mean_phase[empty] = phase[np.argmin(((X - seeds[empty]) ** 2).sum(axis=1))]
    return np.argsort(mean_phase, kind="stable")
