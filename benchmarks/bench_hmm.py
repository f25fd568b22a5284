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


def timed(fit, repeat, budget=30.0):
    """Best wall time of up to ``repeat`` runs (fewer once ``budget`` seconds are spent) and
    the peak traced memory of one more run."""
    best, spent = np.inf, 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        model = fit()
        elapsed = time.perf_counter() - start
        best, spent = min(best, elapsed), spent + elapsed
        if spent > budget:
            break
    tracemalloc.start()
    fit()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, peak / 2 ** 20, model


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timings are the best of N")
    args = parser.parse_args()
    X, lengths = workload()
    print(f"workload: {N_SEQUENCES} sequences x {LENGTH} samples x {N_FEATURES} features, "
          f"{N_STATES} states, {N_ITER} Baum-Welch iterations")
    for covariance in ("diag", "full"):
        params = initial_parameters(X, covariance)
        t_threads, mem_ref, ref = timed(
            lambda: hmmlearn_model(params, covariance).fit(X, lengths), args.repeat)
        with threadpool_limits(limits=1, user_api="blas"):
            t_single, _, _ = timed(lambda: hmmlearn_model(params, covariance).fit(X, lengths),
                                   args.repeat)
        t_ref = min(t_threads, t_single)
        t_ours, mem_ours, ours = timed(
            lambda: evoskill_model(params, covariance).fit(X, lengths), args.repeat)
        gap = abs(ours.history_[-1] - ref.monitor_.history[-1]) / abs(ref.monitor_.history[-1])
        print(f"{covariance:>5}: hmmlearn {t_threads:7.3f} s (1 BLAS thread {t_single:7.3f} s)  "
              f"evoskill {t_ours:6.3f} s  speed-up {t_ref / t_ours:5.1f}x  | peak memory "
              f"hmmlearn {mem_ref:5.1f} MiB  evoskill {mem_ours:5.1f} MiB  | final "
              f"log-likelihood rel. diff {gap:.1e}")
    # What a user runs: each library's own initialisation (hmmlearn: k-means with 10 inits;
    # evoskill: k-means++ seeding) followed by the same 30 iterations.
    reference = timed(lambda: hmm.GaussianHMM(
        N_STATES, covariance_type="diag", n_iter=N_ITER, tol=-np.inf, implementation="scaling",
        random_state=0).fit(X, lengths), args.repeat)[0]
    ours = timed(lambda: GaussianHMM(N_STATES, max_iter=N_ITER, tol=None, random_state=0).fit(
        X, lengths), args.repeat)[0]
    print(f" diag, initialisation included: hmmlearn {reference:7.3f} s  evoskill "
          f"{ours:6.3f} s  speed-up {reference / ours:5.1f}x")
    for covariance in ("diag", "full"):
        times = {}
        for n_restarts in (1, 10):
            model = GaussianHMM(N_STATES, covariance=covariance, max_iter=N_ITER, tol=None,
                                n_restarts=n_restarts, random_state=0)
            times[n_restarts], memory, _ = timed(lambda m=model: m.fit(X, lengths), args.repeat)
            print(f"{covariance:>5}: evoskill fit with {n_restarts:2d} restart(s) "
                  f"{times[n_restarts]:7.3f} s  peak memory {memory:6.1f} MiB")
        print(f"{covariance:>5}: 10 restarts / 1 restart = {times[10] / times[1]:.2f}x")


if __name__ == "__main__":
    main()
