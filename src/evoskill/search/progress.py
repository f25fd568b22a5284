"""What a search prints: a line per generation, and the progress of the whole job.

The progress of ``run``, ``resume`` and ``landscape`` is one display: evaluations done and
planned, evaluations per second (this session), the best fitness so far and the ETA of the
whole job. On a terminal it is a live tqdm bar; anywhere else (CI, nohup, a notebook) it is
a line every ``LINE_INTERVAL_S`` seconds, also while a slow evaluation runs.

A run's plan is generations x population less the expected cache hits (the fraction of the
population already evaluated, as observed so far); its ETA is capped by the time limit. A
stagnation stop cannot be foreseen: the ETA is an upper bound for it.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

from tqdm import tqdm

LINE_INTERVAL_S = 10.0  # off a terminal: one progress line this often
REFRESH_S = 1.0  # on a terminal: the bar's clock and ETA move this often
BAR_FORMAT = "{percentage:3.0f}%|{bar}| {desc}"


def clock(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes}:{seconds:02d}"


class Progress:
    """Evaluations done / planned, rate, best so far and ETA on ``err`` (see the module)."""

    def __init__(self, err: TextIO | None = None, interval: float | None = None):
        self.err = err or sys.stderr
        self.live = self.err.isatty()
        self.interval = interval or (REFRESH_S if self.live else LINE_INTERVAL_S)
        self.done = self.planned = 0
        self.best: float | None = None
        self._deadline: float | None = None  # time.monotonic() at which the time limit is reached
        self._session_start: float | None = None
        self._session_done = 0  # evaluations done by this process
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        self._bar: tqdm | None = None

    # -- what the job tells -------------------------------------------------------------
    def plan(self, done: int, planned: int, best: float | None = None, time_left: float | None = None) -> None:
        """``done`` of ``planned`` evaluations; ``time_left``: seconds before the time limit."""
        with self._lock:
            now = time.monotonic()
            if self._session_start is None:
                self._session_start = now
                self._start_display(done, planned)
            self.done, self.planned, self.best = done, max(planned, done), best
            self._deadline = None if time_left is None else now + max(time_left, 0.0)
            if self.live:
                self._show()

    def evaluated(self, done: int, score=None) -> None:
        """``done`` evaluations so far; ``score`` the one just made (it may be the new best)."""
        with self._lock:
            self._session_done += done - self.done
            self.done = done
            self.planned = max(self.planned, done)
            if score is not None and score.ok and (self.best is None or score.fitness > self.best):
                self.best = score.fitness
            if self.live:
                self._show()

    def write(self, text: str, out: TextIO) -> None:
        """Print ``text`` on ``out`` without tearing the bar."""
        with self._lock:
            if self._bar is not None:
                self._bar.clear()
            print(text, file=out, flush=True)
            if self._bar is not None:
                self._bar.refresh()

    def close(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- what it shows --------------------------------------------------------------------
    def rate(self) -> float:
        elapsed = time.monotonic() - self._session_start if self._session_start is not None else 0.0
        return self._session_done / elapsed if elapsed > 0 else 0.0

    def eta(self) -> tuple[float | None, bool]:
        """(seconds left, whether the time limit decides it); None while no rate is known."""
        rate = self.rate()
        left = (self.planned - self.done) / rate if rate > 0 else None
        if self._deadline is not None:
            limit = max(self._deadline - time.monotonic(), 0.0)
            if left is None or limit < left:
                return limit, True
        return left, False

    def text(self) -> str:
        best = "-" if self.best is None else f"{self.best:.4f}"
        left, limited = self.eta()
        eta = "?" if left is None else clock(left) + (" (time limit)" if limited else "")
        return f"{self.done}/{self.planned} evaluations, {self.rate():.2f}/s, best {best}, ETA {eta}"

    def _start_display(self, done: int, planned: int) -> None:
        if self.live:
            self._bar = tqdm(total=planned, initial=done, file=self.err, bar_format=BAR_FORMAT,
                             dynamic_ncols=True, leave=False)
        self._ticker = threading.Thread(target=self._tick, name="evoskill-progress", daemon=True)
        self._ticker.start()

    def _tick(self) -> None:
        while not self._stop.wait(self.interval):
            with self._lock:
                self._show()

    def _show(self) -> None:
        if self._bar is None:
            if not self.live:
                print(f"  progress: {self.text()}", file=self.err, flush=True)
            return
        self._bar.total, self._bar.n = self.planned, self.done
        self._bar.set_description_str(self.text(), refresh=False)
        self._bar.refresh()


class Console:
    """A run's messages and generation lines on ``out``; its progress on ``err`` (see the module)."""

    def __init__(self, quiet: bool = False, out: TextIO | None = None, err: TextIO | None = None):
        self.quiet = quiet
        self.out = out or sys.stdout
        self.progress = None if quiet else Progress(err)
        self._done_before = 0  # evaluations of the run before the current generation

    def message(self, text: str) -> None:
        if self.quiet:
            return
        self.progress.write(text, self.out)

    def generation_started(self, state, options, new: int, sweep: int = 0) -> None:
        """Generation ``state.generation`` of a run (``RunState``) evaluates ``new`` candidates;
        ``sweep``: how many the final sweep would evaluate if the best stayed as it is."""
        if self.quiet:
            return
        log = state.log
        self._done_before = sum(row["evaluations"] for row in log)
        members = options.population * (len(log) + 1)
        hit_rate = (sum(row["cache_hits"] for row in log) + options.population - new) / members
        later = max(options.generations - state.generation - 1, 0)
        planned = self._done_before + new + round(later * options.population * (1 - hit_rate)) + sweep
        time_left = None if options.time_limit is None else options.time_limit - state.elapsed
        best = state.best["fitness"] if state.best else None
        self.progress.plan(self._done_before, planned, best, time_left)

    def sweep_started(self, state, new: int, done: int = 0) -> None:
        """The final sweep of a run whose generations are over (forward selection of groups,
        then the state counts and topologies) evaluates ``new`` more candidates after the
        ``done`` it has evaluated so far."""
        if self.quiet:
            return
        self._done_before = sum(row["evaluations"] for row in state.log) + done
        self.progress.plan(self._done_before, self._done_before + new, state.best["fitness"])

    def evaluated(self, done: int, total: int, score=None) -> None:
        if not self.quiet:
            self.progress.evaluated(self._done_before + done, score)

    def generation_finished(self, row: dict, generations: int) -> None:
        self.message(
            f"gen {row['generation'] + 1:>3}/{generations}  evaluations {row['evaluations']:>3}"
            f" (cache hits {row['cache_hits']:>3})  best {row['best_fitness']:.4f}"
            f"  mean {row['mean_fitness']:.4f}  diversity {row['diversity']:.3f}"
            f"  {row['seconds']:.1f} s  {row['best_key']}"
        )

    def sweep_finished(self, state) -> None:
        sweep = state.sweep
        self.message(
            f"sweep    evaluations {sweep['evaluations']:>3} (cache hits {sweep['cache_hits']:>3},"
            f" forward selection {sweep['forward_evaluations']})"
            f"  best {state.best['fitness']:.4f}  {sweep['seconds']:.1f} s  {state.best['key']}"
        )

    def close(self) -> None:
        if not self.quiet:
            self.progress.close()

    def __enter__(self) -> Console:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
