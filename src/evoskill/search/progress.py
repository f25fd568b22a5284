"""What a search prints: a line per generation, and a progress bar on a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 24


def clock(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes}:{seconds:02d}"


class Console:
    """Messages and generation lines on ``out``; the bar on ``err`` if it is a terminal."""

    def __init__(self, quiet: bool = False, out: TextIO | None = None, err: TextIO | None = None):
        self.quiet = quiet
        self.out = out or sys.stdout
        self.err = err or sys.stderr
        self.bar = not quiet and self.err.isatty()
        self._generation = (0, 0)
        self._best: float | None = None
        self._start = 0.0

    def message(self, text: str) -> None:
        if not self.quiet:
            print(text, file=self.out, flush=True)

    def generation_started(self, generation: int, generations: int, best: float | None) -> None:
        self._generation, self._best, self._start = (generation, generations), best, time.perf_counter()

    def evaluated(self, done: int, total: int) -> None:
        if not self.bar:
            return
        elapsed = time.perf_counter() - self._start
        rate = done / elapsed if elapsed > 0 else 0.0
        filled = BAR_WIDTH * done // total
        best = "-" if self._best is None else f"{self._best:.4f}"
        eta = clock((total - done) / rate) if rate > 0 else "?"
        generation, generations = self._generation
        print(
            f"\r  gen {generation + 1}/{generations} [{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {done}/{total}"
            f"  best {best}  {rate:.2f} eval/s  ETA {eta} ",
            end="", file=self.err, flush=True,
        )

    def generation_finished(self, row: dict, generations: int) -> None:
        if self.bar:
            print("\r\033[K", end="", file=self.err, flush=True)
        self.message(
            f"gen {row['generation'] + 1:>3}/{generations}  evaluations {row['evaluations']:>3}"
            f" (cache hits {row['cache_hits']:>3})  best {row['best_fitness']:.4f}"
            f"  mean {row['mean_fitness']:.4f}  diversity {row['diversity']:.3f}"
            f"  {row['seconds']:.1f} s  {row['best_key']}"
        )
