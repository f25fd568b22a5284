"""evoskill GaussianHMM against hmmlearn's GaussianHMM (implementation="scaling"), one process.

1. Baum-Welch time per iteration from the same initial parameters (fixed iteration count, no
   early stop), diag and full covariances, on two shapes drawn from a known 6-state model with
   a smooth left-right-ish structure:
   - thesis (issue 4): 45 sequences x 600 samples x 25 dimensions;
   - long recordings: two sequences of 14,000 and 7,000 samples x 6 dimensions;
   and on the Robonaut demo's features (SF+SM+T, 45 recordings x 25 features), where the
   improbable states underflow as they do on real sensors. There, with full covariances, some
   states reach evoskill's covariance floor, which hmmlearn's M-step does not have, so the two
   fits part (the line says how many states are floored).
   evoskill runs with its compiled kernels and with its numpy recursions
   (``kernels.BACKEND = "numpy"``); everything runs with one thread, as in the search (one
   worker process per core).  Targets: diag >= 8x, full >= 15x.
2. What a user runs (each library's own initialisation) and the cost of restarts.
3. Left-right chains (12 states, the thesis shape, diag), where evoskill's recursions leave
   the structural zeros out: Baum-Welch time per iteration from the same initial parameters.

Times are CPU seconds of this process (``time.process_time``; one thread, so on an idle
machine they equal wall time), which other load on the machine disturbs far less than wall
time.  The compiled kernels are loaded (or compiled) before any timing; that time is printed.

Run: python benchmarks/bench_hmm.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from hmmlearn import hmm
from threadpoolctl import threadpool_limits

from evoskill.hmm import GaussianHMM, kernels

N_STATES, N_ITER = 6, 10
SHAPES = {"thesis 45 x 600 x 25": ([600] * 45, 25), "long 14000 + 7000 x 6": ([14000, 7000], 6)}


def workload(lengths, n_features, seed=0):
    """Sequences from a 6-state model that mostly moves forward, with some returns."""
    rng = np.random.default_rng(seed)
    transmat = np.zeros((N_STATES, N_STATES))
    for i in range(N_STATES):
        transmat[i, i] = 0.97
        transmat[i, (i + 1) % N_STATES] = 0.025
        transmat[i, (i - 1) % N_STATES] = 0.005
    means = np.cumsum(rng.normal(scale=1.0, size=(N_STATES, n_features)), axis=0)
    scales = rng.uniform(0.5, 1.5, size=(N_STATES, n_features))
    sequences = []
    for length in lengths:
        state = 0
        samples = np.empty((length, n_features))
        for t in range(length):
            samples[t] = means[state] + scales[state] * rng.standard_normal(n_features)
            state = rng.choice(N_STATES, p=transmat[state])
        sequences.append(samples)
    return np.concatenate(sequences), np.asarray(lengths)


def initial_parameters(X, covariance, seed=1):
    """Shared starting point: means at random samples, data covariance, sticky transitions."""
    rng = np.random.default_rng(seed)
    means = X[rng.choice(X.shape[0], N_STATES, replace=False)]
    transmat = np.full((N_STATES, N_STATES), 0.05 / (N_STATES - 1))
    np.fill_diagonal(transmat, 0.95)
    startprob = np.full(N_STATES, 1.0 / N_STATES)
    cov = np.cov(X, rowvar=False)
    covars = (np.tile(np.diag(cov), (N_STATES, 1)) if covariance == "diag"
              else np.tile(cov, (N_STATES, 1, 1)))
    return startprob, transmat, means, covars


def hmmlearn_model(params, covariance):
    model = hmm.GaussianHMM(N_STATES, covariance_type=covariance, n_iter=N_ITER, tol=-np.inf,
                            implementation="scaling", init_params="", params="stmc",
                            covars_prior=0.0, covars_weight=0.0 if covariance == "full" else 1.0)
    model.startprob_, model.transmat_, model.means_, model.covars_ = params
    return model


def evoskill_model(params, covariance):
    model = GaussianHMM(N_STATES, covariance=covariance, max_iter=N_ITER, tol=None,
                        warm_start=True)
    model.startprob_, model.transmat_, model.means_, model.covars_ = params
    return model


def with_backend(backend, fit):
    def run():
        kernels.BACKEND = backend
        try:
            return fit()
        finally:
            kernels.BACKEND = "numba"
    return run


def warm_up():
    """Load (or compile) the compiled kernels; returns the seconds it took."""
    start = time.perf_counter()
    X, lengths = workload([30, 20], 2)
    for covariance in ("diag", "full"):
        GaussianHMM(N_STATES, covariance=covariance, max_iter=2).fit(X, lengths).predict(X)
    return time.perf_counter() - start


def best_times(fits, repeat, budget=60.0):
    """Best CPU time of each named fit over up to ``repeat`` rounds run in turn, so that
    load from other processes falls on every contender alike (fewer rounds once ``budget``
    seconds are spent).  Returns the times and the last model of each fit."""
    best = {name: np.inf for name in fits}
    models, spent = {}, 0.0
    for _ in range(repeat):
        for name, fit in fits.items():
            start = time.process_time()
            models[name] = fit()
            elapsed = time.process_time() - start
            best[name], spent = min(best[name], elapsed), spent + elapsed
        if spent > budget:
            break
    return best, models


def peak_memory(fit):
    """Peak memory traced during one fit, MiB."""
    tracemalloc.start()
    fit()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2 ** 20


def robonaut_features():
    """The Robonaut demo's candidate SF+SM+T as the search preprocesses it (45 recordings of
    502-724 samples x 25 features): real features, whose improbable states underflow far
    below the double range, unlike the drawn workloads."""
    from evoskill.data import load_dataset
    from evoskill.feature_cache import cache_for

    dataset = load_dataset("builtin:robonaut")  # the cache holds it weakly
    features, _ = cache_for(dataset, {}).features(("SF", "SM", "T"))
    return features.X, features.lengths


def per_iteration(repeat):
    """Section 1: ms per Baum-Welch iteration and speed-ups, per shape and covariance."""
    shapes = {shape: workload(lengths, n_features) for shape, (lengths, n_features) in SHAPES.items()}
    shapes["Robonaut SF+SM+T x 25"] = robonaut_features()
    for shape, (X, lengths) in shapes.items():
        for covariance in ("diag", "full"):
            params = initial_parameters(X, covariance)

            def reference(params=params, covariance=covariance):
                return hmmlearn_model(params, covariance).fit(X, lengths)

            def ours(params=params, covariance=covariance):
                return evoskill_model(params, covariance).fit(X, lengths)

            times, models = best_times({"hmmlearn": reference, "numba": ours,
                                        "numpy": with_backend("numpy", ours)}, repeat)
            ms = {name: 1e3 * t / N_ITER for name, t in times.items()}
            final = models["hmmlearn"].monitor_.history[-1]
            gap = max(abs(models[name].history_[-1] - final) / abs(final)
                      for name in ("numba", "numpy"))
            floored = n_floored(models["numba"], covariance)
            print(f"{shape:>22} {covariance:>4}: ms/iteration hmmlearn {ms['hmmlearn']:8.2f}  "
                  f"evoskill {ms['numba']:7.2f} (numpy path {ms['numpy']:7.2f})  speed-up "
                  f"{ms['hmmlearn'] / ms['numba']:5.1f}x (numpy path "
                  f"{ms['hmmlearn'] / ms['numpy']:5.1f}x)  | final log-likelihood rel. diff "
                  f"{gap:.1e}" + (f" ({floored} states at evoskill's covariance floor)" if floored else ""))


def n_floored(model, covariance):
    """States with a variance (diag) or eigenvalue (full) at evoskill's floor ``min_covar``.
    hmmlearn's M-step has no floor for full covariances (its min_covar enters only its
    initialisation), so where evoskill's floor binds the two fits part."""
    lowest = (model.covars_.min(axis=-1) if covariance == "diag"
              else np.linalg.eigvalsh(model.covars_)[:, 0])
    return int(np.sum(lowest <= model.min_covar * (1 + 1e-9)))


def user_runs(repeat):
    X, lengths = workload(*SHAPES["thesis 45 x 600 x 25"])
    # What a user runs: each library's own initialisation (hmmlearn: k-means with 10 inits;
    # evoskill: k-means++ seeding) followed by the same iterations.
    times, _ = best_times({
        "hmmlearn": lambda: hmm.GaussianHMM(
            N_STATES, covariance_type="diag", n_iter=N_ITER, tol=-np.inf,
            implementation="scaling", random_state=0).fit(X, lengths),
        "evoskill": lambda: GaussianHMM(N_STATES, max_iter=N_ITER, tol=None,
                                        random_state=0).fit(X, lengths)}, repeat)
    print(f" diag, initialisation included: hmmlearn {times['hmmlearn']:7.3f} s  evoskill "
          f"{times['evoskill']:6.3f} s  speed-up {times['hmmlearn'] / times['evoskill']:5.1f}x")
    for covariance in ("diag", "full"):
        fits = {n: (lambda n=n: GaussianHMM(N_STATES, covariance=covariance, max_iter=N_ITER,
                                            tol=None, n_restarts=n,
                                            random_state=0).fit(X, lengths))
                for n in (1, 10)}
        times, _ = best_times(fits, repeat)
        for n, fit in fits.items():
            print(f"{covariance:>5}: evoskill fit with {n:2d} restart(s) {times[n]:7.3f} s  "
                  f"peak memory {peak_memory(fit):6.1f} MiB")
        print(f"{covariance:>5}: 10 restarts / 1 restart = {times[10] / times[1]:.2f}x")


CHAIN_STATES = 12


def chain_workload(n_sequences=45, length=600, n_features=25, seed=0):
    """Sequences that walk a 12-state chain once each, with random dwell times."""
    rng = np.random.default_rng(seed)
    means = np.cumsum(rng.normal(scale=1.0, size=(CHAIN_STATES, n_features)), axis=0)
    sequences = []
    for _ in range(n_sequences):
        cuts = np.sort(rng.choice(np.arange(1, length), CHAIN_STATES - 1, replace=False))
        states = np.repeat(np.arange(CHAIN_STATES), np.diff(np.r_[0, cuts, length]))
        sequences.append(means[states] + rng.standard_normal((length, n_features)))
    return np.concatenate(sequences), np.full(n_sequences, length), means


def chains(repeat):
    """Section 3: left-right Baum-Welch, per iteration, from the same initial parameters."""
    X, lengths, means = chain_workload()
    rng = np.random.default_rng(1)
    transmat = np.diag(np.full(CHAIN_STATES, 0.95)) + np.diag(np.full(CHAIN_STATES - 1, 0.05), 1)
    transmat[-1, -1] = 1.0
    startprob = np.eye(CHAIN_STATES)[0]
    params = (startprob, transmat, means + rng.normal(scale=0.3, size=means.shape),
              np.tile(X.var(axis=0), (CHAIN_STATES, 1)))

    def reference():
        model = hmm.GaussianHMM(CHAIN_STATES, covariance_type="diag", n_iter=N_ITER,
                                tol=-np.inf, implementation="scaling", init_params="",
                                params="stmc", covars_prior=0.0)
        model.startprob_, model.transmat_, model.means_, model.covars_ = params
        return model.fit(X, lengths)

    def ours():
        model = GaussianHMM(CHAIN_STATES, topology="left-right", max_iter=N_ITER, tol=None,
                            warm_start=True)
        model.startprob_, model.transmat_, model.means_, model.covars_ = params
        return model.fit(X, lengths)

    times, models = best_times({"hmmlearn": reference, "numba": ours,
                                "numpy": with_backend("numpy", ours)}, repeat)
    ms = {name: 1e3 * t / N_ITER for name, t in times.items()}
    final = models["hmmlearn"].monitor_.history[-1]
    gap = max(abs(models[name].history_[-1] - final) / abs(final) for name in ("numba", "numpy"))
    print(f" left-right 12 states diag: ms/iteration hmmlearn {ms['hmmlearn']:8.2f}  evoskill "
          f"{ms['numba']:7.2f} (numpy path {ms['numpy']:7.2f})  speed-up "
          f"{ms['hmmlearn'] / ms['numba']:5.1f}x  | final log-likelihood rel. diff {gap:.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timings are the best of N")
    args = parser.parse_args()
    with threadpool_limits(limits=1):
        print(f"compiled kernels loaded in {warm_up():.2f} s (compiled if no cache was found)")
        print(f"1. {N_STATES} states, {N_ITER} Baum-Welch iterations, same initial parameters")
        per_iteration(args.repeat)
        print("2. thesis shape, each library's own initialisation, restarts")
        user_runs(args.repeat)
        print("3. left-right chains, thesis shape, same initial parameters")
        chains(args.repeat)


if __name__ == "__main__":
    main()
