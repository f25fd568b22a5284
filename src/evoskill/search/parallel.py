"""Parallel evaluation of candidates: local loky processes or a Dask distributed cluster.

Each worker process evaluates with one BLAS thread: the workers already fill the cores. The
dataset and settings (the full ones, and the cheap ones of a pruning search) reach each worker
once, when it starts (a loky initializer, or a Dask broadcast); a task carries only its
candidate and which of the settings to use. ``evaluate`` is pure, so the scores do not
depend on the backend or the number of workers; they come back in the candidates' order.

A search's stop signals (evoskill.search.signals) are checked while the main process waits
for results, at least every ``POLL_S``; an evaluation in the main process is cut short at once.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import replace

from joblib.externals.loky import ProcessPoolExecutor
from joblib.externals.loky.process_executor import BrokenProcessPool

from evoskill.data import Dataset
from evoskill.errors import EvoskillError
from evoskill.fitness import Candidate, Score, Settings, evaluate
from evoskill.search.signals import StopSignals

Progress = Callable[[int, int, Score], None]  # (done, total, the score just made)
CONNECT_TIMEOUT_S = 30  # waiting for a Dask scheduler
HAND_OVER_TIMEOUT_S = 5  # an interrupted pool: waiting for queued tasks to reach a worker
POLL_S = 0.1  # waiting for results: how often a stop request is looked at
PARENT_POLL_S = 1.0  # a local worker: how often it looks whether the main process still runs


def evaluate_guarded(candidate: Candidate, dataset: Dataset, settings: Settings) -> Score:
    """``evaluate`` in a worker (one BLAS thread, as everywhere); a raise or a NaN fitness
    becomes a failed score."""
    try:
        score = evaluate(candidate, dataset, settings)
    except Exception as error:  # a candidate that raises is a failed candidate, not a failed run
        return Score(candidate, 0.0, {}, None, None, 0.0, f"{type(error).__name__}: {error}")
    if not math.isfinite(score.fitness):
        return replace(score, fitness=0.0, failure=score.failure or "fitness is not finite")
    return score


_installed: tuple[Dataset, dict[bool, Settings]] | None = None  # a local worker's dataset and settings by cheapness


def _install(dataset: Dataset, settings: dict[bool, Settings]) -> None:
    """A local worker's initializer. Ctrl-C reaches the whole process group: the main process
    decides what it means (it stops the workers), so a worker ignores it. A worker ends with
    the main process, however that ends."""
    global _installed
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    _installed = dataset, settings


def _exit_with_parent(parent: int) -> None:
    """End this worker once its parent is gone (a run killed with SIGKILL, or by the OOM
    killer). A loky worker waits on its call queue for ever, and keeps its memory: each held
    400 MB on the Robonaut data."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _evaluate_installed(candidate: Candidate, cheap: bool) -> Score:
    dataset, settings = _installed
    return evaluate_guarded(candidate, dataset, settings[cheap])


class Evaluator:
    """Evaluates batches of candidates on one dataset; open it once per run (``with``).

    ``cheap`` are the settings of the cheap evaluation (evoskill.search.fidelity), if the run
    prunes; ``stop`` the search's stop signals.
    """

    def __init__(self, dataset: Dataset, settings: Settings, workers: int = 2,
                 backend: str = "loky", scheduler: str | None = None, cheap: Settings | None = None,
                 stop: StopSignals | None = None):
        if backend not in ("loky", "dask"):
            raise EvoskillError(f"unknown backend {backend!r} (expected loky or dask)")
        self.dataset, self.workers = dataset, workers
        self.settings = {False: settings} if cheap is None else {False: settings, True: cheap}
        self.backend, self.scheduler = backend, scheduler
        self.stop = StopSignals() if stop is None else stop  # an inactive one never stops
        self._client = self._dataset_future = self._pool = None
        self._running: dict = {}  # the local pool's submitted, unfinished tasks

    def __enter__(self) -> Evaluator:
        if self.backend == "dask":
            self._connect()
        elif self.workers > 1:
            self._pool = ProcessPoolExecutor(self.workers, initializer=_install,
                                             initargs=(self.dataset, self.settings))
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._pool is not None:
            if exc[0] is not None:
                self._let_tasks_start()
            self._pool.shutdown(kill_workers=exc[0] is not None)
            self._pool = None

    def map(self, candidates: Sequence[Candidate], progress: Progress | None = None,
            cheap: bool = False) -> list[Score]:
        """Scores of ``candidates`` in their order (``cheap``: with the cheap settings);
        ``progress(done, total, score)`` after each one."""
        if not candidates:
            return []
        if self.backend == "dask":
            return self._map_dask(candidates, progress, cheap)
        if self._pool is None:
            results = self._map_here(candidates, cheap)
        else:
            results = self._map_local(candidates, cheap)
        scores = []
        for score in results:
            scores.append(score)
            if progress is not None:
                progress(len(scores), len(candidates), score)
        return scores

    def _map_here(self, candidates: Sequence[Candidate], cheap: bool):
        for candidate in candidates:
            with self.stop.interruptible():
                score = evaluate_guarded(candidate, self.dataset, self.settings[cheap])
            yield score

    def _map_local(self, candidates: Sequence[Candidate], cheap: bool):
        """Scores in the candidates' order, with at most one task per worker (plus one) queued.

        Interrupting a run shuts the pool down with its workers killed. Loky's manager thread
        then fails with a KeyError for a task still waiting to be handed to a worker, so at most
        as many tasks are submitted as its call queue takes at once, and ``__exit__`` lets them
        all be handed over before it shuts down.
        """
        queued = iter(enumerate(candidates))
        running = self._running = {}
        done, next_index = {}, 0

        def submit_next() -> None:
            for index, candidate in queued:
                running[self._pool.submit(_evaluate_installed, candidate, cheap)] = index
                return

        for _ in range(self.workers + 1):
            submit_next()
        try:
            while running:
                finished, _ = wait(running, timeout=POLL_S, return_when=FIRST_COMPLETED)
                self.stop.check()
                for future in finished:
                    done[running.pop(future)] = future.result()
                while next_index in done:
                    yield done.pop(next_index)
                    next_index += 1
                for _ in finished:
                    submit_next()
        except BrokenProcessPool as error:
            raise EvoskillError(f"a worker process died (out of memory?): {error}") from error

    def _let_tasks_start(self) -> None:
        """Wait (briefly) until no submitted task waits to be handed to a worker."""
        deadline = time.monotonic() + HAND_OVER_TIMEOUT_S
        while any(not (f.running() or f.done()) for f in self._running) and time.monotonic() < deadline:
            time.sleep(0.01)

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

    def _map_dask(self, candidates: Sequence[Candidate], progress: Progress | None, cheap: bool) -> list[Score]:
        from distributed import wait as wait_dask

        futures = self._client.map(
            evaluate_guarded, candidates, dataset=self._dataset_future, settings=self.settings[cheap], pure=False
        )
        pending, done = set(futures), 0
        while pending:
            try:
                finished, pending = wait_dask(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            except TimeoutError:
                finished = ()
            self.stop.check()
            for future in finished:
                done += 1
                if progress is not None:
                    progress(done, len(candidates), future.result())
        return self._client.gather(futures)
