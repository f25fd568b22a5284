"""GaussianHMM: Baum-Welch Gaussian (mixture) HMMs with topologies (thesis 3.1.7, 4.8)."""

from __future__ import annotations

import functools

import numpy as np

from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from evoskill.blas import single_blas_thread
from evoskill.validation import Integer, Options, Real, validate_parameters

from . import emissions, em, kernels
from .init import INIT_METHODS, initial_params
from .sequences import make_grid, prepare
from .topology import make_topology


def _single_threaded_blas(method):
    """Run with one BLAS thread: the products here are small, so threads only add overhead
    (and oversubscribe the cores when the search evaluates candidates in parallel)."""

    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return method(*args, **kwargs)

    return wrapper


class GaussianHMM(BaseEstimator):
    """Hidden Markov model with Gaussian or Gaussian-mixture emissions.

    Parameters
    ----------
    n_states : int
        Number of emission states (qualitative states).  For ``topology="symmetric"`` the
        hidden chain has ``2 * n_states - 1`` positions that visit the emission states
        ``0 .. n_states-1 .. 0``; otherwise hidden positions and emission states coincide.
    covariance : {"diag", "full", "spherical"}
    n_mix : int
        Gaussian components per emission state.
    topology : str, boolean (n_states, n_states) mask or Topology
        ``"ergodic"``, ``"left-right"``, ``"bakis"``, ``"cyclic"``, ``"symmetric"``; see
        :mod:`evoskill.hmm.topology`.  Zeros of the transition mask stay zero.
    max_iter : int
        Maximum number of Baum-Welch iterations.
    tol : float or None
        Stop when the log-likelihood gains less than ``tol`` in an iteration; None runs
        exactly ``max_iter`` iterations (unless ``rtol`` stops it).
    rtol : float or None
        Also stop when the gain is below ``rtol`` times the absolute log-likelihood: a
        criterion that does not depend on the number of samples and dimensions.
    min_covar : float
        Floor on covariance eigenvalues (variances for diag / spherical).
    n_restarts : int
        Initialisations fitted side by side (batched in the same array operations); the one
        with the highest final log-likelihood is kept.  With ``init_means`` the first restart
        starts from them.
    screen_iter : int or None
        Short-run screening of restarts ("em-EM", Biernacki, Celeux & Govaert 2003): after
        this many iterations only the ``screen_keep`` restarts with the highest log-likelihood
        go on.  None runs every restart to the end.
    screen_keep : int
    init : {"k-means++", "random"}
        How restarts without given means seed the emission means (k-means++ seeding or
        random samples).  For chain topologies the seeds are put in chain order by the mean
        relative time of the samples nearest to each.
    random_state : None, int, numpy Generator or RandomState
    warm_start : bool
        If True and the model has parameters (fitted or set by hand), ``fit`` continues
        from them instead of initialising (one parameter set, restarts are ignored).

    Attributes
    ----------
    startprob_ : (n_hidden,)
    transmat_ : (n_hidden, n_hidden)
    means_ : (n_states, n_features), or (n_states, n_mix, n_features) if n_mix > 1
    covars_ : per covariance type, with the same leading axes as ``means_`` minus features:
        diag (..., n_features), full (..., n_features, n_features), spherical (...)
    weights_ : (n_states, n_mix) mixture weights
    n_iter_ : int, iterations run by the kept restart
    history_ : (n_iter_,) total log-likelihood before each M-step.  Never decreases beyond
        round-off, except at an iteration that re-seeded a component whose expected
        occupancy fell below ``em.MIN_OCCUPANCY`` samples.
    n_features_in_ : int
    topology_ : Topology

    Notes
    -----
    All sequences and restarts are processed together: the forward-backward recursion runs in
    compiled kernels over (restarts x sequences) lanes, or, with ``EVOSKILL_KERNELS=numpy``,
    as one numpy loop over time steps (see :mod:`evoskill.hmm.kernels`); emission densities
    and moments are single matrix products.
    Fitting and scoring run with one BLAS thread (threadpoolctl): the products are small,
    and the search runs candidates in parallel processes.
    """

    parameter_constraints = {
        "n_states": Integer(1),
        "covariance": Options(emissions.COVARIANCE_TYPES),
        "n_mix": Integer(1),
        "max_iter": Integer(1),
        "tol": Real(low=0.0, optional=True),
        "rtol": Real(low=0.0, optional=True),
        "min_covar": Real(low=0.0, low_inclusive=False),
        "n_restarts": Integer(1),
        "screen_iter": Integer(1, optional=True),
        "screen_keep": Integer(1),
        "init": Options(INIT_METHODS),
    }

    def __init__(self, n_states=2, covariance="diag", n_mix=1, topology="ergodic",
                 max_iter=100, tol=1e-4, rtol=None, min_covar=1e-3, n_restarts=1, screen_iter=5,
                 screen_keep=1, init="k-means++", random_state=None, warm_start=False):
        self.n_states = n_states
        self.covariance = covariance
        self.n_mix = n_mix
        self.topology = topology
        self.max_iter = max_iter
        self.tol = tol
        self.rtol = rtol
        self.min_covar = min_covar
        self.n_restarts = n_restarts
        self.screen_iter = screen_iter
        self.screen_keep = screen_keep
        self.init = init
        self.random_state = random_state
        self.warm_start = warm_start

    # ------------------------------------------------------------------ fitting
    @_single_threaded_blas
    def fit(self, X, lengths=None, init_means=None):
        """Baum-Welch on all sequences of ``X`` (concatenated, split by ``lengths``).

        ``init_means`` (n_means, n_features) seeds the first restart's emission means
        (see :func:`evoskill.hmm.init.seeds_from_given` for a row count other than
        ``n_states``).  Chain topologies need every sequence long enough to reach the last
        position (``topology_.min_length`` samples).
        """
        self.check_parameters()
        topology = make_topology(self.topology, self.n_states)
        X, lengths = prepare(X, lengths)
        short = np.flatnonzero(lengths < topology.min_length)
        if short.size:
            raise ValueError(
                f"the {topology.name} topology with {topology.n_hidden} hidden positions needs "
                f"sequences of at least {topology.min_length} samples; sequence {short[0]} has "
                f"{lengths[short[0]]}")
        # Shift the data to its mean so that the expanded squares stay accurate.
        origin = X.mean(axis=0)
        # Needed only if a component starves: computed then, once.
        base_covars = functools.cache(
            lambda: emissions.data_covariance(X - origin, self.covariance, self.min_covar))
        if self.warm_start and self._has_params():
            params = self._params(topology, origin)
        else:
            rng = _generator(self.random_state)
            given = None if init_means is None else _check_init_means(init_means, X) - origin
            params = initial_params(X - origin, lengths, topology, self.covariance, self.n_mix,
                                    self.min_covar, self.init, given, self.n_restarts, rng)
        products = emissions.design_products(self.covariance, X.shape[1])
        grid = make_grid(X, lengths, origin, products)
        history = self._baum_welch(params, grid, topology, base_covars)
        best = int(np.argmax([h[-1] for h in history]))
        self._set_params(params.take([best]), topology, origin, X.shape[1])
        self.history_ = np.array(history[best])
        self.n_iter_ = len(history[best])
        return self

    def _baum_welch(self, params, grid, topology, base_covars):
        n_sets = params.startprob.shape[0]
        history = [[] for _ in range(n_sets)]
        active = np.arange(n_sets)
        workspace = kernels.Workspace()
        for iteration in range(1, self.max_iter + 1):
            current = params.take(active)
            stats = em.expectations(current, grid, topology, self.covariance, workspace)
            params.put(active, em.maximisation(current, stats, grid, topology, self.covariance,
                                               self.min_covar, base_covars))
            still = np.ones(active.size, dtype=bool)
            for position, (k, loglik) in enumerate(zip(active, stats.loglik.sum(axis=1))):
                history[k].append(float(loglik))
                if len(history[k]) > 1:
                    still[position] = self._improving(history[k][-2], history[k][-1])
            active = active[still]
            if iteration == self.screen_iter and active.size > self.screen_keep:
                latest = np.array([history[k][-1] for k in active])
                active = np.sort(active[np.argsort(-latest, kind="stable")[:self.screen_keep]])
            if active.size == 0:
                break
        return history

    def _improving(self, before, after):
        gain = after - before
        if self.tol is not None and gain < self.tol:
            return False
        return self.rtol is None or gain >= self.rtol * abs(after)

    # ------------------------------------------------------------------ inference
    def score(self, X, lengths=None):
        """Total log-likelihood of all sequences."""
        return float(self.score_sequences(X, lengths).sum())

    @_single_threaded_blas
    def score_sequences(self, X, lengths=None):
        """Log-likelihood of each sequence, (n_sequences,)."""
        grid, params, topology = self._inference_inputs(X, lengths)
        return em.loglikelihood(params, grid, topology, self.covariance)[0]

    @_single_threaded_blas
    def score_merged(self, X, lengths, pairs, occupancy):
        """Total log-likelihood of ``X`` with the emissions of each pair ``(a, b)`` merged.

        Both states of a pair get the one Gaussian that matches their ``occupancy``-weighted
        moments (the M-step of a model whose two states share an emission); the transitions,
        and so the hidden structure, stay as fitted.  Returns ``(len(pairs),)`` totals.
        """
        if self.n_mix != 1:
            raise ValueError("merging states needs single-Gaussian emissions (n_mix = 1)")
        grid, params, topology = self._inference_inputs(X, lengths)
        pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
        weights = np.asarray(occupancy, dtype=float)[pairs] + 1e-12
        weights /= weights.sum(axis=1, keepdims=True)
        means = params.means[0][pairs]  # (P, 2, D)
        merged_mean = np.einsum("pi,pid->pd", weights, means)
        delta = means - merged_mean[:, None]
        covars = params.covars[0][pairs]
        if self.covariance == "diag":
            merged_covar = np.einsum("pi,pid->pd", weights, covars + delta**2)
        elif self.covariance == "spherical":
            merged_covar = np.einsum("pi,pi->p", weights, covars + (delta**2).mean(axis=-1))
        else:
            outer = delta[..., :, None] * delta[..., None, :]
            merged_covar = np.einsum("pi,pide->pde", weights, covars + outer)
        totals = np.empty(len(pairs))
        # Chunks of pairs keep the (pairs, rows, states) densities near 2**23 values.
        chunk = max(1, 2**23 // max(1, grid.X.shape[0] * self.n_states))
        for start in range(0, len(pairs), chunk):
            rows = np.arange(start, min(start + chunk, len(pairs)))
            sets = params.take(np.zeros(len(rows), dtype=np.intp))
            for side in (0, 1):
                sets.means[np.arange(len(rows)), pairs[rows, side]] = merged_mean[rows]
                sets.covars[np.arange(len(rows)), pairs[rows, side]] = merged_covar[rows]
            totals[rows] = em.loglikelihood(sets, grid, topology, self.covariance).sum(axis=1)
        return totals

    @_single_threaded_blas
    def score_samples(self, X, lengths=None):
        """Total log-likelihood and emission-state posteriors (n_samples, n_states)."""
        grid, params, topology = self._inference_inputs(X, lengths)
        stats = em.expectations(params, grid, topology, self.covariance)
        posterior = stats.component_posterior(grid, topology)[0]
        if self.n_mix > 1:
            posterior = posterior.reshape(posterior.shape[0], self.n_states, -1).sum(-1)
        return float(stats.loglik.sum()), posterior

    def predict_proba(self, X, lengths=None):
        """Posterior probability of each emission state at each sample (gamma)."""
        return self.score_samples(X, lengths)[1]

    @_single_threaded_blas
    def decode(self, X, lengths=None, *, hidden=False):
        """Viterbi: total log-probability of the best paths and the state path.

        The path holds emission-state ids, or hidden chain positions if ``hidden`` (they
        differ only for tied topologies such as ``symmetric``).
        """
        grid, params, topology = self._inference_inputs(X, lengths)
        log_b, shift, _ = em.shifted_emissions(params, grid, topology, self.covariance,
                                               kernels.Workspace())
        log_prob, paths = kernels.viterbi(log_b[:, 0], params.startprob[0], params.transmat[0],
                                          grid.lengths)
        path = paths.reshape(-1)[grid.rows]
        log_prob = float((log_prob + grid.sum_per_sequence(shift)[0]).sum())
        return log_prob, path if hidden else topology.emission_of[path]

    def predict(self, X, lengths=None):
        """Viterbi emission-state path."""
        return self.decode(X, lengths)[1]

    def unconstrained(self, stay) -> GaussianHMM:
        """An ergodic model with these emissions and no order between the states.

        ``stay`` (n_states,) are the self-transition probabilities; the rest of each row is
        spread evenly over the other states, and every state may start. Decoding with it shows
        the order the emissions alone find in the data, where a constrained topology imposes
        its own.
        """
        check_is_fitted(self, "means_")
        N = self.n_states
        stay = np.asarray(stay, dtype=float)
        if stay.shape != (N,) or not np.all((stay >= 0) & (stay <= 1)):
            raise ValueError(f"stay must hold {N} probabilities, got {stay!r}")
        transmat = np.repeat(((1.0 - stay) / max(N - 1, 1))[:, None], N, axis=1)
        np.fill_diagonal(transmat, stay if N > 1 else 1.0)
        free = GaussianHMM(N, covariance=self.covariance, n_mix=self.n_mix, topology="ergodic",
                           min_covar=self.min_covar, random_state=self.random_state)
        free.startprob_, free.transmat_ = np.full(N, 1.0 / N), transmat
        free.means_, free.covars_ = np.copy(self.means_), np.copy(self.covars_)
        if hasattr(self, "weights_"):
            free.weights_ = np.copy(self.weights_)
        free.n_features_in_ = np.shape(self.means_)[-1]
        free.topology_ = make_topology("ergodic", N)
        return free

    def with_background(self, mean, covar, weight) -> GaussianHMM:
        """This model with one more Gaussian, ``(mean, covar)`` in its covariance type, in every
        state's emission mixture at ``weight`` (the other components scaled by ``1 - weight``).

        Scoring new data with it bounds what a sample unlike every state can cost: at most
        ``-log(weight)`` nats below that Gaussian's density.
        """
        check_is_fitted(self, "means_")
        N, M = self.n_states, self.n_mix
        if not 0.0 < weight < 1.0:
            raise ValueError(f"weight must lie in (0, 1), got {weight!r}")
        extra = (N, 1) + np.shape(covar)
        mixed = GaussianHMM(N, covariance=self.covariance, n_mix=M + 1, topology=self.topology,
                            min_covar=self.min_covar, random_state=self.random_state)
        mixed.startprob_, mixed.transmat_ = np.copy(self.startprob_), np.copy(self.transmat_)
        mixed.means_ = np.concatenate([np.reshape(self.means_, (N, M, -1)),
                                       np.broadcast_to(mean, (N, 1, np.size(mean)))], axis=1)
        mixed.covars_ = np.concatenate([np.reshape(self.covars_, (N, M) + np.shape(covar)),
                                        np.broadcast_to(covar, extra)], axis=1)
        weights = np.reshape(getattr(self, "weights_", np.ones((N, 1))), (N, M))
        mixed.weights_ = np.concatenate([(1.0 - weight) * weights, np.full((N, 1), weight)], axis=1)
        mixed.n_features_in_ = np.size(mean)
        mixed.topology_ = self.topology_
        return mixed

    def sample(self, n_samples=1, random_state=None):
        """One sequence of ``n_samples`` from the model: (X, emission-state path)."""
        check_is_fitted(self, "means_")
        topology = make_topology(self.topology, self.n_states)
        params = self._params(topology, np.zeros(self.n_features_in_))
        rng = _generator(self.random_state if random_state is None else random_state)
        H = topology.n_hidden
        hidden = np.empty(n_samples, dtype=np.intp)
        hidden[0] = rng.choice(H, p=params.startprob[0])
        for t in range(1, n_samples):
            hidden[t] = rng.choice(H, p=params.transmat[0, hidden[t - 1]])
        states = topology.emission_of[hidden]
        mix = np.array([rng.choice(self.n_mix, p=params.weights[0, s]) for s in states])
        component = states * self.n_mix + mix
        D = self.n_features_in_
        factors = np.linalg.cholesky(
            emissions.full_matrices(params.covars[0], self.covariance, D))
        noise = np.einsum("nij,nj->ni", factors[component], rng.standard_normal((n_samples, D)))
        return params.means[0, component] + noise, states

    # ------------------------------------------------------------------ parameters
    def _inference_inputs(self, X, lengths):
        check_is_fitted(self, "means_")
        topology = make_topology(self.topology, self.n_states)
        n_features = np.shape(self.means_)[-1]
        X, lengths = prepare(X, lengths, n_features=n_features)
        # Work relative to the model's centre of mass, for accurate expanded squares.
        origin = np.mean(np.reshape(self.means_, (-1, n_features)), axis=0)
        params = self._params(topology, origin)
        products = emissions.design_products(self.covariance, n_features)
        return make_grid(X, lengths, origin, products), params, topology

    def _has_params(self):
        return all(hasattr(self, name)
                   for name in ("startprob_", "transmat_", "means_", "covars_"))

    def _params(self, topology, origin) -> em.Params:
        """Current attributes, validated, as a one-set Params relative to ``origin``."""
        H, N, M = topology.n_hidden, self.n_states, self.n_mix
        startprob = _check_distribution(self.startprob_, (H,), "startprob_")
        transmat = _check_distribution(self.transmat_, (H, H), "transmat_")
        D = np.shape(self.means_)[-1]
        mixture_axes = (N,) if M == 1 else (N, M)
        means = np.asarray(self.means_, dtype=float)
        if means.shape != mixture_axes + (D,) or not np.all(np.isfinite(means)):
            raise ValueError(f"means_ must be a finite array of shape {mixture_axes + (D,)}, "
                             f"got {means.shape}")
        covars = emissions.check_covars(self.covars_, self.covariance, mixture_axes, D)
        if hasattr(self, "weights_"):
            weights = _check_distribution(self.weights_, (N, M), "weights_")
        elif M == 1:
            weights = np.ones((N, 1))
        else:
            raise ValueError("weights_ must be set for a mixture model (n_mix > 1)")
        C = N * M
        # Copies: fitting updates Params in place and must not touch the caller's arrays.
        return em.Params(startprob[None].copy(), transmat[None].copy(), weights[None].copy(),
                         (means.reshape(C, D) - origin)[None],
                         covars.reshape((1, C) + covars.shape[len(mixture_axes):]).copy())

    def _set_params(self, params, topology, origin, n_features):
        N, M = self.n_states, self.n_mix
        mixture_axes = (N,) if M == 1 else (N, M)
        self.startprob_ = params.startprob[0]
        self.transmat_ = params.transmat[0]
        self.weights_ = params.weights[0]
        self.means_ = (params.means[0] + origin).reshape(mixture_axes + (n_features,))
        covars = params.covars[0]
        self.covars_ = covars.reshape(mixture_axes + covars.shape[1:])
        self.n_features_in_ = n_features
        self.topology_ = topology

    def check_parameters(self):
        """ValueError naming a hyperparameter that breaks :attr:`parameter_constraints`."""
        validate_parameters(self.parameter_constraints, self.get_params())


def _check_init_means(init_means, X):
    init_means = np.asarray(init_means, dtype=float)
    if init_means.ndim != 2 or init_means.shape[1] != X.shape[1] or init_means.shape[0] == 0:
        raise ValueError(f"init_means must have shape (n_means, {X.shape[1]}), got "
                         f"{init_means.shape}")
    if not np.all(np.isfinite(init_means)):
        raise ValueError("init_means contains NaN or infinity")
    return init_means


def _check_distribution(values, shape, name):
    values = np.asarray(values, dtype=float)
    if values.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {values.shape}")
    if not np.all(np.isfinite(values)) or values.min() < 0:
        raise ValueError(f"{name} must hold finite non-negative probabilities")
    if not np.allclose(values.sum(axis=-1), 1.0):
        raise ValueError(f"{name} must sum to 1 along its last axis")
    return values


def _generator(random_state):
    if isinstance(random_state, np.random.RandomState):
        return np.random.default_rng(random_state.randint(2 ** 32, dtype=np.uint64))
    return np.random.default_rng(random_state)


