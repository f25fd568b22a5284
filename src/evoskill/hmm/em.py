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
    gamma: np.ndarray  # (Tp, K, S, H) hidden-position posteriors, time-major (see kernels)
    responsibility: np.ndarray | None  # (K, n, N, M) components within mixture states
    best_state_log_density: np.ndarray  # (K, rows): best state's log density, 0 on padding

    def component_posterior(self, grid, topology) -> np.ndarray:
        """Posterior (K, n, C) of every emission component, in the order of X."""
        posterior = grid.samples_of(self.gamma)
        if topology.tied:
            posterior = posterior @ np.eye(topology.n_emission)[topology.emission_of]
        if self.responsibility is None:
            return posterior
        K, n, N, M = self.responsibility.shape
        return (posterior[..., None] * self.responsibility).reshape(K, n, N * M)


def hidden_log_density(params, grid, topology, kind, workspace):
    """Log emission density of every hidden position (K, n, H) and responsibilities."""
    K, C = params.means.shape[:2]
    log_components = emissions.log_density(
        grid, params.means, params.covars, kind,
        out=workspace.array("log_density", (K, grid.X.shape[0], C)))
    log_states, responsibility = emissions.mixture_log_prob(log_components,
                                                           kernels.safe_log(params.weights))
    if topology.tied:
        return log_states[..., topology.emission_of], responsibility
    return log_states, responsibility


def shifted_emissions(params, grid, topology, kind, workspace):
    """Time-major emissions shifted by their per-sample maximum (see kernels).

    Returns log_b (padded, K, S, H), the shifts (K, rows) on the grid with zeros on padding,
    and the responsibilities within mixture states.
    """
    fast = emissions.compiled_from_samples(params.weights.shape[-1])
    if fast is not None:
        K, H = params.startprob.shape
        log_b = workspace.array("log_b", (grid.padded, K, grid.n_sequences, H))
        shift = np.zeros((K, grid.valid.size))
        if kind == "full":
            kernel, coefficients = fast.full_emissions, emissions.full_coefficients(params.means, params.covars)
        else:
            kernel = fast.diagonal_emissions
            coefficients = emissions.diagonal_coefficients(params.means, params.covars, kind)
        kernel(grid.X, grid.lengths, *coefficients, topology.emission_of, log_b, shift)
        return log_b, shift, None
    log_hidden, responsibility = hidden_log_density(params, grid, topology, kind, workspace)
    log_b, shift = kernels.shift_emissions(log_hidden, grid.rows, grid.valid, grid.n_sequences,
                                           workspace, kernels.is_chain(params.transmat))
    return log_b, shift, responsibility


def loglikelihood(params, grid, topology, kind):
    """Log-likelihood (K, S) of every sequence under every parameter set."""
    log_b, shift, _ = shifted_emissions(params, grid, topology, kind, kernels.Workspace())
    loglik = kernels.loglikelihood(log_b, params.startprob, params.transmat, grid.lengths)
    return loglik + grid.sum_per_sequence(shift)


def expectations(params, grid, topology, kind, workspace=None) -> Expectations:
    """E-step: posteriors summed into the statistics the M-step needs.

    With a workspace, the posteriors live in it until the next call.
    """
    workspace = kernels.Workspace() if workspace is None else workspace
    log_b, shift, responsibility = shifted_emissions(params, grid, topology, kind, workspace)
    post = kernels.forward_backward(log_b, params.startprob, params.transmat, grid.lengths,
                                    workspace)
    return Expectations(loglik=post.loglik + grid.sum_per_sequence(shift),
                        start=post.gamma[0].sum(axis=1), xi_sum=post.xi_sum, gamma=post.gamma,
                        responsibility=responsibility, best_state_log_density=shift)


def maximisation(params, stats, grid, topology, kind, min_covar, reseed_covars) -> Params:
    """M-step (Rabiner eqs. 40a-c, 52-54) with re-seeding of starved components.

    ``reseed_covars()`` gives the covariance parameter of re-seeded components; it is called
    only if one is.
    """
    startprob = stats.start / stats.start.sum(axis=-1, keepdims=True)
    outgoing = stats.xi_sum.sum(axis=-1, keepdims=True)
    # A hidden position never left (or never visited) keeps its transition row; so does one
    # whose expected count underflows below TINY, where dividing would not give a distribution.
    transmat = np.where(outgoing > kernels.TINY, stats.xi_sum / np.maximum(outgoing, kernels.TINY),
                        params.transmat)
    occupancy, first, second = _moments(params, stats, grid, topology, kind)
    means, covars = emissions.maximise(occupancy, first, second, kind, min_covar)
    K, N, M = params.weights.shape
    per_state = occupancy.reshape(K, N, M)
    state_total = per_state.sum(axis=-1, keepdims=True)
    weights = np.where(state_total > kernels.TINY, per_state / np.maximum(state_total, kernels.TINY),
                       params.weights)
    updated = Params(startprob, transmat, weights, means, covars)
    _reseed(updated, occupancy < MIN_OCCUPANCY, grid, stats.best_state_log_density,
            reseed_covars)
    return updated


def _moments(params, stats, grid, topology, kind):
    """Occupancy, first and second moments per component (see emissions.moments)."""
    fast = emissions.compiled_from_samples(params.weights.shape[-1])
    if fast is None:
        return emissions.moments(grid, stats.component_posterior(grid, topology), kind)
    K, C, D = params.means.shape
    occupancy, first = np.empty((K, C)), np.empty((K, C, D))
    second = np.empty(params.covars.shape if kind == "full" else (K, C, D))
    kernel = fast.full_moments if kind == "full" else fast.diagonal_moments
    kernel(grid.X, grid.lengths, stats.gamma, topology.emission_of, occupancy, first, second)
    return occupancy, first, second


def _reseed(params, starved, grid, best_state_log_density, reseed_covars):
    """Move starved components onto the samples the model explains worst."""
    K, N, M = params.weights.shape
    for k in np.flatnonzero(starved.any(axis=1)):
        components = np.flatnonzero(starved[k])
        fit = best_state_log_density[k, grid.rows]
        worst = np.argsort(fit, kind="stable")[:min(components.size, fit.size)]
        worst = np.resize(worst, components.size)  # fewer samples than starved components
        params.means[k, components] = grid.X[worst]
        params.covars[k, components] = reseed_covars()
        if M > 1:
            params.weights[k].reshape(-1)[components] = 1.0 / M
            params.weights[k] /= params.weights[k].sum(axis=-1, keepdims=True)
