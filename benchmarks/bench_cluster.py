"""Clustering engines side by side with scikit-fuzzy, in one process (issue 3).

Workload: 27,000 samples x 25 dimensions (45 repetitions x 600 samples), c = 6, m = 1.5,
100 iterations. Prints the times of ``skfuzzy.cmeans`` and ``evoskill.cluster.FCM`` from
identical starting points, their ratio, the time of RCA from 25 prototypes to convergence
relative to 100 FCM iterations, and the peak memory (tracemalloc) of each call.

    python benchmarks/bench_cluster.py [--repeats 5]

Runs on a synthetic data set of smoothly moving clustered trajectories (fixed seed) and, if
available, on the SF, SM and T groups (25 channels) of ``builtin:robonaut``.
"""

import argparse
import resource
import time
import tracemalloc

import numpy as np
import skfuzzy
from threadpoolctl import threadpool_limits

from evoskill.cluster import FCM, RCA
from evoskill.cluster._distances import squared_euclidean
from evoskill.cluster._fuzzy import fcm_memberships

N_CLUSTERS, M, N_ITER = 6, 1.5, 100


def synthetic_trajectories(n_repetitions=45, n_samples=600, n_features=25, seed=0):
    """Repetitions that dwell in 6 states along the out-and-back path 0 1 2 3 4 5 3 1 0, with
    smooth transitions (trails between clusters), jittered timing, slow drift and noise."""
    rng = np.random.default_rng(seed)
    states = rng.normal(0.0, 3.0, (N_CLUSTERS, n_features))
    visits = np.array([0, 1, 2, 3, 4, 5, 3, 1, 0])
    repetitions = []
    for _ in range(n_repetitions):
        durations = rng.dirichlet(np.full(len(visits), 8.0)) * n_samples
        boundaries = np.cumsum(durations)[:-1]
        t = np.arange(n_samples) + 0.5
        # smooth step between consecutive states, 25 samples wide
        steps = 1.0 / (1.0 + np.exp(-(t[:, None] - boundaries[None, :]) / 5.0))
        weights = np.diff(np.column_stack([np.ones(n_samples), steps, np.zeros(n_samples)]), axis=1) * -1.0
        path = weights @ states[visits]
        drift = np.cumsum(rng.normal(0.0, 0.02, (n_samples, n_features)), axis=0)
        repetitions.append(path + drift + rng.normal(0.0, 0.4, (n_samples, n_features)))
    return np.vstack(repetitions)


def robonaut_groups():
    try:
        from evoskill.data import load_dataset

        dataset = load_dataset("builtin:robonaut")
        X = np.vstack(dataset.arrays(["SF", "SM", "T"]))
    except Exception as error:  # the benchmark still runs on the synthetic data
        print(f"builtin:robonaut unavailable ({type(error).__name__}: {error})")
        return None
    spread = X.std(axis=0)
    return (X - X.mean(axis=0)) / np.where(spread > 0.0, spread, 1.0)


def best_time(call, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
    return min(times), result


def peak_memory(call):
    tracemalloc.start()
    tracemalloc.reset_peak()
    call()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def objective(X, centers, memberships):
    d2 = squared_euclidean(X - centers.mean(axis=0), centers - centers.mean(axis=0)).T
    return float((memberships**M * d2).sum())


def run(name, X, repeats):
    print(f"\n== {name}: {X.shape[0]} samples x {X.shape[1]} dimensions, c={N_CLUSTERS}, m={M}, "
          f"{N_ITER} iterations (best of {repeats}) ==")
    init = X[np.random.default_rng(1).choice(len(X), N_CLUSTERS, replace=False)]
    u0 = fcm_memberships(squared_euclidean(X, init), M)  # skfuzzy's (c, n) layout
    data_t = np.ascontiguousarray(X.T)

    def ours():
        return FCM(n_clusters=N_CLUSTERS, m=M, init=init, tol=None, max_iter=N_ITER).fit(X)

    def theirs():
        return skfuzzy.cmeans(data_t, N_CLUSTERS, M, error=0.0, maxiter=N_ITER, init=u0)

    fcm_default, fitted = best_time(ours, repeats)
    sk_default, (centers, u, *_) = best_time(theirs, repeats)
    with threadpool_limits(limits=1, user_api="blas"):
        fcm_single, _ = best_time(ours, repeats)
        sk_single, _ = best_time(theirs, repeats)
    ours_j, theirs_j = objective(X, fitted.centers_, fitted.memberships_), objective(X, centers, u.T)
    print(f"skfuzzy.cmeans       default BLAS threads {sk_default:8.3f} s   1 BLAS thread {sk_single:8.3f} s")
    print(f"evoskill FCM         default BLAS threads {fcm_default:8.3f} s   1 BLAS thread {fcm_single:8.3f} s")
    print(f"speed-up (skfuzzy / evoskill)             {sk_default / fcm_default:8.2f} x                 "
          f"{sk_single / fcm_single:8.2f} x")
    print(f"final objective  evoskill {ours_j:.10g}  skfuzzy {theirs_j:.10g}  "
          f"relative difference {abs(ours_j - theirs_j) / theirs_j:.2e}")

    for label, params in (("RCA thesis defaults (eta0=1)", {}), ("RCA eta0=5", {"eta0": 5.0})):
        def rca(params=params):
            return RCA(max_clusters=25, random_state=0, **params).fit(X)

        rca_time, rca_fit = best_time(rca, repeats)
        print(f"{label:30s} {rca_time:8.3f} s  = {rca_time / fcm_default:5.2f} x 100 FCM iterations; "
              f"{rca_fit.n_clusters_} clusters after {rca_fit.n_iter_} iterations")
        print(f"  peak memory {label:28s} {peak_memory(rca):8.1f} MiB")
    print(f"  peak memory evoskill FCM              {peak_memory(ours):8.1f} MiB")
    print(f"  peak memory skfuzzy.cmeans            {peak_memory(theirs):8.1f} MiB")
    print(f"  (input array: {X.nbytes / 2**20:.1f} MiB)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    run("synthetic trajectories (45 x 600)", synthetic_trajectories(), args.repeats)
    robonaut = robonaut_groups()
    if robonaut is not None:
        run("builtin:robonaut SF+SM+T (z-scored)", robonaut, args.repeats)
    print(f"\nprocess peak resident memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
