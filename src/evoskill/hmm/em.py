"""Baum-Welch expectation and maximisation steps for K parameter sets at once."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from . import emissions, kernels

# A component whose expected number of samples falls below this is re-seeded.
MIN_OCCUPANCY = 1e-3


@dataclass
class Params:
    """Parameters of K models; components are state-major (see emissions)."""

    startprob: np.ndarray  # (K, H)
    transmat: np.ndarray  # (K, H, H)
    weights: np.ndarray  # (K, N, M)
    means: np.ndarray  # (K, C, D)
    covars: np.ndarray  # (K, C, ...) by covariance type

    def take(self, index) -> Params:
        return Params(*(getattr(self, f.name)[index] for f in fields(self)))

    def put(self, index, other: Params) -> None:
        for f in fields(self):
            getattr(self, f.name)[index] = getattr(other, f.name)


@dataclass
class Expectations:
    loglik: np.ndarray  # (K, S)
    start: np.ndarray  # (K, H) expected start counts
    xi_sum: np.ndarray  # (K, H, H) expected transition counts
    component_posterior: np.ndarray  # (K, n, C)
    best_state_log_density: np.ndarray  # (K, n): how well the model explains each sample


def hidden_log_density(params, X, X2, topology, kind):
    """Log emission density of every hidden position (K, n, H) and responsibilities."""
    log_components = emissions.log_density(X, X2, params.means, params.covars, kind)
    log_states, responsibility = emissions.mixture_log_prob(log_components,
                                                           kernels.safe_log(params.weights))
    if topology.tied:
        return log_states[..., topology.emission_of], responsibility
    return log_states, responsibility


def shifted(log_hidden):
    """Emissions shifted by their per-sample maximum, and the shifts (see kernels)."""
    shift = log_hidden.max(axis=-1)
    return log_hidden - shift[..., None], shift


def loglikelihood(params, sequences, X, X2, topology, kind):
    """Log-likelihood (K, S) of every sequence under every parameter set."""
    log_hidden, _ = hidden_log_density(params, X, X2, topology, kind)
    log_b, shift = shifted(log_hidden)
    loglik = kernels.loglikelihood(sequences.pad(log_b), params.startprob, params.transmat)
    return loglik + sequences.sum_per_sequence(shift)


def expectations(params, sequences, X, X2, topology, kind) -> Expectations:
    """E-step: posteriors summed into the statistics the M-step needs."""
    log_hidden, responsibility = hidden_log_density(params, X, X2, topology, kind)
    log_b, shift = shifted(log_hidden)
    post = kernels.forward_backward(sequences.pad(log_b), params.startprob, params.transmat,
                                    sequences.valid_pair)
    gamma = sequences.unpad(post.gamma)
    if topology.tied:
        gamma = gamma @ np.eye(topology.n_emission)[topology.emission_of]
    if responsibility is not None:
        K, n, N, M = responsibility.shape
        gamma = (gamma[..., None] * responsibility).reshape(K, n, N * M)
    return Expectations(loglik=post.loglik + sequences.sum_per_sequence(shift),
                        start=post.gamma[:, :, 0].sum(axis=1), xi_sum=post.xi_sum,
                        component_posterior=gamma, best_state_log_density=log_hidden.max(-1))


def maximisation(params, stats, X, X2, kind, min_covar, reseed_covars) -> Params:
    """M-step (Rabiner eqs. 40a-c, 52-54) with re-seeding of starved components."""
    startprob = stats.start / stats.start.sum(axis=-1, keepdims=True)
    outgoing = stats.xi_sum.sum(axis=-1, keepdims=True)
    # A hidden position never left (or never visited) keeps its transition row.
    transmat = np.where(outgoing > 0, stats.xi_sum / np.maximum(outgoing, kernels.TINY),
                        params.transmat)
    occupancy, first, second = emissions.moments(X, X2, stats.component_posterior, kind)
    means, covars = emissions.maximise(occupancy, first, second, kind, min_covar)
    K, N, M = params.weights.shape
    per_state = occupancy.reshape(K, N, M)
    state_total = per_state.sum(axis=-1, keepdims=True)
    weights = np.where(state_total > 0, per_state / np.maximum(state_total, kernels.TINY),
                       params.weights)
    updated = Params(startprob, transmat, weights, means, covars)
    _reseed(updated, occupancy < MIN_OCCUPANCY, X, stats.best_state_log_density,
            reseed_covars)
    return updated


def _reseed(params, starved, X, best_state_log_density, reseed_covars):
    """Move starved components onto the samples the model explains worst."""
    K, N, M = params.weights.shape
    for k in np.flatnonzero(starved.any(axis=1)):
        components = np.flatnonzero(starved[k])
        worst = np.argsort(best_state_log_density[k], kind="stable")[:components.size]
        worst = np.resize(worst, components.size)  # fewer samples than starved components
        params.means[k, components] = X[worst]
        params.covars[k, components] = reseed_covars
        if M > 1:
            weights = params.weights[k].reshape(-1)
            weights[components] = 1.0 / M
            params.weights[k] = weights.reshape(N, M) / weights.reshape(N, M).sum(-1,
                                                                                  keepdims=True)
