"""Parallel evaluation of candidates: local loky processes or a Dask distributed cluster.

Each worker process evaluates with one BLAS thread: the workers already fill the cores.
``evaluate`` is pure, so the scores do not depend on the backend or the number of workers;
they come back in the candidates' order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

from joblib import Parallel, delayed
from threadpoolctl import threadpool_limits

from evoskill.data import Dataset
from evoskill.errors import EvoskillError
from evoskill.fitness import Candidate, Score, Settings, evaluate

Progress = Callable[[int, int], None]  # (done, total)
CONNECT_TIMEOUT_S = 30  # waiting for a Dask scheduler


def evaluate_guarded(candidate: Candidate, dataset: Dataset, settings: Settings) -> Score:
    """``evaluate`` in a worker: one BLAS thread; a raise or a NaN fitness becomes a failed score."""
    with threadpool_limits(1):
        try:
            score = evaluate(candidate, dataset, settings)
        except Exception as error:  # a candidate that raises is a failed candidate, not a failed run
            return Score(candidate, 0.0, {}, None, None, 0.0, f"{type(error).__name__}: {error}")
    if not math.isfinite(score.fitness):
        return replace(score, fitness=0.0, failure=score.failure or "fitness is not finite")
    return score


class Evaluator:
    """Evaluates batches of candidates on one dataset; open it once per run (``with``)."""

    def __init__(self, dataset: Dataset, settings: Settings, workers: int = 2,
                 backend: str = "loky", scheduler: str | None = None):
        if backend not in ("loky", "dask"):
            raise EvoskillError(f"unknown backend {backend!r} (expected loky or dask)")
        self.dataset, self.settings, self.workers = dataset, settings, workers
        self.backend, self.scheduler = backend, scheduler
        self._client = self._dataset_future = None

    def __enter__(self) -> Evaluator:
        if self.backend == "dask":
            self._connect()
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def map(self, candidates: Sequence[Candidate], progress: Progress | None = None) -> list[Score]:
        """Scores of ``candidates`` in their order; ``progress(done, total)`` after each one."""
        if not candidates:
            return []
        if self.backend == "dask":
            return self._map_dask(candidates, progress)
        tasks = (delayed(evaluate_guarded)(c, self.dataset, self.settings) for c in candidates)
        scores = []
        for score in Parallel(n_jobs=self.workers, backend="loky", return_as="generator")(tasks):
            scores.append(score)
            if progress is not None:
                progress(len(scores), len(candidates))
        return scores

    def _connect(self) -> None:
        try:
            from distributed import Client
        except ImportError as error:
            raise EvoskillError("backend dask needs Dask: pip install 'evoskill[dask]'") from error
        try:
            self._client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
        except OSError as error:
            raise EvoskillError(f"cannot reach the Dask scheduler at {self.scheduler}: {error}") from error
        self._dataset_future = self._client.scatter(self.dataset, broadcast=True)

    def _map_dask(self, candidates: Sequence[Candidate], progress: Progress | None) -> list[Score]:
        from distributed import as_completed

        futures = self._client.map(
            evaluate_guarded, candidates, dataset=self._dataset_future, settings=self.settings, pure=False
        )
        for done, _ in enumerate(as_completed(futures), start=1):
            if progress is not None:
                progress(done, len(candidates))
        return self._client.gather(futures)
