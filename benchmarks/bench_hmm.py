"""evoskill GaussianHMM against hmmlearn's GaussianHMM (implementation="scaling"), one process.

Workload (issue 4): 45 sequences x 600 samples x 25 dimensions drawn from a known 6-state model
with a smooth left-right-ish structure, 6 states, 30 Baum-Welch iterations (no early stop).
Both libraries start from the same initial parameters, so the timings compare EM itself.
hmmlearn is timed with the default BLAS threads and with one BLAS thread (evoskill always
runs single-threaded BLAS); the speed-up is against the faster of the two.  The restart
comparison times evoskill's full fit (initialisation and restart screening included).

Run: python benchmarks/bench_hmm.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from hmmlearn import hmm
from threadpoolctl import threadpool_limits

from evoskill.hmm import GaussianHMM

N_SEQUENCES, LENGTH, N_FEATURES, N_STATES, N_ITER = 45, 600, 25, 6, 30


def workload(seed=0):
    """Sequences from a 6-state model that mostly moves forward, with some returns."""
    rng = np.random.default_rng(seed)
    transmat = np.zeros((N_STATES, N_STATES))
    for i in range(N_STATES):
        transmat[i, i] = 0.97
        transmat[i, (i + 1) % N_STATES] = 0.025
        transmat[i, (i - 1) % N_STATES] = 0.005
    means = np.cumsum(rng.normal(scale=1.0, size=(N_STATES, N_FEATURES)), axis=0)
    scales = rng.uniform(0.5, 1.5, size=(N_STATES, N_FEATURES))
    sequences = []
    for _ in range(N_SEQUENCES):
        state = 0
        samples = np.empty((LENGTH, N_FEATURES))
        for t in range(LENGTH):
            samples[t] = means[state] + scales[state] * rng.standard_normal(N_FEATURES)
            state = rng.choice(N_STATES, p=transmat[state])
        sequences.append(samples)
    return np.concatenate(sequences), np.full(N_SEQUENCES, LENGTH)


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


def best_times(fits, repeat, budget=60.0):
    """Best wall time of each named fit over up to ``repeat`` rounds run in turn, so that
    load from other processes falls on every contender alike (fewer rounds once ``budget``
    seconds are spent).  Returns the times and the last model of each fit."""
    best = {name: np.inf for name in fits}
    models, spent = {}, 0.0
    for _ in range(repeat):
        for name, fit in fits.items():
            start = time.perf_counter()
            models[name] = fit()
            elapsed = time.perf_counter() - start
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


def single_blas_thread(fit):
    def limited():
        with threadpool_limits(limits=1, user_api="blas"):
            return fit()
    return limited


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timings are the best of N")
    args = parser.parse_args()
    X, lengths = workload()
    print(f"workload: {N_SEQUENCES} sequences x {LENGTH} samples x {N_FEATURES} features, "
          f"{N_STATES} states, {N_ITER} Baum-Welch iterations")
    for covariance in ("diag", "full"):
        params = initial_parameters(X, covariance)

        def reference(params=params, covariance=covariance):
            return hmmlearn_model(params, covariance).fit(X, lengths)

        def ours(params=params, covariance=covariance):
            return evoskill_model(params, covariance).fit(X, lengths)

        times, models = best_times({"threads": reference,
                                    "single": single_blas_thread(reference),
                                    "evoskill": ours}, args.repeat)
        t_ref = min(times["threads"], times["single"])
        final = models["threads"].monitor_.history[-1]
        gap = abs(models["evoskill"].history_[-1] - final) / abs(final)
        print(f"{covariance:>5}: hmmlearn {times['threads']:7.3f} s (1 BLAS thread "
              f"{times['single']:7.3f} s)  evoskill {times['evoskill']:6.3f} s  speed-up "
              f"{t_ref / times['evoskill']:5.1f}x  | peak memory hmmlearn "
              f"{peak_memory(single_blas_thread(reference)):5.1f} MiB  evoskill "
              f"{peak_memory(ours):5.1f} MiB  | "
              f"final log-likelihood rel. diff {gap:.1e}")
    # What a user runs: each library's own initialisation (hmmlearn: k-means with 10 inits;
    # evoskill: k-means++ seeding) followed by the same 30 iterations.
    times, _ = best_times({
        "hmmlearn": lambda: hmm.GaussianHMM(
            N_STATES, covariance_type="diag", n_iter=N_ITER, tol=-np.inf,
            implementation="scaling", random_state=0).fit(X, lengths),
        "evoskill": lambda: GaussianHMM(N_STATES, max_iter=N_ITER, tol=None,
                                        random_state=0).fit(X, lengths)}, args.repeat)
    print(f" diag, initialisation included: hmmlearn {times['hmmlearn']:7.3f} s  evoskill "
          f"{times['evoskill']:6.3f} s  speed-up {times['hmmlearn'] / times['evoskill']:5.1f}x")
    for covariance in ("diag", "full"):
        fits = {n: (lambda n=n: GaussianHMM(N_STATES, covariance=covariance, max_iter=N_ITER,
                                            tol=None, n_restarts=n,
                                            random_state=0).fit(X, lengths))
                for n in (1, 10)}
        times, _ = best_times(fits, args.repeat)
        for n, fit in fits.items():
            print(f"{covariance:>5}: evoskill fit with {n:2d} restart(s) {times[n]:7.3f} s  "
                  f"peak memory {peak_memory(fit):6.1f} MiB")
        print(f"{covariance:>5}: 10 restarts / 1 restart = {times[10] / times[1]:.2f}x")


if __name__ == "__main__":
    main()
