"""SIGINT and SIGTERM during a search: stop at once, except while a checkpoint is written."""

from __future__ import annotations

import signal
from contextlib import contextmanager


class Stopped(BaseException):
    """The user (SIGINT) or the system (SIGTERM) asked the search to stop.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` (say, around an
    evaluation running in this process) mistakes it for a failed candidate.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopSignals:
    """While active, SIGINT and SIGTERM raise :class:`Stopped`; inside ``deferred()`` they wait."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self._deferring = False
        self._pending: int | None = None
        self._previous = {}

    def __enter__(self) -> StopSignals:
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    @contextmanager
    def deferred(self):
        """A block a signal must not cut short (writing a checkpoint); it stops right after."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False
        if self._pending is not None:
            raise Stopped(self._pending)

    def _handle(self, signum: int, frame) -> None:
        if self._deferring:
            self._pending = signum
        else:
            raise Stopped(signum)
