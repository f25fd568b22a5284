"""SIGINT and SIGTERM during a search: stop soon, and never in the middle of a checkpoint."""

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
    """While active (``with``), SIGINT and SIGTERM ask the search to stop.

    The handler only records the request, and :meth:`check` raises :class:`Stopped` for it.
    Raising from the handler wherever the main thread happens to be could leave a lock held
    (a future's condition while waiting on the worker pool, the progress display's lock), and
    the shutdown that follows would wait for it forever. Inside ``interruptible()`` (an
    evaluation running in this process: numerical code that shares no lock with another
    thread) the handler raises at once. An inactive instance never stops anything.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self._interruptible = False
        self._pending: int | None = None
        self._previous = {}

    def __enter__(self) -> StopSignals:
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}

    def check(self) -> None:
        """Raise :class:`Stopped` if a stop was asked for."""
        if self._pending is not None:
            raise Stopped(self._pending)

    @contextmanager
    def interruptible(self):
        """A block a stop may cut short at once."""
        self.check()
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False

    def _handle(self, signum: int, frame) -> None:
        self._pending = signum
        if self._interruptible:
            self._interruptible = False
            raise Stopped(signum)
