"""One whole candidate evaluation against one hmmlearn fit on the same features, one process.

The evaluation (``evoskill.fitness.evaluate``: preprocessing, RCA, the HMM fit, decoding, the
held-out fits and the QS metrics) is compared with ONE
``hmmlearn.hmm.GaussianHMM(6, covariance_type="diag", n_iter=50, tol=-inf,
implementation="scaling")`` fit on the candidate's preprocessed features, on two datasets:

- builtin:robonaut, candidate SF+SM+T, 6 states, ergodic (45 recordings of ~600 samples);
- few long recordings: two recordings of 14,000 and 7,000 samples x 6 channels drawn from a
  6-state HMM, candidate = all groups, 6 states.

Everything runs with one thread (BLAS and OpenMP, as in the search: one worker process per
core); times are CPU seconds of this process (``time.process_time``, which other load on the
machine disturbs far less than wall time), the median of ``--repeat`` rounds, each contender
run in turn.  The compiled
kernels are loaded from their cache before timing; that time, and the time a fresh process
takes to compile them without a cache, are printed apart.
The ratio evaluation / hmmlearn fit is the figure of merit (target <= 0.25).

Run: python benchmarks/bench_evaluation.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hmmlearn import hmm
from threadpoolctl import threadpool_limits

from evoskill.data import Dataset, load_dataset
from evoskill.data.model import Recording
from evoskill.feature_cache import cache_for
from evoskill.fitness import Candidate, Settings, evaluate
from evoskill.hmm import GaussianHMM, kernels
from evoskill.preprocess import Preprocessor

N_STATES = 6


def long_recordings(lengths=(14_000, 7_000), n_channels=6, seed=0) -> Dataset:
    """Recordings drawn from a sticky 6-state Gaussian HMM, channels in three groups of two."""
    rng = np.random.default_rng(seed)
    transmat = np.full((N_STATES, N_STATES), 0.01 / (N_STATES - 1))
    np.fill_diagonal(transmat, 0.99)
    means = rng.normal(scale=2.0, size=(N_STATES, n_channels))
    columns = tuple(f"c{i}" for i in range(n_channels))
    recordings = []
    for index, length in enumerate(lengths):
        states = np.empty(length, dtype=int)
        states[0] = rng.integers(N_STATES)
        for t in range(1, length):
            states[t] = rng.choice(N_STATES, p=transmat[states[t - 1]])
        values = means[states] + rng.standard_normal((length, n_channels))
        recordings.append(Recording(name=f"long{index + 1}", location=1, repetition=index + 1,
                                    columns=columns, values=values, rate_hz=50.0))
    groups = {f"g{g}": columns[2 * g:2 * g + 2] for g in range(n_channels // 2)}
    return Dataset(name="long", groups=groups, recordings=recordings)


def hmmlearn_fit(X, lengths):
    return hmm.GaussianHMM(N_STATES, covariance_type="diag", n_iter=50, tol=-np.inf,
                           implementation="scaling", random_state=0).fit(X, lengths)


def warm_up():
    """Load (or compile) the compiled kernels; returns the seconds it took."""
    start = time.perf_counter()
    X = np.random.default_rng(0).normal(size=(50, 2))
    model = GaussianHMM(2, max_iter=2).fit(X, [30, 20])
    model.predict(X, [30, 20])
    model.score(X, [30, 20])
    return time.perf_counter() - start


def compile_seconds():
    """Seconds a fresh process needs to compile the kernels without any cache."""
    with tempfile.TemporaryDirectory() as cache:
        code = ("import bench_evaluation; "
                "print(bench_evaluation.warm_up())")
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).parent,
                              env={**os.environ, "NUMBA_CACHE_DIR": cache})
    return float(done.stdout.split()[-1])


def median_times(runs, repeat):
    times = {name: [] for name in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            start = time.process_time()
            run()
            times[name].append(time.process_time() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def compare(label, dataset, candidate, repeat):
    features = Preprocessor.for_groups(dataset, candidate.groups).fit_transform(
        dataset.recordings)
    settings = Settings()
    score = evaluate(candidate, dataset, settings)
    if not score.ok:
        raise SystemExit(f"{label}: the evaluation failed: {score.failure}")

    def with_backend(backend):
        def run():
            kernels.BACKEND = backend
            cache_for(dataset, settings.preprocess).forget_derived()  # time RCA every round
            try:
                return evaluate(candidate, dataset, settings)
            finally:
                kernels.BACKEND = "numba"
        return run

    times = median_times({"hmmlearn": lambda: hmmlearn_fit(features.X, features.lengths),
                          "numba": with_backend("numba"), "numpy": with_backend("numpy")},
                         repeat)
    print(f"{label}: {features.X.shape[0]} samples x {features.X.shape[1]} features in "
          f"{features.lengths.size} recordings, fitness {score.fitness:.4f}")
    print(f"  hmmlearn fit {times['hmmlearn']:6.3f} s  evaluation {times['numba']:6.3f} s "
          f"(numpy path {times['numpy']:6.3f} s)  ratio evaluation / hmmlearn fit "
          f"{times['numba'] / times['hmmlearn']:.2f} (numpy path "
          f"{times['numpy'] / times['hmmlearn']:.2f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timings are the median of N")
    args = parser.parse_args()
    with threadpool_limits(limits=1):
        print(f"compiled kernels: {compile_seconds():.1f} s to compile without a cache (once per "
              f"install), {warm_up():.2f} s to load them from the cache in this process")
        compare("builtin:robonaut SF+SM+T", load_dataset("builtin:robonaut"),
                Candidate(("SF", "SM", "T"), n_states=N_STATES, topology="ergodic"), args.repeat)
        dataset = long_recordings()
        compare("two long recordings, all groups", dataset,
                Candidate(tuple(dataset.group_names), n_states=N_STATES, topology="ergodic"),
                args.repeat)


if __name__ == "__main__":
    main()
